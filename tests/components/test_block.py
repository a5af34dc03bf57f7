"""One law, one declared state per block (components/block.py): the declaration is what the
step touches, the scalar and the array adapters agree, a NaN stops both in the same words,
the native layout and the metrics' frame come from the same declaration and function, and
a new block needs nothing but its class and its catalogue entry."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest

from components.block import Block, Fault, State, nan_input
from components.catalogue import CATALOGUE
from components.contour import (
    SPEED,
    frame_errors,
    frame_state,
    frame_to_axes,
    held_outputs,
    hold_frame,
)
from components.parameters import ParameterError, SignalError, param
from components.ports import Port, xy
from components.stage import TravelLimitError, XYStage
from fmus.native.layout import STATES
from orchestration.engines.batch import XP
from orchestration.results.metrics import reference_frame

H = 1e-4
ENTRIES = [name for name, entry in CATALOGUE.items() if entry.state is not None]
#: A table for the blocks that play one (the player, RepetitiveControl), in memory: 400 rows
#: of 1e-4 s.
TABLE = {"t": [k * H for k in range(400)], "s": [0.0] * 400,
         **{f"{n}.{a}": [g * math.sin(0.05 * k + j) for k in range(400)]
            for n, g in (("q_ref", 1e-3), ("v_ref", 5e-2), ("a_ref", 2.0)) for j, a in enumerate("xy")}}
#: Steps before a test looks: a lap (60 samples) and more, so a lap memory is read.
WARM = {"RepetitiveControl": 80}


def _make(entry, params):
    """The block of ``entry`` (one that plays a table: :data:`TABLE`'s)."""
    return entry.block(params, TABLE) if entry.plays_table else entry.block(params)


def _moved(e, value):
    """``value`` of element ``e`` moved a little (a buffer sample by sample, a counter by 1)."""
    if e.flag:
        return not value
    if e.length:
        return [v + 1e-7 + 1e-3 * abs(v) for v in value]
    return value + 1 if e.integer else value + 1e-7 + 1e-3 * abs(value)


def _params(entry, variant=0):
    """The defaults, with every integral gain on (so an integrator is read) and, for the
    variants, other gains."""
    p = entry.defaults()
    if hasattr(p, "lap_period"):  # RC: a lap of 60 samples, other gains for the variants
        return dataclasses.replace(p, lap_period=60 * H, taps=5, lead=variant,
                                   gain=1.0 - 0.3 * variant)
    if entry.plays_table:  # the player: other look-aheads (fractions interpolate)
        return dataclasses.replace(p, v_ahead=1.0 + 0.5 * variant, a_ahead=2.0 - 0.5 * variant)
    changes = {f.name: 1e5 * (1 + variant) for f in dataclasses.fields(p) if f.name.startswith("Ki")}
    if variant and hasattr(p, "enabled"):
        changes["enabled"] = variant != 2
    return dataclasses.replace(p, **changes)


def _inputs(block, moving=True, run=0, k=0):
    """Hand inputs by port name: a reference moving at 10 mm/s (or at rest) near the origin,
    the stage 1-2 um off it; ``run``, ``k`` vary them."""
    s = 1.0 + 0.1 * run + 0.01 * math.sin(0.3 * k)
    v = (0.01 * s, 0.005 * s) if moving else (0.0, 0.0)
    q_ref = (1e-4 * s, 2e-4 * s) if moving else (0.0, 0.0)
    values = {"q_ref": q_ref, "v_ref": v, "a_ref": (0.3 * s, -0.2 * s) if moving else (0.0, 0.0),
              "q": (q_ref[0] + 1e-6 * s, q_ref[1] - 2e-6) if moving else (0.0, 0.0),
              "v": (v[0] + 1e-4, v[1] - 2e-4), "i_c": (0.01 * s, -0.02),
              "i": (0.05 * s, -0.1)}
    return [values[p.name.partition(".")[0]][p.name.endswith(".y")] for p in block.INPUTS]


def _columns(u):
    """Per-run input lists as the array adapter's per-input arrays."""
    return [np.array(col) for col in zip(*u, strict=True)]


def _after(block, u):
    """The outputs and the state after one step of a copy of ``block``."""
    b = copy.deepcopy(block)
    y = b.step_values(u, H)
    return y, b.state


@pytest.mark.parametrize("name", ENTRIES)
def test_the_declared_state_is_what_the_step_reads_and_writes(name):
    """Each memory element changes some step when moved (and each element the step only
    writes changes none); the state after a step has exactly the declared elements."""
    entry = CATALOGUE[name]
    block = _make(entry, _params(entry))
    assert list(block.state) == list(entry.state.names)
    for k in range(WARM.get(name, 5)):
        block.step_values(_inputs(block, k=k), H)
    assert list(block.state) == list(entry.state.names)
    flags = {n: False for n, e in entry.state.flat() if e.flag}
    cleared = copy.deepcopy(block)
    cleared.set_state(**{n.replace(".", "_"): v for n, v in flags.items()})
    cases = [(b, _inputs(block, moving)) for b in (block, cleared) for moving in (True, False)]
    for element, e in entry.state.flat():
        read = False
        for base, u in cases:
            moved = copy.deepcopy(base)
            value = moved.state[element]
            moved.set_state(**{element.replace(".", "_"): _moved(e, value)})
            read |= _after(moved, u) != _after(base, u)
        assert read == e.memory, f"{name}.{element}: read by the step {read}, declared memory {e.memory}"


@pytest.mark.parametrize("name", ENTRIES)
def test_the_scalar_and_the_array_adapters_agree(name):
    """Three runs of different parameters stepped by the array adapter equal three scalar
    blocks, outputs and state, run 2 with its reference at rest for a while."""
    entry = CATALOGUE[name]
    params = [_params(entry, v) for v in range(3)]
    state = entry.block.array_state(XP, [_make(entry, p) for p in params], H)
    scalar = [_make(entry, p) for p in params]
    names = entry.state.names
    for k in range(WARM.get(name, 0) + 30):
        moving = [True, True, not 10 <= k < 20]
        u = [_inputs(b, moving[r], r, k) for r, b in enumerate(scalar)]
        want = np.array([b.step_values(u[r], H) for r, b in enumerate(scalar)]).T
        y, faults = entry.block.array_step(XP, state, _columns(u), H)
        assert not any(np.any(mask) for mask, _ in faults)
        np.testing.assert_allclose(np.array(y), want, rtol=1e-12, atol=1e-300)
        x = entry.block.array_outputs(XP, state)
        np.testing.assert_array_equal(np.array(x), np.array(y))
    # the array state, element by element as the scalar blocks name it
    st = entry.state
    for r, b in enumerate(scalar):
        got = {}
        for i, e in enumerate(st.lane()):
            v = state["x"][i]
            if st.per_axis and e.axes:
                got.update({f"{e.name}.{a}": v[j, r] if not e.length else list(v[j, r])
                            for j, a in enumerate("xy")})
            else:
                got[names[i] if not st.per_axis else e.name] = v if np.ndim(v) == 0 else v[r]
        assert set(got) == set(names)
        for n in names:
            assert got[n] == pytest.approx(b.state[n], rel=1e-12, abs=1e-300), n


@pytest.mark.parametrize("name", ENTRIES)
def test_a_nan_input_stops_both_adapters_in_the_same_words(name):
    entry = CATALOGUE[name]
    for port in range(len(entry.block.INPUTS)):
        blocks = [_make(entry, _params(entry)) for _ in range(2)]
        state = entry.block.array_state(XP, [_make(entry, _params(entry)) for _ in range(2)], H)
        for k in range(WARM.get(name, 3)):  # a frame first (a lap)
            u = [_inputs(b, k=k) for b in blocks]
            for r, b in enumerate(blocks):
                b.step_values(u[r], H)
            entry.block.array_step(XP, state, _columns(u), H)
        u = [_inputs(b, k=3) for b in blocks]
        u[1][port] = math.nan
        try:
            blocks[1].step_values(u[1], H)
            said = None
        except (SignalError, TravelLimitError, ParameterError) as exc:
            said = str(exc)
        _, faults = entry.block.array_step(XP, state, _columns(u), H)
        first = next((message(1) for mask, message in faults if mask[1]), None)
        assert not any(mask[0] for mask, _ in faults)
        assert first == said, f"{name} input {entry.block.INPUTS[port].name}"
        assert said is not None or entry.block.INPUTS[port].name.startswith("a_ref")


def test_the_stage_stops_at_its_travel_in_both_adapters():
    entry = CATALOGUE["XYStage"]
    p = dataclasses.replace(entry.defaults(), x=dataclasses.replace(entry.defaults().x,
                                                                    q0=0.0125 - 1e-9))
    stage = XYStage(p)
    with pytest.raises(TravelLimitError) as said:
        for _ in range(100):
            stage.step_values([3.0, 0.0], H)
    assert str(said.value) == ("q_true.x = 12.5002 mm is outside the travel range +/-12.5000 mm "
                               "(parameter travel.x)")
    state = XYStage.array_state(XP, [XYStage(p)], H)
    for _ in range(100):
        _, faults = XYStage.array_step(XP, state, [np.array([3.0]), np.array([0.0])], H)
        hit = [message(0) for mask, message in faults if mask[0]]
        if hit:
            break
    assert hit == [str(said.value)]


def test_the_native_layout_is_the_declared_memory():
    for name, elements in STATES.items():
        declared = CATALOGUE[name].state
        assert [n for n, _, _ in elements] == [n for n, e in declared.flat() if e.memory]
    assert [n for n, _, _ in STATES["AccelerationDOB"]] == ["w.x", "w.y", "started"]
    assert [n for n, _, _ in STATES["TaskFrameContour"]] == [
        "has_frame", "n.x", "n.y", "integral_n", "integral_t", "i_c.x", "i_c.y", "e_n", "e_t"]


def test_the_metrics_frame_is_the_blocks_hold_over_a_series():
    # at rest, moving along +x, slowing below v_min (the frame held), along +y
    vx = np.array([0.0, 0.0, 0.01, 0.01, 1e-6, 0.0, 0.0])
    vy = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1e-6, 0.02])
    nx, ny = reference_frame(vx, vy, v_min=1e-5)
    np.testing.assert_array_equal(nx, [0, 0, 0, 0, 0, 0, 1])  # the normal right of travel
    np.testing.assert_array_equal(ny, [0, 0, -1, -1, -1, -1, 0])
    has, mx, my = False, 0.0, 0.0
    from components.arrays import SCALAR
    for k in range(len(vx)):
        _, has, mx, my, _ = hold_frame(SCALAR, 1e-5, has, mx, my, vx[k], vy[k])
        assert (mx, my) == (nx[k], ny[k])


