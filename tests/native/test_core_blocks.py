"""The native core's blocks against the Python blocks, bit for bit, on hand-made cases.

Each case steps the Python block (``components``, the specification) and the C block
(``fmus/native/core``) side by side on the same inputs and compares every output of every
step by its bits (``struct.pack``: stricter than ``==``, it tells 0.0 from -0.0).  The
inputs cover what each law branches on: the amplifier's limit, friction at rest and in
pre-sliding, ripple, bias, quantization, both velocity measurements; both readings of
Eq. 21, both observer discretizations, the observer off; a reference at rest before, during
and after motion (no frame, the frame held), the reaching law's exponent and unit, the
contour current off; the polar block at its centre.  Skipped only where no C compiler is
found.
"""

from __future__ import annotations

import ctypes
import math
import random
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from components.catalogue import spec
from components.parameters import ParameterError, SignalError, with_values
from components.stage import TravelLimitError
from fmus.native.core import BlockError, Core, build, compiler, load

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="no C compiler found: the native core cannot be built")

H = 1e-4
STEPS = 1200


@pytest.fixture(scope="module")
def core():
    return load()


def bits(values) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def stage_inputs(n: int, seed: int, amplitude: float = 3.5) -> list[list[float]]:
    """Currents [A]: a 40 Hz cosine beyond the +/-3 A limit with noise (sign reversals: the
    pre-sliding regime), zero for the first 20 steps (the stage at rest: v = 0 exactly) and
    steps 300-420 (coasting against friction)."""
    rng = random.Random(seed)
    out = []
    for k in range(n):
        if k < 20 or 300 <= k < 420:
            out.append([0.0, 0.0])
            continue
        c = math.cos(2 * math.pi * 40 * (k - 20) * H)
        out.append([amplitude * c + rng.gauss(0, 0.2), -amplitude * 0.7 * c + rng.gauss(0, 0.2)])
    return out


def contour_inputs(name: str, n: int, seed: int) -> list[list[float]]:
    """The block's inputs on a circle of 150 um at 15 mm/s with noisy measurements: the
    reference at rest for the first 40 steps and steps 500-560 (Eq. 15 undefined), the
    measured position at the circle's centre for the first 3 steps (the polar block's
    direction undefined)."""
    rng = random.Random(seed)
    R, w = 150e-6, 100.0
    names = [p.name for p in spec(name).inputs]
    out = []
    for k in range(n):
        t = k * H
        moving = not (k < 40 or 500 <= k < 560)
        c, s = math.cos(w * t), math.sin(w * t)
        sig = {"q_ref.x": R * c, "q_ref.y": R * s,
               "v_ref.x": -R * w * s if moving else 0.0, "v_ref.y": R * w * c if moving else 0.0,
               "a_ref.x": -R * w * w * c if moving else 0.0,
               "a_ref.y": -R * w * w * s if moving else 0.0}
        sig["q.x"] = 0.0 if k < 3 else sig["q_ref.x"] + rng.gauss(0, 2e-6)
        sig["q.y"] = 0.0 if k < 3 else sig["q_ref.y"] + rng.gauss(0, 2e-6)
        sig["v.x"] = sig["v_ref.x"] + rng.gauss(0, 5e-4)
        sig["v.y"] = sig["v_ref.y"] + rng.gauss(0, 5e-4)
        sig["i_c.x"], sig["i_c.y"] = rng.gauss(0, 0.1), rng.gauss(0, 0.1)
        out.append([sig[p] for p in names])
    return out


def compare(core, name: str, values: dict, inputs: list[list[float]], refusals: bool = False) -> None:
    """Step the Python and the C block on ``inputs``: every output bit-equal, every step.  With
    ``refusals``, where the Python block refuses a step the C block must refuse it in the same
    words (and the run ends there); without, every step must be taken."""
    entry = spec(name)
    py = entry.block(with_values(entry.defaults(), values))
    native = core[name]
    p = native.parameters(py.params)
    x, y = native.init(p)
    assert bits(y) == bits(py.output_values())
    for k, u in enumerate(inputs):
        try:
            expected = py.step_values(u, H)
        except (ValueError, RuntimeError) as exc:
            if not refusals:
                raise
            with pytest.raises(BlockError) as got:
                native.step(p, x, u, k * H, H)
            assert str(got.value) == f"{name}: {exc}"
            return
        got = native.step(p, x, u, k * H, H)
        if bits(got) != bits(expected):
            diff = [(o.name, e, g) for o, e, g in zip(entry.outputs, expected, got, strict=True)
                    if struct.pack("<d", e) != struct.pack("<d", g)]
            pytest.fail(f"{name} {values} step {k}: {diff}")


