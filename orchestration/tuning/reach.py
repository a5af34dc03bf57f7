"""Equal reach (``docs/tuning.md`` Changes 6): every law's search box in the physical
quantities its gains set, on the nominal plant.

With the disturbance observer the nominal axis is a double integrator driven by the
desired acceleration, :math:`\\ddot q = \\ddot q_{des} + b\\, i_c` with
:math:`b = K_{tn} / M_n` (Eqs. 22-23 and 29: :math:`i = (M_n/K_{tn})\\ddot q_{des} +
\\hat i_{dis} + i_c`).  A contour current :math:`i_c = -(K e + D \\dot e + I \\int e)`
along a direction therefore adds, on an axis of :math:`b`, the stiffness :math:`b K`
[1/s^2], the damping :math:`b D` [1/s] and the integral stiffness :math:`b I` [1/s^3] in
that direction, on top of the acceleration controller's :math:`K_p`, :math:`K_v`
(Eq. 21, parallel reading).  Per gain of a law (its catalogue unit says which):

- ``A/m`` (a PID's :math:`K_p`): stiffness :math:`b K_p`;
- ``A.s/m`` (:math:`K_d`, the paper's :math:`k`): damping :math:`b K_d`;
- ``A/m.s`` (:math:`K_i`): integral stiffness :math:`b K_i`;
- ``1/s`` of the sliding surface (Eq. 26, :math:`C`): with its direction's :math:`k`,
  :math:`i_c = -k (C e + \\dot e)`, the stiffness :math:`b\\, k\\, C` (and :math:`b k`
  the damping);
- the acceleration controller's own ``Kp`` [1/s^2] and ``Kv`` [1/s] (``--contour none``):
  the stiffness and the damping themselves, per axis.

The search coordinates are the logarithms of these quantities (so the surface coefficient
:math:`C = (bkC)/(bk)` is a ratio of two coordinates, a linear change of variables in log
space); every law spans the same ranges :data:`COMMON` of them on *each* axis.  A law whose
gain acts on both axes (a contour law: one gain, two :math:`b`) has the gain's box
:math:`[lo / b_{max}, hi / b_{min}]`, so both axes reach ``[lo, hi]`` (the axis of larger
:math:`b` reaches up to :math:`b_{max}/b_{min}` times further).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from components.catalogue import default_parameters, spec
from components.common.errors import ContouringError
from components.parameters import describe
from components.roles import AXES, CONTOUR, CONTROLLER

#: The common range of each physical quantity, per direction and axis, nominal plant:
#: (unit, low, high).  The low ends are "practically off" beside Table 1's acceleration
#: controller (Kp 600 1/s^2, Kv 500 1/s); the high ends are beyond what (a.1) admits at
#: 10 kHz (a bandwidth of sqrt(1e8) = 1e4 rad/s).
COMMON: dict[str, tuple[str, float, float]] = {
    "stiffness": ("1/s2", 1.0, 1.0e8),
    "damping": ("1/s", 1.0, 1.0e5),
    "integral": ("1/s3", 10.0, 1.0e10),
}
#: The physical quantity a contour gain of this catalogue unit sets (times b).
UNIT_QUANTITY = {"A/m": "stiffness", "A.s/m": "damping", "A/m.s": "integral",
                 "1/s": "stiffness"}
#: The acceleration controller's gains (``--contour none``): the quantity itself.
AXIS_QUANTITY = {"Kp": "stiffness", "Kv": "damping"}
#: A sliding surface coefficient [1/s] and the gain of its direction (Eq. 26-27): the
#: stiffness it sets is b k C.
SURFACE_GAIN = {"C11": "k1", "C22": "k2"}
#: The direction a contour gain acts in (n: the path normal, t: the tangent, r: the polar
#: block's radial direction, the normal on its circle).
_DIRECTION = {"k1": "n", "C11": "n", "k2": "t", "C22": "t"}
#: The tied special cases (a declared variant: gains equal to another gain of the block).
VARIANTS: dict[str, tuple[str, dict[str, str]]] = {
    "SlidingModeContour-tied": ("SlidingModeContour",
                                {f"{CONTOUR}.k2": f"{CONTOUR}.k1",
                                 f"{CONTOUR}.C22": f"{CONTOUR}.C11"}),
}


def accelerations(controller: Mapping[str, Any] | None = None) -> dict[str, float]:
    """:math:`b = K_{tn} / M_n` per axis [m/s^2 per A] of the acceleration controller
    (the catalogue's nominal plant, or the flat ``Controller.*`` values in ``controller``)."""
    own = default_parameters("AccelerationDOB")
    given = {k.split(".", 1)[1]: v for k, v in (controller or {}).items()
             if k.startswith(CONTROLLER + ".")}
    own = {**own, **given}
    return {a: float(own[f"Ktn.{a}"]) / float(own[f"Mn.{a}"]) for a in AXES}


def direction(block: str | None, name: str) -> str:
    """The direction (or axis) the gain ``name`` (flat key) acts in."""
    flat = name.split(".", 1)[1]
    if block is None:
        return flat.rsplit(".", 1)[1]
    if flat in _DIRECTION:
        return _DIRECTION[flat]
    if flat.endswith(("_n", "_t")):
        return flat[-1]
    return "r" if block == "PolarContour" else "n"


@dataclass(frozen=True)
class Coordinate:
    """One search coordinate: ``log10`` of a physical quantity on the reference axis."""

    gain: str  # the flat key it sets
    quantity: str  # stiffness, damping, integral
    unit: str  # of the gain, the catalogue's
    direction: str
    log_low: float  # of the quantity on the reference axis
    log_high: float
    via: str | None = None  # a surface coefficient: the gain of its direction (k)


@dataclass(frozen=True)
class SearchBox:
    """A law's box: its free gains' coordinates and the conversion to and from gains.

    ``b_ref`` is the reference axis's :math:`b` (1 for the acceleration controller's own
    gains); ``ties`` maps a gain to the free gain it equals (a variant)."""

    block: str | None
    coordinates: tuple[Coordinate, ...]
    b_ref: float
    ties: Mapping[str, str]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.gain for c in self.coordinates)

    def _span(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([c.log_low for c in self.coordinates]),
                np.array([c.log_high for c in self.coordinates]))

    def gains(self, u: Sequence[float]) -> dict[str, float]:
        """The gains (flat keys, the tied ones included) at ``u`` in ``[0, 1]^n``."""
        lo, hi = self._span()
        q = 10.0 ** (lo + np.clip(np.asarray(u, float), 0.0, 1.0) * (hi - lo))
        value = dict(zip(self.names, q, strict=True))
        out = {}
        for c in self.coordinates:
            v = value[c.gain] / self.b_ref
            if c.via is not None:  # b k C over b k
                v = value[c.gain] / value[c.via]
            out[c.gain] = float(v)
        return {**out, **{t: out[f] for t, f in self.ties.items()}}

    def coordinates_of(self, gains: Mapping[str, float]) -> np.ndarray:
        """``u`` of ``gains`` (the inverse of :meth:`gains`), clipped into the box: a gain
        of 0 (off) goes to the box's low end, practically off."""
        lo, hi = self._span()
        q = []
        for c in self.coordinates:
            v = float(gains[c.gain]) * self.b_ref
            if c.via is not None:
                v *= float(gains[c.via])
            q.append(math.log10(v) if v > 0 else -math.inf)
        return np.clip((np.array(q) - lo) / (hi - lo), 0.0, 1.0)

    def inside(self, gains: Mapping[str, float], rel: float = 1e-9) -> bool:
        """Every free gain of ``gains`` is inside the box (no clipping needed)."""
        back = self.gains(self.coordinates_of(gains))
        return all(math.isclose(back[n], float(gains[n]), rel_tol=rel) for n in self.names)


