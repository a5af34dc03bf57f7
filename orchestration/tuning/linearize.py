"""The sampled loop linearized through the blocks themselves (the one-step map, numerically).

The loop of the tuning constraints (``docs/tuning.md``, (a)) is the blocks' own step,
not a hand-written model: every block with a linear law is stepped through its array
protocol (:mod:`components.arrays`, :func:`orchestration.engines.batch.prepare`) from
perturbed states, and the one-step map's Jacobian is read off by central differences.

Method, for one configuration (parameters, block choice, path direction :math:`\\theta`):

1. the plant made ideal for the analysis (friction off, no ripple or bias, the encoder's
   quantization off: ``resolution = 0``, no saturation; its velocity filter kept), the reference a
   straight line at angle :math:`\\theta` with constant feed :math:`V` (so the path frame
   :math:`J` of Eq. 15 is constant and the law is linear);
2. the loop stepped ``warmup`` steps from the reference's start (the observer started,
   the frame held);
3. the state then copied into :math:`2 (n_x + 2) + 1` runs and each real element of every
   block's declared state (:func:`state_elements`; the constants are not state, nor the
   0/1 flags) moved by :math:`\\pm\\delta`, and each axis's plant input by
   :math:`\\pm\\delta` (an input disturbance :math:`d` added to the commanded current);
4. one step: the state after it, and the commanded current the plant read, give

.. math::

    x_{k+1} = A x_k + B d_k, \\qquad i_k = C x_k + D d_k

(exact for a map that is affine in the state, up to round-off).  The input sensitivity,
the loop broken at the plant input, is :math:`S_i(z) = I + D + C (zI - A)^{-1} B` (the
plant's input :math:`i_k + d_k` over :math:`d_k`); the loop is stable when the spectral
radius of :math:`A` is below 1, :math:`A` without the elements nothing reads
(:attr:`LinearLoop.reduced`, ``docs/tuning.md`` Changes 4).

``tests/orchestration/test_tuning.py`` checks the map against the hand-derived
loop of :func:`orchestration.experiments.linear_loop.closed_loop_matrix` and the input
sensitivity against the hand-derived one of a PD loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd

from components.catalogue import SAMPLE_PERIOD
from components.roles import AXES, PLANT
from orchestration.engines.batch import XP, Loop, prepare
from orchestration.engines.batch_loop import turns
from orchestration.engines.plan import step_loop
from orchestration.system import GAUSS_SEIDEL, REFERENCE_SIGNALS, build_system
from trajectory.table import COLUMNS, ReferenceTable

#: The plant of the analysis: no friction, ripple or bias, the ideal encoder (Eq. 18 with
#: F_l = 0), no saturation (the amplifier's limit out of reach: the start from rest on a
#: moving line would otherwise saturate a high-gain loop and open it), the velocity filter
#: kept (``docs/tuning.md`` (a): "friction and saturation left out").
ANALYSIS_PLANT: dict[str, Any] = {f"{PLANT}.{name}.{a}": value for a in AXES for name, value in
                                  (("friction", False), ("ripple_amplitude", 0.0),
                                   ("F_bias", 0.0), ("resolution", 0.0), ("i_max", 1e12))}
#: The feed along the analysis line [m/s] (any value above the frame's v_min: the law is
#: linear in the errors, the feed only sets the operating point).
FEED = 15e-3
#: Steps before the linearization (the observer started, the frame held).
WARMUP = 3
#: The perturbation of the central differences (SI units of each element).
DELTA = 1e-6


@dataclass(frozen=True)
class LinearLoop:
    """The sampled loop of one configuration: :math:`x^+ = A x + B d`, :math:`i = C x + D d`.

    ``labels`` name the state elements as the blocks declare them (``"Contour.integral"``,
    ``"Plant.q.x"``: :attr:`components.catalogue.BlockSpec.state`); ``h`` is the sample
    period.  Constraints (a.1) and (a.2) are evaluated on :attr:`reduced`
    (``docs/tuning.md``, Changes 4).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    h: float
    labels: tuple[str, ...]
    #: The reference as an input (``linearize(..., reference=True)``): the columns of
    #: :math:`x^+ = A x + B d + E r` for the signals of ``REFERENCE_SIGNALS`` (the fed
    #: values of the step), for the learning's loop model (``docs/learning.md`` (L1)).
    E: np.ndarray | None = None

    @cached_property
    def kept(self) -> np.ndarray:
        """Mask of the state elements that reach the commanded current or another kept
        element (``docs/tuning.md``, Changes 4).

        Repeatedly, an element whose column of :math:`A` is zero apart from its own
        diagonal entry and whose column of :math:`C` is zero is removed: nothing reads its
        value (no other element's next value, not the current), so in the order
        (kept, removed) :math:`A` is block lower-triangular, the removed elements' poles are
        their own diagonal entries, and :math:`C (zI - A)^{-1} B` is that of the kept ones.
        An element a step overwrites (its whole column zero) is removed by the same rule
        (its pole is 0).
        """
        return kept_elements(self.A[None], self.C[None])[0]

    @cached_property
    def reduced(self) -> LinearLoop:
        """The loop of the :attr:`kept` elements: the same input sensitivity, without the
        poles of the elements nothing reads."""
        k = self.kept
        return LinearLoop(A=self.A[np.ix_(k, k)], B=self.B[k], C=self.C[:, k], D=self.D,
                          h=self.h, labels=tuple(lab for lab, x in zip(self.labels, k,
                                                                       strict=True) if x))

    @property
    def unused_states(self) -> dict[str, float]:
        """The removed elements that hold a memory (own pole, the diagonal entry of
        :math:`A`, not 0): label -> that pole.  An integrator whose gain is 0 is one (pole
        1); an element a step overwrites (pole 0) is not listed."""
        pole = np.diagonal(self.A)
        return {self.labels[i]: float(pole[i]) for i in np.flatnonzero(~self.kept & (pole != 0.0))}

    @cached_property
    def modes(self) -> tuple[np.ndarray, np.ndarray]:
        r"""The eigenvalues and eigenvectors of :math:`A = V \operatorname{diag}(\lambda) V^{-1}`
        (numpy's ``eig``), complex: the poles and the residues of the |S| peaks
        (:func:`orchestration.tuning.constraints.sensitivity_peaks`)."""
        return complex_modes(self.A)

    @cached_property
    def spectral_radius(self) -> float:
        """Largest eigenvalue magnitude of the :attr:`reduced` :math:`A` (below 1: stable;
        ``docs/tuning.md`` (a.2), Changes 4), from its :attr:`modes` (LAPACK's ``geev``
        gives the same eigenvalues with or without the vectors: the QR sweeps on the
        eigenvalues' window are the same, the vectors only add the transformations outside
        it)."""
        lam = self.reduced.modes[0]
        return float(np.max(np.abs(lam))) if len(lam) else 0.0

    @property
    def full_spectral_radius(self) -> float:
        """Largest eigenvalue magnitude of :math:`A` over every element, the unused ones
        included (the figure of (a.2) before Changes 4)."""
        return _radius(self.A)