STAGE_CASES = [
    {},  # the calibrated stage: friction, 0.1 um encoder, filtered velocity
    {"velocity_mode": "ideal"},
    {"resolution.x": 0.0, "resolution.y": 0.0},
    {"friction.x": False, "friction.y": False},  # no disturbance: one exact step
    {"friction.x": False, "ripple_amplitude.x": 0.3, "ripple_phase.x": 0.4,
     "ripple_amplitude.y": 0.2, "F_bias.y": -0.15},
    {"ripple_amplitude.x": 0.3, "F_bias.x": 0.2, "n_substeps": 7, "velocity_cutoff": 500.0},
    {"Fc.x": 0.0, "Fs.x": 0.0},  # friction on with no friction level: the bristles relax
    {"q0.x": 1.5e-7, "q0.y": -2.5e-7, "i_max.x": 1.0, "Kt.y": 2.0, "M.y": 0.5},  # half-way codes
]


@pytest.mark.parametrize("values", STAGE_CASES, ids=lambda v: ",".join(v) or "defaults")
def test_xystage_equals_python(core, values):
    # a coasting stage without friction drifts: a travel of 0.5 m keeps it in range
    compare(core, "XYStage", {"travel.x": 0.5, "travel.y": 0.5, **values}, stage_inputs(STEPS, 1))


DOB_CASES = [{"feedback": f, "discretization": d, "dob": o}
             for f in ("parallel", "cascaded") for d in ("zoh", "continuous") for o in (True, False)]


@pytest.mark.parametrize("values", DOB_CASES, ids=lambda v: "-".join(map(str, v.values())))
def test_acceleration_dob_equals_python(core, values):
    values = {**values, "Kp.y": 300.0, "Mn.y": 0.8, "g": 700.0}
    compare(core, "AccelerationDOB", values, contour_inputs("AccelerationDOB", STEPS, 2))


CONTOUR_CASES = [
    ("SlidingModeContour", {}),
    ("SlidingModeContour", {"alpha": 0.6}),
    ("SlidingModeContour", {"length_unit": 1e-3, "k2": 3.0, "C22": 400.0}),
    ("SlidingModeContour", {"alpha": 0.75, "length_unit": 1e-3}),
    ("SlidingModeContour", {"enabled": False}),
    ("SlidingModeContour", {"v_min": 0.02}),  # below v_min all the time: no frame ever
    ("CrossCoupledContour", {}),
    ("CrossCoupledContour", {"Ki": 4.9e5, "Kd": 3.0}),
    ("CrossCoupledContour", {"enabled": False, "Ki": 1e5}),
    ("VariableGainCrossCoupled", {}),
    ("VariableGainCrossCoupled", {"Ki": 2e5, "v_min": 1e-3}),
    ("TaskFrameContour", {}),
    ("TaskFrameContour", {"Kp_n": 9000.0, "Ki_n": 3e5, "Kd_t": 4.0, "Ki_t": 1e5, "Kff": 0.07}),
    ("TaskFrameContour", {"enabled": False, "Kff": 0.07}),
    ("PolarContour", {}),
    ("PolarContour", {"Ki": 3e5, "centre_x": 1e-6, "R": 149e-6}),
    ("PolarContour", {"enabled": False}),
]


@pytest.mark.parametrize(("name", "values"), CONTOUR_CASES,
                         ids=[f"{n}-{','.join(v) or 'defaults'}" for n, v in CONTOUR_CASES])
def test_contour_blocks_equal_python(core, name, values):
    compare(core, name, values, contour_inputs(name, STEPS, 3))


def _has_fma() -> bool:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            return any(line.startswith("flags") and " fma " in f"{line} " for line in info)
    except OSError:
        return False


@pytest.mark.skipif(not _has_fma(), reason="the CPU has no FMA: nothing to contract")
def test_a_build_with_contraction_allowed_keeps_the_bits(tmp_path):
    """GCC's GNU dialect contracts a * b + c into an FMA where the CPU has one (a build
    without -ffp-contract=off: fmpy compile, a target's toolchain): the sources switch it off
    themselves (common.h), so such a build gives the same bits.  Without that pragma such a
    build differed from Python in 25 of the 26 hand cases of this file (measured)."""
    hostile = Core(build(tmp_path, flags=("-std=gnu11", "-O2", "-march=haswell")))
    compare(hostile, "XYStage", {"travel.x": 0.5, "travel.y": 0.5}, stage_inputs(STEPS, 1))
    for name, values in [*CONTOUR_CASES[:4], ("AccelerationDOB", DOB_CASES[1])]:
        compare(hostile, name, values, contour_inputs(name, STEPS, 3))


