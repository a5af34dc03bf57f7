"""One law, one declared state per block, and the two generic adapters that step it.

The shape of python-control's ``NonlinearIOSystem``, sampled: a block is an update function
over one labelled state vector, and its outputs are elements of that vector.

- :class:`State` declares the vector once: its :class:`Element` s (name, unit, meaning,
  one per axis or one, *memory* -- read by the next step -- or written by the step only, a
  0/1 *flag* or a real), which elements the outputs are, and the :class:`Fault` s a step
  can stop with.  The catalogue entry carries it (:attr:`components.catalogue.BlockSpec.state`);
  the native core's layout (``fmus/native/layout.py``), the linearization's perturbed
  elements and the tests are derived from it.
- The law is one function, ``update(xp, c, x, u, h) -> x_next``, written against the
  array namespace ``xp`` (:mod:`components.arrays`): ``c`` the block's constants, ``x``
  the state (a tuple in the declared order), ``u`` the inputs in ``INPUTS`` order; it
  returns the next state, the values its faults test included (elements that are neither
  memory nor outputs: the reference speed a NaN ``v_ref`` makes NaN).  A block whose law is the same
  for each axis (``State.per_axis``: the stage, the acceleration controller) writes the law
  of one axis: ``x`` is then that axis's elements followed by the shared ones, ``u`` its
  inputs (every input an x/y pair), ``c`` its constants.
- :class:`Block` is the **scalar adapter** (floats, :data:`components.arrays.SCALAR`): the
  port view ``output_values()`` / ``step_values(u, h)`` the FMUs and the direct backend
  call, and ``reset()``, ``state``; its class methods ``array_state`` / ``array_outputs`` /
  ``array_step`` are the **array adapter** (N runs at once, the protocol of
  :mod:`components.arrays` the batch backend calls).  Both run the same ``update`` and test
  the same faults (:func:`fault_message`), so neither restates the law.

An element may be a *buffer* (``Element.length``: a lap memory whose length the block's
parameters and table set, a constant of ``c``): one named element holding a list of floats
in the scalar adapter (the law writes it in place, ``xp.put``: copying a ring of ~1,000
samples each step would cost the step ``O(length)``), an array with the samples along a
last axis in the array adapter, each run's padded to the longest run's
(:func:`components.arrays.padded`; a run reads only its own samples).  Constants that are
sequences (a table column) are stacked the same way.  A counter is an ``integer`` element.
Neither is perturbed by the linearization.

A fault is tested on a probe, an element of the next state: it is raised where it is NaN
(or, ``within`` a bound, where it is outside ``+/-`` a constant), optionally only where a
flag of the next state is set (``when``: a contour block checks its errors only once it
has a frame).  The scalar adapter raises the
first fault in declaration order (axis x before axis y), the array adapter returns every
fault as a ``(mask, message)`` pair in that order.  A fault ``on_input`` tests an input
before the law runs (the stage: a NaN current would be clamped into a number).

Standard library only (vendored into every FMU with the rest of ``components``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, ClassVar

from components.arrays import SCALAR, padded, stack
from components.common.errors import ContouringError
from components.parameters import SignalError, check_step
from components.ports import AXES, Port


class StateError(ContouringError, ValueError):
    """A state declaration that does not hold together, or a state element a block lacks;
    the message names the elements."""


@dataclass(frozen=True)
class Element:
    """One element of a block's state (one per axis with ``axes``: ``name.x``, ``name.y``).

    ``memory``: the next step reads it (else the step only writes it: an output, not
    carried); ``flag``: a 0/1 value (a block's "has a frame"), never perturbed as a real.
    ``length``: a *buffer* (a lap memory) -- one element holding a sequence of floats, its
    length the constant of that name of the block's constants (``c.ring``); the law may
    write it in place (``xp.put``: copying a ring of ~1,000 samples each step would cost
    the step ``O(length)``), and the linearization does not perturb it.  ``integer``: a
    whole number (a step counter), 0 at rest, never perturbed.
    """

    name: str
    unit: str
    description: str
    axes: bool = False
    memory: bool = True
    flag: bool = False
    length: str | None = None
    integer: bool = False


@dataclass(frozen=True)
class Fault:
    """Why a step stops: the state element ``probe`` after the step (or input ``probe`` of
    the axis, an index, with ``on_input``) is NaN, or with ``within`` (a
    constant's name, ``"travel"``) is not within ``+/-`` that constant; only where the
    next state's flag ``when`` is set, if given.  ``message``: a text (``{axis}`` is the axis's name) or
    ``message(axis, x, c)`` of the state after the step and the constants of the run."""

    probe: str | int
    message: str | Callable[[str, Sequence[Any], Any], str]
    within: str | None = None
    when: str | None = None
    error: type = SignalError
    on_input: bool = False


def nan_input(probe: str | int, port: str, when: str | None = None, on_input: bool = False) -> Fault:
    """The fault of a NaN input ``port`` (its probe: a value NaN exactly when the input is;
    ``on_input``: the input itself, ``port`` then with ``{axis}``)."""
    return Fault(probe, f"input {port!r} is NaN", when=when, on_input=on_input)


@dataclass(frozen=True)
class State:
    """A block's declared state (see the module docstring).

    ``elements`` in the law's order (for a ``per_axis`` law: the per-axis elements first,
    then the shared ones); ``outputs`` the element names the outputs are, in ``OUTPUTS``
    order (an element with ``axes`` gives its x then its y port).
    """

    elements: tuple[Element, ...]
    outputs: tuple[str, ...]
    faults: tuple[Fault, ...] = ()
    per_axis: bool = False

    def __post_init__(self) -> None:
        if self.per_axis:
            kinds = [e.axes for e in self.elements]
            if kinds != sorted(kinds, reverse=True):
                raise StateError("a per-axis state lists its per-axis elements first")
        known = {e.name for e in self.elements}
        unknown = [n for n in self.outputs if n not in known]
        unknown += [f.when for f in self.faults if f.when is not None and f.when not in known]
        unknown += [f.probe for f in self.faults if not f.on_input and f.probe not in known]
        if unknown:
            raise StateError(f"state elements {unknown} are not declared")

    def flat(self) -> tuple[tuple[str, Element], ...]:
        """``(name, element)`` of every scalar of the state in layout order: a per-axis law's
        state axis by axis (``q.x, v.x, ..., q.y, v.y, ...``, then the shared elements), any
        other's element by element (``n.x, n.y, integral, ...``)."""
        if self.per_axis:
            own = [e for e in self.elements if e.axes]
            return (*((f"{e.name}.{a}", e) for a in AXES for e in own),
                    *((e.name, e) for e in self.elements if not e.axes))
        return tuple((f"{e.name}.{a}", e) if e.axes else (e.name, e)
                     for e in self.elements for a in (AXES if e.axes else (None,)))

    @property
    def names(self) -> tuple[str, ...]:
        """Every scalar's name, in layout order (memory or not)."""
        return tuple(n for n, _ in self.flat())

    @property
    def memory(self) -> tuple[tuple[str, Element], ...]:
        """The memory, in layout order: the native core's ``x`` (``fmus/native/layout.py``)."""
        return tuple((n, e) for n, e in self.flat() if e.memory)

    def lane(self) -> tuple[Element, ...]:
        """The elements of the law's ``x``: one axis's and the shared ones (per-axis), or all
        scalars (``n`` as ``n.x``, ``n.y``: the flat layout)."""
        if self.per_axis:
            return self.elements
        return tuple(e for _, e in self.flat())

    def output_slots(self) -> tuple[tuple[int, int], ...]:
        """``(axis, index)`` of each output in the law's ``x`` (axis 0 without ``per_axis``)."""
        lane = self.lane()
        names = [e.name for e in lane] if self.per_axis else list(self.names)
        out = []
        for name in self.outputs:
            e = next(e for e in self.elements if e.name == name)
            for a, axis in enumerate(AXES if e.axes else (None,)):
                if self.per_axis:
                    out.append((a, names.index(name)))
                else:
                    out.append((0, names.index(name if axis is None else f"{name}.{axis}")))
        return tuple(out)