def complex_modes(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.linalg.eig`` of ``A`` (one matrix or a stack), its eigenvalues and eigenvectors
    as complex arrays (numpy returns real ones when every eigenvalue is real)."""
    lam, V = np.linalg.eig(A)
    return lam.astype(complex), V.astype(complex)


def _radius(A: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if len(A) else 0.0


def line_table(theta: float, n: int = WARMUP + 2, feed: float = FEED,
               h: float = SAMPLE_PERIOD) -> ReferenceTable:
    """A straight line at angle ``theta`` [rad] from the origin at constant ``feed``."""
    t = np.arange(n) * h
    c, s = math.cos(theta), math.sin(theta)
    data = pd.DataFrame({"t": t, "s": feed * t, "q_ref.x": c * feed * t, "q_ref.y": s * feed * t,
                         "v_ref.x": np.full(n, c * feed), "v_ref.y": np.full(n, s * feed),
                         "a_ref.x": np.zeros(n), "a_ref.y": np.zeros(n)})
    return ReferenceTable(data[list(COLUMNS)], {"source": "straight line (linearization)"})


# --- the state of a batch: the declared state of each block (components.block) --------------

def state_elements(block: Any) -> list[tuple[int, tuple[int, ...], str]]:
    """The elements of a block's declared state the linearization moves: ``(index, axis,
    name)`` of each real (not a flag) element of the array state's ``x``, in the law's
    order (an element of a per-axis law with its axis: index ``(0,)`` for x).  Not a
    buffer (``Element.length``: a lap memory of thousands of samples), nor a counter
    (an element of ``integer`` kind: the step a table block plays).

    Memory and outputs alike: an output the next step does not read (the plant's
    ``F_dis``, the controller's ``i`` in Gauss-Seidel order) has a zero column in
    :math:`A` and :math:`C` and is removed from :attr:`LinearLoop.reduced`; in Jacobi
    order the outputs held over the step are the loop's memory.  Not the 0/1 flags, nor
    the values a step computes for its faults only (the reference speed).
    """
    st = block.STATE
    out = []
    for i, e in enumerate(st.lane()):
        if e.flag or e.length or e.integer or not (e.memory or e.name in st.outputs):
            continue
        if st.per_axis and e.axes:
            out += [(i, (a,), f"{e.name}.{axis}") for a, axis in enumerate(AXES)]
        else:
            out.append((i, (), st.names[i] if not st.per_axis else e.name))
    return out


def _replicate(state: dict[str, Any], idx: np.ndarray, n: int) -> None:
    """The ``n`` runs of a block's array state (``{"c": constants, "x": state}``,
    :meth:`components.block.Block.array_state`) copied along their last axis by ``idx``."""
    def copied(v: Any) -> Any:
        return v[..., idx] if isinstance(v, np.ndarray) and v.ndim and v.shape[-1] == n else v
    state["x"] = [copied(v) for v in state["x"]]
    for key, value in vars(state["c"]).items():
        setattr(state["c"], key, copied(value))


def _reference_rows(table: ReferenceTable) -> np.ndarray:
    """The reference signals the loop reads, one row per sample: ``(sample, signal)``."""
    return table.data[list(REFERENCE_SIGNALS)].to_numpy(float)


def _step(loop: Loop, h: float, ref: np.ndarray, d: np.ndarray | None = None
          ) -> list[np.ndarray] | None:
    """One Gauss-Seidel or Jacobi step of ``loop`` with the reference ``ref`` (per-run
    columns or one value per signal), by the plan's loop
    (:func:`orchestration.engines.plan.step_loop`, the master's and the batch's); ``d``
    (2, N) is added to the plant's inputs.  Returns the plant's inputs as read (the
    commanded current)."""
    S = loop.S
    read: list[list[np.ndarray]] = []

    def feed(k: int) -> None:
        S[:len(REFERENCE_SIGNALS)] = ref if ref.ndim == 2 else ref[:, None]

    def plant_inputs(inputs: Callable[[np.ndarray], list[np.ndarray]]
                     ) -> Callable[[np.ndarray], list[np.ndarray]]:
        def disturbed(signals: np.ndarray) -> list[np.ndarray]:
            u = inputs(signals)
            read.append([np.array(x, float) for x in u])
            if d is None:
                return u
            return [u[a] + d[a] for a in range(len(AXES))] + list(u[len(AXES):])
        return disturbed

    # every read a copy (the state a step keeps must not see a later write); no fault looked at
    stepping = [turn._replace(read=plant_inputs(turn.read)) if g.name == PLANT else turn
                for g, turn in zip(loop.plan, turns(loop, copy=True), strict=True)]
    step_loop(stepping, loop.plans[0].jacobi, 1, h, feed=feed, signals=S)
    return read[-1] if read else None


def linearize(configurations: Sequence[tuple[Mapping[str, Any], float]],
              blocks: Mapping[str, str | None] | None = None, contour: bool = True,
              order: str = GAUSS_SEIDEL, h: float = SAMPLE_PERIOD,
              warmup: int = WARMUP, delta: float = DELTA, reference: bool = False
              ) -> list[LinearLoop]:
    """The :class:`LinearLoop` of each configuration ``(parameters, theta)``, in one batch.

    ``parameters`` are flat ``Component.name`` values (as for :func:`orchestration.run.run`;
    :data:`ANALYSIS_PLANT` is applied on top), ``theta`` the direction of the line [rad];
    ``blocks`` and ``contour`` choose the loop, the same for every configuration.

    The reference is fed per run (each its own line), so configurations of different
    directions share the batch.  With ``reference`` each fed reference signal is an input
    too (:attr:`LinearLoop.E`).
    """
    if not configurations:
        return []
    systems, refs = analysis_systems(configurations, blocks, contour, h, warmup)
    from orchestration.engines.batch_native import core_for

    # CONTOURING_CORE=native: the declared layout (the reference as an input: numpy only)
    core = None if reference else core_for("linearize", systems)
    if core is not None:
        from orchestration.tuning.linearize_native import linearize_native

        return linearize_native(core, systems, refs, order, h, warmup, delta)
    loop = prepare(systems, order, h)
    # the declared state of every block (every configuration has the same blocks)
    paths = [(j, i, a, f"{g.name}.{name}") for j, g in enumerate(loop.plan)
             for i, a, name in state_elements(g.block)]
    n_x = len(paths)  # one element per path and run
    n_r = len(REFERENCE_SIGNALS) if reference else 0
    n_in = n_x + len(AXES) + n_r
    R = 2 * n_in + 1
    M = len(systems)
    for k in range(warmup):
        _step(loop, h, refs[:, k, :].T)
    # copy each configuration's state into R runs
    idx = np.repeat(np.arange(M), R)
    for g in loop.plan:
        _replicate(g.state, idx, M)
        g.index = np.arange(M * R)
    loop.S = loop.S[:, idx]
    sign = perturbations(n_in, R, M)
    for e, (j, i, a, _) in enumerate(paths):
        x = loop.plan[j].state["x"]
        x[i] = np.array(x[i], float)
        x[i][a] += delta * sign[e]
    for g in loop.plan:  # the outputs from the moved state, as after a step
        g.write(loop.S, g.block.array_outputs(XP, g.state))
    d = delta * sign[n_x:n_x + len(AXES)]
    ref = np.repeat(refs[:, warmup, :], R, axis=0).T
    if reference:
        ref = ref + delta * sign[n_x + len(AXES):]
    read = _step(loop, h, ref, d)
    x1 = np.stack([np.broadcast_to(loop.plan[j].state["x"][i][a], (M * R,))
                   for j, i, a, _ in paths])  # (n_x, N)
    labels = tuple(label for *_, label in paths)
    return differences(x1, np.stack(read[:len(AXES)]), M, delta, h, labels, n_r)


def analysis_systems(configurations: Sequence[tuple[Mapping[str, Any], float]],
                     blocks: Mapping[str, str | None] | None, contour: bool, h: float,
                     warmup: int) -> tuple[list[Any], np.ndarray]:
    """The system of each configuration (:data:`ANALYSIS_PLANT` on its parameters, one
    system per parameter set: the directions of one set share it, only the reference fed
    per run differs) and the reference rows of its line, ``(M, warmup + 1, signal)``."""
    table0 = line_table(0.0, warmup + 2, h=h)
    built: dict[int, Any] = {}
    for p, _ in configurations:
        if id(p) not in built:
            built[id(p)] = build_system(table0, contour, {**dict(p), **ANALYSIS_PLANT,
                                                          f"{PLANT}.q0.x": 0.0,
                                                          f"{PLANT}.q0.y": 0.0}, blocks=blocks)
    systems = [built[id(p)] for p, _ in configurations]
    lines: dict[float, np.ndarray] = {}  # each direction's reference rows, made once
    for _, theta in configurations:
        if theta not in lines:
            lines[theta] = _reference_rows(line_table(theta, warmup + 2, h=h))[:warmup + 1]
    return systems, np.stack([lines[theta] for _, theta in configurations])


def perturbations(n_in: int, R: int, M: int) -> np.ndarray:
    """The sign of each input's move (the state elements, then each plant input, then the
    fed reference signals if any) in each of the ``M R`` runs: run ``1 + 2 e`` of a
    configuration moves input ``e`` by +delta, ``2 + 2 e`` by -delta, run 0 is the unmoved
    one; ``(n_in, M R)``."""
    sign = np.zeros((n_in, M * R))
    for e in range(n_in):
        sign[e, 1 + 2 * e::R] = 1.0
        sign[e, 2 + 2 * e::R] = -1.0
    return sign


def differences(x1: np.ndarray, i_read: np.ndarray, M: int, delta: float, h: float,
                labels: tuple[str, ...], n_r: int = 0) -> list[LinearLoop]:
    """The :class:`LinearLoop` of each of ``M`` configurations from the state after the
    step ``x1`` ``(n_x, M R)`` and the commanded current read ``i_read`` ``(2, M R)`` of the
    moved runs (:func:`perturbations`): central differences, all configurations at once;
    ``n_r`` fed reference signals moved too give :attr:`LinearLoop.E`.  Each loop is
    without the elements it carries untouched and nothing reads (:func:`_carried`)."""
    n_x = len(x1)
    n_in = n_x + len(AXES) + n_r
    R = 2 * n_in + 1
    n_d = n_x + len(AXES)
    plus = slice(1, R, 2)  # runs 1 + 2 e (+delta) and 2 + 2 e (-delta): strided views
    minus = slice(2, R, 2)

    def central(v: np.ndarray) -> np.ndarray:
        """``(rows, M R)`` -> the differences ``(M, rows, n_in)``, configuration-major."""
        v = v.reshape(len(v), M, R)
        return np.ascontiguousarray(((v[:, :, plus] - v[:, :, minus]) / (2 * delta))
                                    .transpose(1, 0, 2))

    dx, di = central(x1), central(i_read)
    carried = _carried(dx[:, :, :n_x], dx[:, :, n_x:n_d], di[:, :, :n_x])
    out: list[LinearLoop] = [None] * M  # type: ignore[list-item]
    for members, keep in _alike(carried, invert=True):
        k = np.flatnonzero(keep)
        lab = tuple(label for label, x in zip(labels, keep, strict=True) if x)
        if len(k) == n_x:  # nothing carried: the loop as measured
            A, B, C, E = dx[:, :, :n_x], dx[:, :, n_x:n_d], di[:, :, :n_x], dx[:, :, n_d:]
        else:
            A, B, C = _cut(dx[:, :, :n_x], dx[:, :, n_x:n_d], di[:, :, :n_x], members, k)
            E = dx[np.ix_(members, k, np.arange(n_d, n_in))]
        for j, m in enumerate(members):
            g = m if len(k) == n_x else j
            out[m] = LinearLoop(A=A[g], B=B[g], C=C[g], D=di[m, :, n_x:n_d], h=h, labels=lab,
                                E=E[g] if n_r else None)
    _reduce_all(out)
    return out


def _carried(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The elements each of stacked loops carries untouched and nothing reads (their rows
    and columns of A the identity's, B's rows and C's columns zero: declared memory the
    configuration leaves idle, the LuGre bristles with the friction off, not state of this
    loop); ``A`` ``(M, n, n)``, ``B`` ``(M, n, 2)``, ``C`` ``(M, 2, n)``: masks ``(M, n)``."""
    same = A == np.eye(A.shape[-1])  # noqa: SIM300 - an array compared with an array
    return (same.all(axis=2) & same.all(axis=1) & (B == 0).all(axis=2) & (C == 0).all(axis=1))