ALL = ("XYStage", "AccelerationDOB", "SlidingModeContour", "CrossCoupledContour",
       "VariableGainCrossCoupled", "TaskFrameContour", "PolarContour")


@pytest.mark.parametrize("name", ALL)
def test_a_nan_input_is_refused_naming_it_and_the_state_kept(core, name):
    native = core[name]
    p = native.parameters()
    u0 = stage_inputs(5, 4)[4] if name == "XYStage" else contour_inputs(name, 100, 4)[99]
    for k, port in enumerate(spec(name).inputs):
        x, _ = native.init(p)
        native.step(p, x, u0, 0.0, H)
        before = bits(x)
        u = list(u0)
        u[k] = math.nan
        with pytest.raises(BlockError, match=rf"^{name}: input '{port.name}' is NaN$"):
            native.step(p, x, u, H, H)
        assert bits(x) == before


@pytest.mark.parametrize("name", ALL)
def test_a_bad_step_size_is_refused(core, name):
    native = core[name]
    p = native.parameters()
    x, _ = native.init(p)
    for h in (0.0, -1e-4, math.inf, math.nan):
        with pytest.raises(BlockError, match="step size 'h' must be a positive finite number"):
            native.step(p, x, [0.0] * native.nu, 0.0, h)


def test_an_infinite_input_that_makes_the_current_nan_is_refused_as_in_python(core):
    """The DOB's own check (a NaN current out of infinite inputs), in the Python's words."""
    u = [0.0] * 12
    u[6] = u[0] = math.inf  # q.x = q_ref.x = inf: e_p = NaN
    py = spec("AccelerationDOB").block()
    with pytest.raises(SignalError) as expected:
        py.step_values(u, H)
    native = core["AccelerationDOB"]
    p = native.parameters()
    x, _ = native.init(p)
    with pytest.raises(BlockError) as got:
        native.step(p, x, u, 0.0, H)
    assert str(got.value) == f"AccelerationDOB: {expected.value}"


def test_the_stage_beyond_its_travel_is_refused_as_in_python(core):
    values = {"travel.y": 1e-5, "friction.y": False}
    py = spec("XYStage").block(with_values(spec("XYStage").defaults(), values))
    native = core["XYStage"]
    p = native.parameters(py.params)
    x, _ = native.init(p)
    for k in range(1000):
        try:
            py.step_values([0.0, 3.0], H)
        except TravelLimitError as exc:
            with pytest.raises(BlockError) as got:
                native.step(p, x, [0.0, 3.0], k * H, H)
            assert str(got.value) == f"XYStage: {exc}"
            assert "parameter travel.y" in str(exc)
            return
        native.step(p, x, [0.0, 3.0], k * H, H)
    pytest.fail("the stage never reached its travel")


@pytest.mark.parametrize(("name", "values"), [
    ("XYStage", {"M.x": -1.0}),
    ("XYStage", {"Fs.y": math.nan}),
    ("XYStage", {"sigma1.x": -0.5}),
    ("XYStage", {"n_substeps": 0}),
    ("AccelerationDOB", {"g": 0.0}),
    ("SlidingModeContour", {"k1": -3.0}),
    ("PolarContour", {"R": -1e-4}),
])
def test_parameters_out_of_range_are_refused_in_the_python_words(core, name, values):
    with pytest.raises(ParameterError) as expected:
        with_values(spec(name).defaults(), values)
    native = core[name]
    with pytest.raises(BlockError) as got:
        native.init(native.parameters(values))
    assert str(got.value) == f"{name}: {expected.value}"


def test_an_unknown_parameter_name_is_refused_naming_it(core):
    with pytest.raises(BlockError, match=r"^XYStage: unknown parameter\(s\) \['M\.z'\]; known: "):
        core["XYStage"].parameters({"M.z": 0.3})