def search_box(block: str | None, names: Sequence[str], ties: Mapping[str, str] | None = None,
               controller: Mapping[str, Any] | None = None) -> SearchBox:
    """The box of ``block``'s free gains ``names`` (``None``: the acceleration controller's
    Kp, Kv per axis), from the catalogue's units and nominal plant (module docstring)."""
    ties = dict(ties or {})
    if block is None:
        coords = []
        for n in names:
            gain = n.split(".")[1]
            unit, low, high = COMMON[AXIS_QUANTITY[gain]]
            coords.append(Coordinate(n, AXIS_QUANTITY[gain], unit, direction(None, n),
                                     math.log10(low), math.log10(high)))
        return SearchBox(None, tuple(coords), 1.0, ties)
    b = accelerations(controller)
    b_ref, b_min = max(b.values()), min(b.values())
    units = {f"{CONTOUR}.{p.name}": p.unit for p in describe(spec(block).defaults())}
    coords = []
    for n in names:
        flat = n.split(".", 1)[1]
        quantity = UNIT_QUANTITY[units[n]]
        via = None
        if units[n] == "1/s":
            if flat not in SURFACE_GAIN:
                raise ValueError(f"{n}: a gain in 1/s with no gain of its direction")
            via = f"{CONTOUR}.{SURFACE_GAIN[flat]}"
            via = ties.get(via, via)
        _, low, high = COMMON[quantity]
        # on the reference axis (the largest b) the range [lo, hi * b_ref / b_min]: every
        # axis reaches [lo, hi]
        coords.append(Coordinate(n, quantity, units[n], direction(block, n), math.log10(low),
                                 math.log10(high * b_ref / b_min), via))
    return SearchBox(block, tuple(coords), b_ref, ties)