def test_eqs_24_and_28_are_each_others_transpose():
    nx, ny = 0.6, -0.8
    e_n, e_t = frame_errors(nx, ny, 3e-6, -1e-6)
    assert (e_n, e_t) == pytest.approx((0.6 * 3e-6 + 0.8 * 1e-6, 0.8 * 3e-6 - 0.6 * 1e-6))
    assert frame_to_axes(nx, ny, e_n, e_t) == pytest.approx((3e-6, -1e-6), rel=1e-12)


# --- a new block: its class and its catalogue entry, nothing else ------------------------

@dataclass(frozen=True)
class ProbeParams:
    k: float = param(7000.0, "A/m", "gain on e_n", nonnegative=True)
    v_min: float = param(1e-5, "m/s", "speed below which the frame is held", positive=True)


def probe_update(xp, p, x, u, h):
    """i_c = -k e_n along Eq. 15's normal."""
    has_frame, nx, ny, i_cx, i_cy, e_n, _ = x
    qrx, qry, vx, vy, qx, qy = u
    _, has_frame, nx, ny, speed = hold_frame(xp, p.v_min, has_frame, nx, ny, vx, vy)
    en, _ = frame_errors(nx, ny, qx - qrx, qy - qry)
    jx, jy = frame_to_axes(nx, ny, -p.k * en, 0.0)
    return (has_frame, nx, ny, xp.where(has_frame, jx, i_cx), xp.where(has_frame, jy, i_cy),
            xp.where(has_frame, en, e_n), speed)