@pytest.mark.parametrize(("name", "values", "message"), [
    ("XYStage", {"velocity_mode": 2.0},
     "parameter 'velocity_mode' must be the index (0 to 1) of one of filtered,ideal, got 2.0"),
    ("XYStage", {"friction.x": 0.5}, "parameter 'friction.x' must be 0 (false) or 1 (true), got 0.5"),
    ("XYStage", {"n_substeps": 2.5}, "parameter 'n_substeps' must be a whole number, got 2.5"),
    ("AccelerationDOB", {"sample_period": 0.0}, "parameter 'sample_period' must be > 0, got 0.0"),
])
def test_values_only_a_flat_array_can_hold_are_refused(core, name, values, message):
    native = core[name]
    with pytest.raises(BlockError, match=f"^{name}: {message}$".replace("(", r"\(").replace(")", r"\)")):
        native.init(native.parameters(values))


def test_hypot_round_and_power_are_pythons(core):
    """What the core computes for math.hypot (CPython's own algorithm, not the C library's,
    which differs in about 0.5 % of random arguments), round and ** (the C library's pow)."""
    lib = core.lib
    for fn, argtypes in ((lib.core_hypot, [ctypes.c_double] * 2), (lib.core_round, [ctypes.c_double]),
                         (lib.core_pow, [ctypes.c_double] * 2)):
        fn.restype, fn.argtypes = ctypes.c_double, argtypes
    rng = random.Random(5)
    same = struct.Struct("<d").pack
    for _ in range(20000):
        scale = 10.0 ** rng.uniform(-320, 300)
        a, b = rng.uniform(-1, 1) * scale, rng.uniform(-1, 1) * scale * 10.0 ** rng.uniform(-20, 0)
        assert same(lib.core_hypot(a, b)) == same(math.hypot(a, b)), (a, b)
        assert same(lib.core_hypot(b, a)) == same(math.hypot(b, a)), (b, a)
        r = rng.uniform(-1e6, 1e6)
        assert same(lib.core_round(r)) == same(float(round(r))), r
        base, exponent = abs(a) / scale, rng.uniform(0.05, 3.0)
        assert same(lib.core_pow(base, exponent)) == same(base ** exponent), (base, exponent)
    for a, b in ((0.0, 0.0), (-0.0, 3.0), (math.inf, math.nan), (3.0, 4.0), (5e-324, 5e-324)):
        assert same(lib.core_hypot(a, b)) == same(math.hypot(a, b))
    for r in (0.5, 1.5, 2.5, -0.5, -0.4, -2.5, 4503599627370497.0):  # ties to even, no -0.0
        assert same(lib.core_round(r)) == same(float(round(r)))
    assert same(lib.core_pow(0.0, 0.5)) == same(0.0 ** 0.5)
    assert same(lib.core_pow(1.0, 2.5)) == same(1.0 ** 2.5)


#: Parameters the random draws leave at their defaults: the step's own (the FMU checks it),
#: the stage's start and travel (a run beyond the travel is the travel test's).
FIXED = {"sample_period", "q0.x", "q0.y", "travel.x", "travel.y"}


def draw_parameters(data, name: str) -> dict:
    """Random parameter values about the block's defaults: each real scaled by 0.1 .. 10
    (kept at 0 where its default is 0, or drawn in a small range where it may be signed), a
    Boolean either way, a choice any of them, the sub-steps 1 .. 8."""
    values = {}
    for p in load()[name].layout.parameters:
        if p.name in FIXED:
            continue
        if p.choices:
            values[p.name] = data.draw(st.sampled_from(p.choices))
        elif p.kind == "BOOLEAN":
            values[p.name] = data.draw(st.booleans())
        elif p.kind == "INTEGER":
            values[p.name] = data.draw(st.integers(1, 8))
        elif p.start != 0.0:
            values[p.name] = p.start * 10.0 ** data.draw(st.floats(-1.0, 1.0))
        elif p.lo < 0.0:  # a signed value of default 0: a phase, a bias, a centre
            values[p.name] = data.draw(st.floats(-1e-3, 1e-3)) * (1e3 if p.unit in ("rad", "N") else 1.0)
    return values


@pytest.mark.parametrize("name", ALL)
@settings(max_examples=15, deadline=None, database=None, derandomize=True)
@given(data=st.data())
def test_random_parameters_and_inputs_equal_python(name, data):
    """Any parameters in their ranges, any seed of the inputs: the same bits, or the same
    refusal in the same words."""
    values = draw_parameters(data, name)
    seed = data.draw(st.integers(0, 10**6))
    compare(load(), name, values,
            stage_inputs(60, seed) if name == "XYStage" else contour_inputs(name, 60, seed),
            refusals=True)