def physical(block: str | None, gains: Mapping[str, float],
             controller: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """The physical quantity each gain of ``gains`` sets on each axis (module docstring):
    rows ``gain, quantity, direction, unit, x, y`` (the contour laws': added to the
    acceleration controller's)."""
    rows = []
    if block is None:
        for n, v in gains.items():
            gain, axis = n.split(".")[1:]
            rows.append({"gain": n, "quantity": AXIS_QUANTITY[gain], "direction": axis,
                         "unit": COMMON[AXIS_QUANTITY[gain]][0],
                         **{a: (float(v) if a == axis else math.nan) for a in AXES}})
        return rows
    b = accelerations(controller)
    units = {f"{CONTOUR}.{p.name}": p.unit for p in describe(spec(block).defaults())}
    for n, v in gains.items():
        flat = n.split(".", 1)[1]
        factor = float(v)
        if units[n] == "1/s":
            factor *= float(gains[f"{CONTOUR}.{SURFACE_GAIN[flat]}"])
        quantity = UNIT_QUANTITY[units[n]]
        rows.append({"gain": n, "quantity": quantity, "direction": direction(block, n),
                     "unit": COMMON[quantity][0], **{a: factor * b[a] for a in AXES}})
    return rows


def reach_table(laws: Sequence[tuple[str, str | None, Sequence[str], Mapping[str, str]]]
                ) -> list[dict[str, Any]]:
    """The equal-reach table: per law (``label, block, free names, ties``) and free gain,
    its box in its own unit and the physical range it spans on each axis."""
    b = accelerations()
    rows = []
    for label, block, names, ties in laws:
        box = search_box(block, names, ties)
        for c in box.coordinates:
            lo, hi = 10.0 ** c.log_low, 10.0 ** c.log_high
            if block is None:
                own = (lo, hi)
                axes = {a: (lo, hi) if a == c.direction else (math.nan, math.nan) for a in AXES}
            else:
                if c.via is None:
                    own = (lo / box.b_ref, hi / box.b_ref)
                else:  # C = (b k C) / (b k): over the box of the two coordinates
                    k = next(d for d in box.coordinates if d.gain == c.via)
                    own = (lo / 10.0 ** k.log_high, hi / 10.0 ** k.log_low)
                axes = {a: (lo * b[a] / box.b_ref, hi * b[a] / box.b_ref) for a in AXES}
            rows.append({"law": label, "gain": c.gain, "unit": c.unit, "low": own[0],
                         "high": own[1], "quantity": c.quantity, "direction": c.direction,
                         "quantity_unit": COMMON[c.quantity][0],
                         **{f"{a}_low": axes[a][0] for a in AXES},
                         **{f"{a}_high": axes[a][1] for a in AXES}})
    return rows


# --- containment: a law's gains as another law's that contains it (start points) --------

class ContainmentError(ContouringError, ValueError):
    """Gains that are not a special case of the law asked for."""


def _tied(gains: Mapping[str, float]) -> bool:
    c = CONTOUR
    return (math.isclose(gains[f"{c}.k1"], gains[f"{c}.k2"], rel_tol=1e-12)
            and math.isclose(gains[f"{c}.C11"], gains[f"{c}.C22"], rel_tol=1e-12))


def equivalent(source: str | None, gains: Mapping[str, float], target: str | None,
               controller: Mapping[str, Any] | None = None) -> dict[str, float]:
    """The gains of ``target`` (a block, ``None`` the per-axis loop) that make the same
    loop as ``gains`` of ``source``, where ``target`` contains ``source``:

    - the sliding-mode law with tied gains (k1 = k2 = k, C11 = C22 = C) in the per-axis
      loop: :math:`i_c = -k (C e + \\dot e)` on each axis, so :math:`K_p = K_p^0 + b k C`,
      :math:`K_v = K_v^0 + b k` (the acceleration controller's ``Kp``, ``Kv`` of
      ``controller`` or the catalogue's);
    - the sliding-mode law in the task frame: :math:`K_{p,n} = k_1 C_{11}`,
      :math:`K_{d,n} = k_1`, :math:`K_{p,t} = k_2 C_{22}`, :math:`K_{d,t} = k_2`,
      :math:`K_{i,*} = 0`;
    - the cross-coupled law (the normal direction alone) in the task frame: its
      ``Kp, Ki, Kd`` in the normal direction, the tangential gains 0;
    - a law in itself (the tied sliding-mode law in the free one: the same gains).

    A gain 0 falls at its box's low end when the start is put in the box (practically
    off; ``docs/tuning.md`` Changes 7).
    """
    c = CONTOUR
    if source == target:
        return dict(gains)
    if source == "SlidingModeContour" and target is None:
        if not _tied(gains):
            raise ContainmentError("the sliding-mode gains are a per-axis PD only with "
                                   "k1 = k2 and C11 = C22")
        own = {**default_parameters("AccelerationDOB"),
               **{k.split(".", 1)[1]: v for k, v in (controller or {}).items()
                  if k.startswith(CONTROLLER + ".")}}
        b = accelerations(controller)
        k, C = float(gains[f"{c}.k1"]), float(gains[f"{c}.C11"])
        out = {}
        for a in AXES:
            out[f"{CONTROLLER}.Kp.{a}"] = float(own[f"Kp.{a}"]) + b[a] * k * C
            out[f"{CONTROLLER}.Kv.{a}"] = float(own[f"Kv.{a}"]) + b[a] * k
        return out
    if source == "SlidingModeContour" and target == "TaskFrameContour":
        return {f"{c}.Kp_n": gains[f"{c}.k1"] * gains[f"{c}.C11"], f"{c}.Kd_n": gains[f"{c}.k1"],
                f"{c}.Kp_t": gains[f"{c}.k2"] * gains[f"{c}.C22"], f"{c}.Kd_t": gains[f"{c}.k2"],
                f"{c}.Ki_n": 0.0, f"{c}.Ki_t": 0.0}
    if source == "CrossCoupledContour" and target == "TaskFrameContour":
        return {f"{c}.Kp_n": gains[f"{c}.Kp"], f"{c}.Ki_n": gains[f"{c}.Ki"],
                f"{c}.Kd_n": gains[f"{c}.Kd"], f"{c}.Kp_t": 0.0, f"{c}.Ki_t": 0.0,
                f"{c}.Kd_t": 0.0}
    raise ContainmentError(f"{target or 'none'} does not contain {source or 'none'} as a "
                           f"special case (docs/tuning.md Changes 7)")


# --- the equal-reach table of docs/tuning.md ----------------------------------------------

#: The laws tuned (``docs/tuning.md``): a label, the block (``None``: the per-axis loop), the
#: ties of a variant.
LAWS: tuple[tuple[str, str | None, dict[str, str]], ...] = (
    ("none", None, {}),
    ("SlidingModeContour-tied", *VARIANTS["SlidingModeContour-tied"]),
    ("SlidingModeContour", "SlidingModeContour", {}),
    ("TaskFrameContour", "TaskFrameContour", {}),
    ("CrossCoupledContour", "CrossCoupledContour", {}),
    ("VariableGainCrossCoupled", "VariableGainCrossCoupled", {}),
    ("PolarContour", "PolarContour", {}),
)


def law_rows() -> list[dict[str, Any]]:
    """:func:`reach_table` of every law of :data:`LAWS`, their free gains from the
    catalogue (:func:`orchestration.tuning.tune.tuned_names`)."""
    from orchestration.tuning.tune import tuned_names

    return reach_table([(label, block, tuple(n for n in tuned_names(block) if n not in ties),
                         ties) for label, block, ties in LAWS])


def _g(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3g}"


def reach_markdown() -> str:
    """The equal-reach table of ``docs/tuning.md`` (``docs/scripts/reach_table.py``)."""
    b = accelerations()
    lines = [f"Nominal plant: b = Ktn/Mn = {b['x']:.4g} (x), {b['y']:.4g} (y) m/s^2 per A.",
             "",
             "| law | gain | box (own unit) | sets | direction | on x | on y |",
             "|---|---|---|---|---|---|---|"]
    for r in law_rows():
        lines.append(f"| {r['law']} | {r['gain'].split('.', 1)[1]} | {_g(r['low'])} .. "
                     f"{_g(r['high'])} {r['unit']} | {r['quantity']} [{r['quantity_unit']}] | "
                     f"{r['direction']} | {_g(r['x_low'])} .. {_g(r['x_high'])} | "
                     f"{_g(r['y_low'])} .. {_g(r['y_high'])} |")
    return "\n".join(lines)