class ProbeContour(Block):
    PARAMS = ProbeParams
    INPUTS = (*xy("q_ref", "m", "reference position"), *xy("v_ref", "m/s", "reference velocity"),
              *xy("q", "m", "measured position"))
    OUTPUTS = (*xy("i_c", "A", "correction current"), Port("e_n", "m", "contour error, Eq. 24"))
    STATE = State((*frame_state(*OUTPUTS), SPEED), outputs=("i_c", "e_n"),
                  faults=(nan_input("speed", "v_ref"), Fault("e_n", "probe: NaN", when="has_frame")))
    update = staticmethod(probe_update)


def test_a_new_block_is_its_class_and_its_entry(monkeypatch):
    from components.catalogue import BlockSpec
    from orchestration.tuning.linearize import linearize

    entry = BlockSpec("ProbeContour", ProbeContour, ProbeParams, "sampled", "a probe", "",
                      fixed_step=True, roles=("Contour",))
    monkeypatch.setitem(CATALOGUE, "ProbeContour", entry)
    assert [e.name for e in held_outputs(ProbeContour.OUTPUTS)] == ["i_c", "e_n"]
    b = ProbeContour()
    # moving along +x with the stage 1 um left of the path: e_n = -1 um, i_c pushes right
    assert b.step_values([0.0, 0.0, 0.01, 0.0, 0.0, 1e-6], H) == pytest.approx([0.0, -0.007, -1e-6])
    with pytest.raises(SignalError, match=r"^input 'v_ref' is NaN$"):
        b.step_values([0.0, 0.0, math.nan, 0.0, 0.0, 0.0], H)
    loop, = linearize([({}, 0.3)], blocks={"Contour": "ProbeContour"})
    assert "Contour.n.x" in loop.labels and "Contour.e_n" in loop.labels
    assert loop.spectral_radius < 1.0


def test_a_declaration_that_does_not_hold_together_is_refused():
    from components.block import Element, StateError

    with pytest.raises(StateError, match=r"state elements \['nope'\] are not declared"):
        State((Element("a", "1", "a"),), outputs=("nope",))
    with pytest.raises(StateError, match="per-axis elements first"):
        State((Element("s", "1", "shared"), Element("q", "m", "q", axes=True)), outputs=("q",),
              per_axis=True)
    with pytest.raises(StateError, match=r"XYStage has no state element 'q_z'"):
        XYStage().set_state(q_z=1.0)