def _cut(A: np.ndarray, B: np.ndarray, C: np.ndarray, members: np.ndarray, k: np.ndarray
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stacked loops ``members`` of ``A`` ``(M, n, n)``, ``B`` ``(M, n, m)``, ``C``
    ``(M, p, n)`` on the elements ``k`` (indices): ``A[k, k]``, ``B[k, :]``, ``C[:, k]``
    of each, contiguous."""
    return (A[np.ix_(members, k, k)], B[np.ix_(members, k, np.arange(B.shape[-1]))],
            C[np.ix_(members, np.arange(C.shape[1]), k)])


def _alike(masks: np.ndarray, invert: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """The rows of ``masks`` ``(M, n)`` grouped by value: ``(members, mask)`` per distinct
    mask (inverted with ``invert``), in order of first appearance."""
    groups: dict[bytes, list[int]] = {}
    for m, row in enumerate(masks):
        groups.setdefault(row.tobytes(), []).append(m)
    return [(np.array(members), ~masks[members[0]] if invert else masks[members[0]])
            for members in groups.values()]


def kept_elements(A: np.ndarray, C: np.ndarray) -> np.ndarray:
    """:attr:`LinearLoop.kept` of stacked loops (``A`` of shape ``(M, n, n)``, ``C`` of
    ``(M, p, n)``): the masks ``(M, n)``, the rule of Changes 4 applied to all at once."""
    reads = A != 0
    idx = np.arange(A.shape[-1])
    reads[:, idx, idx] = False  # an element's own entry does not count
    read_by_current = np.any(C != 0, axis=1)
    keep = np.ones(A.shape[:2], bool)
    while True:
        # element j is read when a kept element's next value or the current depends on it
        read = (keep[:, None, :].astype(np.int64) @ reads.astype(np.int64))[:, 0] > 0
        read |= read_by_current
        dead = keep & ~read
        if not dead.any():
            return keep
        keep &= ~dead


def _reduce_all(loops: Sequence[LinearLoop]) -> None:
    """Each loop's :attr:`~LinearLoop.kept`, :attr:`~LinearLoop.reduced` and
    :attr:`~LinearLoop.spectral_radius` computed for all at once (one rule application over
    the stacked loops, the reduced matrices cut from the stack, one batched eigenvalue solve
    per kept set), into the properties' caches: the values the properties compute one loop
    at a time."""
    groups: dict[int, list[int]] = {}
    for i, L in enumerate(loops):
        groups.setdefault(len(L.A), []).append(i)
    for n, members in groups.items():
        if n == 0:
            continue
        A, B, C = (np.stack([getattr(loops[i], name) for i in members]) for name in "ABC")
        keep = kept_elements(A, C)
        for s, i in enumerate(members):
            loops[i].__dict__["kept"] = keep[s]  # the cached_properties' own caches
        for same, kept in _alike(keep):
            k = np.flatnonzero(kept)
            if len(k) == 0:
                continue
            Ak, Bk, Ck = _cut(A, B, C, same, k)
            lam, V = complex_modes(Ak)  # each matrix's own: numpy decomposes one at a time
            radius = np.max(np.abs(lam), axis=1)
            named: dict[int, tuple[str, ...]] = {}  # the kept labels of each labelling, once
            for j, s in enumerate(same):
                L = loops[members[s]]
                if id(L.labels) not in named:
                    named[id(L.labels)] = tuple(lab for lab, x in zip(L.labels, kept, strict=True)
                                                if x)
                L.__dict__["reduced"] = reduced = LinearLoop(
                    A=Ak[j], B=Bk[j], C=Ck[j], D=L.D, h=L.h, labels=named[id(L.labels)])
                reduced.__dict__["modes"] = (lam[j], V[j])
                L.__dict__["spectral_radius"] = float(radius[j])