def fault_message(fault: Fault, axis: str, x: Sequence[Any], c: Any) -> str:
    """The text of ``fault`` for ``axis`` with the state ``x`` after the step, constants ``c``."""
    if callable(fault.message):
        return fault.message(axis, x, c)
    return fault.message.format(axis=axis)


class _At:
    """The constants of run ``r`` (axis ``a``) of stacked arrays, read as floats."""

    def __init__(self, c: Any, a: int | None, r: int) -> None:
        self._c, self._a, self._r = c, a, r

    def __getattr__(self, name: str) -> Any:
        v = getattr(self._c, name)
        if getattr(v, "ndim", 0) == 3:  # a sequence per axis (a table column)
            return v[self._a, self._r].tolist()
        if getattr(v, "ndim", 0) == 2:
            return v[self._a, self._r].item()
        return v[self._r].item() if getattr(v, "ndim", 0) == 1 else v


class Block:
    """The generic scalar adapter, and (class methods) the generic array adapter.

    A block class sets :attr:`STATE`, :attr:`PARAMS`, ``INPUTS``, ``OUTPUTS`` and the law
    :meth:`update`; it may override :meth:`constants` (what the law reads, derived once from
    the parameters; default: the parameters), :meth:`on_step` (constants that depend on the
    step ``h``), :meth:`start` (the state at rest; default zeros) and :meth:`stacked` (flags
    derived from the stacked constants of a batch).
    """

    STATE: ClassVar[State]
    PARAMS: ClassVar[type]
    INPUTS: ClassVar[tuple[Port, ...]]
    OUTPUTS: ClassVar[tuple[Port, ...]]
    #: The constants' fields a batch stacks (default: the parameter dataclass's fields).
    CONSTANTS: ClassVar[tuple[str, ...] | None] = None

    # -- the law and its hooks ----------------------------------------------------------

    @staticmethod
    def update(xp: Any, c: Any, x: Sequence[Any], u: Sequence[Any], h: float
               ) -> tuple[Any, ...]:
        raise NotImplementedError

    def constants(self, params: Any) -> Any:
        """What the law reads besides state and inputs (per axis: a list, one per axis)."""
        return params

    def on_step(self, h: float) -> None:
        """Set the constants that depend on the step ``h`` (checked positive and finite)."""

    def start(self, c: Any) -> tuple[Any, ...]:
        """The law's ``x`` at rest (``c``: one axis's constants for a per-axis law): zeros,
        a buffer's ``getattr(c, length)`` zeros."""
        return tuple(False if e.flag else [0.0] * getattr(c, e.length) if e.length else
                     0 if e.integer else 0.0 for e in self.STATE.lane())

    @staticmethod
    def stacked(xp: Any, c: Any) -> None:
        """Complete the stacked constants ``c`` of a batch (flags over all runs)."""

    # -- the scalar adapter ---------------------------------------------------------------

    def __init__(self, params: Any = None) -> None:
        self.params = params if params is not None else self.PARAMS()
        self.c = self.constants(self.params)
        self._h: float | None = None
        self.reset()

    def reset(self) -> None:
        """The state at rest: zero outputs, no memory."""
        st = self.STATE
        if st.per_axis:
            self.x = [self.start(c) for c in self.c]
        else:
            self.x = self.start(self.c)

    def _set_step(self, h: float) -> None:
        self._h = check_step(h)
        self.on_step(h)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.step_values, outputs = _compile(cls)
        cls._outputs = staticmethod(outputs)

    def output_values(self) -> list[float]:
        """Outputs in ``OUTPUTS`` order (before the first step: those at rest)."""
        return self._outputs(self.x)

    def step_values(self, u: Sequence[float], h: float) -> list[float]:
        """Port view: take the inputs ``u`` (``INPUTS`` order) at t, advance one step ``h``
        and return the outputs; raises the block's first fault (its error class).

        Each block class has its own, written from its :attr:`STATE` (:func:`_compile`).
        """
        raise NotImplementedError

    def step(self, *args: Any) -> tuple[float, ...]:
        """Typed view: ``step(signal, ..., h)``, each signal a pair (x, y) or a number, in
        ``INPUTS`` order; returns the first output pair (the current of a controller)."""
        *signals, h = args
        u = [v for s in signals for v in (s if isinstance(s, tuple | list) else (s,))]
        y = self.step_values(u, h)
        return y[0], y[1]

    @property
    def state(self) -> dict[str, Any]:
        """The state by name (``"q.x"``, ``"integral"``), memory and outputs alike."""
        st = self.STATE
        if not st.per_axis:
            return dict(zip(st.names, self.x, strict=True))
        own = [e.name for e in st.elements if e.axes]
        out = {f"{name}.{axis}": self.x[a][i] for a, axis in enumerate(AXES)
               for i, name in enumerate(own)}
        out.update({e.name: self.x[-1][i] for i, e in enumerate(st.elements) if not e.axes})
        return out

    def set_state(self, **values: float) -> None:
        """Set state elements by name (``set_state(integral=1e-9)``; ``q.x`` as ``q_x``)."""
        st = self.STATE
        names = [n.replace(".", "_") for n in st.names]
        for key, value in values.items():
            if key not in names:
                raise StateError(f"{type(self).__name__} has no state element {key!r}; "
                               f"its elements: {names}")
            if not st.per_axis:
                x = list(self.x)
                x[names.index(key)] = value
                self.x = tuple(x)
                continue
            lane = [e.name for e in st.elements]
            name, _, axis = st.names[names.index(key)].partition(".")
            for a in (range(len(AXES)) if not axis else (AXES.index(axis),)):
                x = list(self.x[a])
                x[lane.index(name)] = value
                self.x[a] = tuple(x)

    # -- the array adapter (components.arrays: N runs of the block at once) ---------------

    @classmethod
    def _constant_fields(cls) -> tuple[str, ...]:
        if cls.CONSTANTS is not None:
            return cls.CONSTANTS
        return tuple(f.name for f in fields(cls.PARAMS)) if is_dataclass(cls.PARAMS) else ()

    @classmethod
    def array_state(cls, xp: Any, blocks: Sequence[Block], h: float) -> dict[str, Any]:
        """The state of N runs from N scalar blocks at rest (built, so checked, as the direct
        backend builds them): their constants stacked (arrays of N, ``(2, N)`` per axis) and
        their state, each element an array of N runs (``(2, N)`` a per-axis element; a
        buffer's samples along a last axis, padded to the longest run's)."""
        for b in blocks:
            b._set_step(h)
        st, names = cls.STATE, cls._constant_fields()
        n = len(AXES)
        if st.per_axis:
            c = stack(xp, [[b.c[a] for b in blocks] for a in range(n)], names)
            x = [xp.asarray(padded([[b.x[a][i] for b in blocks] for a in range(n)])) if e.axes
                 else xp.asarray(padded([b.x[0][i] for b in blocks]))
                 for i, e in enumerate(st.elements)]
        else:
            c = stack(xp, [b.c for b in blocks], names)
            x = [xp.asarray(padded([b.x[i] for b in blocks])) for i in range(len(st.names))]
        cls.stacked(xp, c)
        return {"c": c, "x": x}

    @classmethod
    def array_outputs(cls, xp: Any, state: dict[str, Any]) -> list[Any]:
        """The outputs now, arrays of N runs in ``OUTPUTS`` order."""
        x = state["x"]
        if cls.STATE.per_axis:
            return [x[i] if x[i].ndim == 1 else x[i][a] for a, i in cls.STATE.output_slots()]
        return [x[i] for _, i in cls.STATE.output_slots()]

    @classmethod
    def array_step(cls, xp: Any, state: dict[str, Any], u: Sequence[Any], h: float
                   ) -> tuple[list[Any], list[Any]]:
        """One step of N runs: the outputs and the faults as ``(mask, message(r))`` pairs in
        the scalar adapter's order (see the module docstring)."""
        st, c = cls.STATE, state["c"]
        faults: list[Any] = []
        if st.per_axis:
            n = len(AXES)
            u = list(xp.asarray(u).reshape(len(u) // n, n, -1))  # (signal, axis, run)
            for f in st.faults:
                if f.on_input:
                    bad = xp.isnan(u[f.probe])
                    u[f.probe] = xp.where(bad, 0.0, u[f.probe])
                    faults += [(bad[a], _array_message(st, f, a, state["x"], c))
                               for a in range(n)]
        x = cls.update(xp, c, state["x"], u, h)
        state["x"] = list(x)
        lane = [e.name for e in st.lane()] if st.per_axis else list(st.names)
        for a in range(len(AXES)) if st.per_axis else (None,):
            for f in st.faults:
                if f.on_input:
                    continue
                p = x[lane.index(f.probe)]
                if f.within is not None:
                    bound = getattr(c, f.within)
                    mask = ~((-bound <= p) & (p <= bound))
                else:
                    mask = xp.isnan(p)
                if f.when is not None:
                    mask = mask & x[lane.index(f.when)]
                if a is not None and getattr(mask, "ndim", 0) == 2:
                    mask = mask[a]
                faults.append((mask, _array_message(st, f, a, state["x"], c)))
        return cls.array_outputs(xp, state), faults


def _array_message(st: State, fault: Fault, a: int | None, x: list[Any], c: Any
                   ) -> Callable[[int], str]:
    """``message(r)`` of ``fault`` for run ``r`` of a batch (axis ``a`` of a per-axis law)."""
    def message(r: int) -> str:
        xr = []
        for e, v in zip(st.lane(), x, strict=True):
            if not getattr(v, "ndim", 0):  # a number the law returned for every run
                xr.append(v)
                continue
            run = v[a, r] if st.per_axis and e.axes else v[r]
            xr.append(run.tolist() if e.length else run.item())
        return fault_message(fault, "" if a is None else AXES[a], xr, _At(c, a, r))
    return message


def _raise(fault: Fault, axis: str, x: Sequence[Any], c: Any) -> None:
    raise fault.error(fault_message(fault, axis, x, c))


def _compile(cls: type[Block]) -> tuple[Callable[..., list[float]], Callable[..., list[float]]]:
    """The scalar adapter's step and output view of ``cls``, written from its :class:`State`.

    As :mod:`dataclasses` writes ``__init__``: straight-line code (each axis of a per-axis
    law one call, each fault one test, the outputs one list), so the step costs the law and
    little else -- a loop over the declaration each step would cost more than some laws.
    """
    st = cls.STATE
    names = [e.name for e in st.lane()] if st.per_axis else list(st.names)
    env: dict[str, Any] = {"update": cls.update, "SCALAR": SCALAR, "_raise": _raise,
                           "faults": st.faults, "check_step": check_step}
    lines = ["def step(self, u, h):", "    if h != self._h:", "        self._set_step(h)",
             "    c = self.c"]
    n = len(AXES)
    lanes = range(n) if st.per_axis else (None,)
    for k, f in enumerate(st.faults):  # a NaN input is refused before the law
        if f.on_input:
            for a in lanes:
                lines += [f"    if u[{n * f.probe + a}] != u[{n * f.probe + a}]:",
                          f"        _raise(faults[{k}], {AXES[a]!r}, self.x[{a}], c[{a}])"]
    if st.per_axis:
        lines.append("    x = self.x")
    for a in lanes:
        tag = "" if a is None else str(a)
        c_a, x_a, u_a = ("c", "self.x", "u") if a is None else (f"c[{a}]", f"x[{a}]", f"u[{a}::{n}]")
        lines.append(f"    x{tag} = update(SCALAR, {c_a}, {x_a}, {u_a}, h)")
        for k, f in enumerate(st.faults):
            if f.on_input:
                continue
            v = f"x{tag}[{names.index(f.probe)}]"
            test = (f"not -{c_a}.{f.within} <= {v} <= {c_a}.{f.within}" if f.within else
                    f"{v} != {v}")
            if f.when is not None:
                test = f"x{tag}[{names.index(f.when)}] and ({test})"
            axis = "" if a is None else AXES[a]
            lines += [f"    if {test}:", f"        _raise(faults[{k}], {axis!r}, x{tag}, {c_a})"]
    if st.per_axis:
        lines.append(f"    self.x = [{', '.join(f'x{a}' for a in lanes)}]")
        outs = [f"x{a}[{i}]" for a, i in st.output_slots()]
    else:
        lines.append("    self.x = x")
        outs = [f"x[{i}]" for _, i in st.output_slots()]
    lines.append(f"    return [{', '.join(outs)}]")
    pick = (["def outputs(x):"] + ([f"    {', '.join(f'x{a}' for a in lanes)}, = x"]
                                  if st.per_axis else []) + [f"    return [{', '.join(outs)}]"])
    exec(compile("\n".join([*lines, "", *pick]), f"<{cls.__name__} scalar adapter>", "exec"), env)
    env["step"].__doc__ = Block.step_values.__doc__
    return env["step"], env["outputs"]
