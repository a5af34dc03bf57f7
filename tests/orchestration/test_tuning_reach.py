"""docs/tuning.md Changes 6-9: the boxes of equal reach (against the catalogue and the page),
the exact maps of a contained law, containment through the start points, the |S| peak at
the corners against a hand-derived loop, and the search's budget and start points."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from components.catalogue import default_parameters
from orchestration.tuning import constraints as limits
from orchestration.tuning import reach

H = 1e-4
DOC = Path(__file__).resolve().parents[2] / "docs" / "tuning.md"


# --- equal reach ----------------------------------------------------------------------

def test_the_page_holds_the_table_generated_from_the_catalogue():
    assert reach.reach_markdown() in DOC.read_text(encoding="utf-8")


def test_every_box_spans_the_common_ranges_on_both_axes():
    """From the catalogue's nominal plant by hand: b = Ktn / Mn = 4.3 / 0.3 on x and
    4.3 / 0.9 on y; the per-axis loop's box is the common range itself, a contour gain's
    [low / b_x, high / b_y], so each axis reaches at least the common range."""
    dob = default_parameters("AccelerationDOB")
    b = {a: dob[f"Ktn.{a}"] / dob[f"Mn.{a}"] for a in "xy"}
    assert b["x"] == pytest.approx(4.3 / 0.3) and b["y"] == pytest.approx(4.3 / 0.9)
    rows = reach.law_rows()
    assert {r["law"] for r in rows} == {label for label, _, _ in reach.LAWS}
    for r in rows:
        _, low, high = reach.COMMON[r["quantity"]]
        if r["law"] == "none":
            axis = r["direction"]
            assert (r[f"{axis}_low"], r[f"{axis}_high"]) == pytest.approx((low, high))
            assert (r["low"], r["high"]) == pytest.approx((low, high))
            continue
        for a in "xy":  # every axis reaches the whole common range
            assert r[f"{a}_low"] <= low * (1 + 1e-12) and r[f"{a}_high"] >= high * (1 - 1e-12)
        if r["unit"] != "1/s":  # the gain's own box: [low / b_x, high / b_y]
            assert r["low"] == pytest.approx(low / b["x"])
            assert r["high"] == pytest.approx(high / b["y"])
    # the paper's tuned gains of the old rules (k1 120.4, C11 2757) sit inside its box
    box = reach.search_box("SlidingModeContour", ("Contour.C11", "Contour.k1"))
    assert box.inside({"Contour.k1": 120.4, "Contour.C11": 2757.0})


def test_the_physical_quantities_of_the_paper_controller_by_hand():
    """k C Ktn / Mn and k Ktn / Mn per axis (Changes 6)."""
    rows = {r["gain"]: r for r in reach.physical(
        "SlidingModeContour", {"Contour.k1": 10.0, "Contour.C11": 700.0, "Contour.k2": 2.0,
                               "Contour.C22": 50.0})}
    assert rows["Contour.C11"]["x"] == pytest.approx(10 * 700 * 4.3 / 0.3)
    assert rows["Contour.C11"]["y"] == pytest.approx(10 * 700 * 4.3 / 0.9)
    assert rows["Contour.k2"]["y"] == pytest.approx(2 * 4.3 / 0.9)
    assert rows["Contour.C22"]["quantity"] == "stiffness" and rows["Contour.C22"]["direction"] == "t"


def test_box_coordinates_round_trip_and_surface_coefficient_is_a_ratio():
    box = reach.search_box("SlidingModeContour", ("Contour.C11", "Contour.C22", "Contour.k1",
                                                  "Contour.k2"))
    g = {"Contour.C11": 2757.0, "Contour.C22": 4712.0, "Contour.k1": 120.4, "Contour.k2": 23.6}
    back = box.gains(box.coordinates_of(g))
    assert back == pytest.approx(g, rel=1e-12)
    # C11's coordinate is the stiffness b k1 C11 on x: moving k1 alone keeps b k1 C11
    u = box.coordinates_of(g)
    u[2] += 0.05
    moved = box.gains(u)
    assert moved["Contour.k1"] * moved["Contour.C11"] == pytest.approx(120.4 * 2757.0, rel=1e-12)
    tied = reach.search_box("SlidingModeContour", ("Contour.C11", "Contour.k1"),
                            reach.VARIANTS["SlidingModeContour-tied"][1])
    t = tied.gains([0.5, 0.5])
    assert t["Contour.k2"] == t["Contour.k1"] and t["Contour.C22"] == t["Contour.C11"]


# --- containment ----------------------------------------------------------------------

def test_tied_paper_controller_is_the_per_axis_pd_by_hand():
    """Kp = Kp0 + (Ktn/Mn) k C, Kv = Kv0 + (Ktn/Mn) k: Table 1 (k 10, C 700) gives
    Kp.x = 600 + 14.33 * 7000 and Kv.y = 500 + 4.778 * 10."""
    g = reach.equivalent("SlidingModeContour", {"Contour.k1": 10.0, "Contour.k2": 10.0,
                                                "Contour.C11": 700.0, "Contour.C22": 700.0},
                         None)
    assert g["Controller.Kp.x"] == pytest.approx(600 + 4.3 / 0.3 * 7000)
    assert g["Controller.Kv.y"] == pytest.approx(500 + 4.3 / 0.9 * 10)
    with pytest.raises(reach.ContainmentError, match="k1 = k2"):
        reach.equivalent("SlidingModeContour", {"Contour.k1": 10.0, "Contour.k2": 11.0,
                                                "Contour.C11": 700.0, "Contour.C22": 700.0},
                         None)
    with pytest.raises(reach.ContainmentError, match="does not contain"):
        reach.equivalent("PolarContour", {}, "TaskFrameContour")


@pytest.fixture(scope="module")
def short_training():
    import pandas as pd

    from tests.conftest import analytic_circle
    from trajectory.table import COLUMNS, ReferenceTable

    ref = analytic_circle(150e-6, 0.015, 0.03, ramp=0.01)
    speed = np.hypot(ref["v_ref.x"], ref["v_ref.y"])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * H)])
    return [("short", ReferenceTable(pd.DataFrame({"s": s, **ref})[list(COLUMNS)]))]


@pytest.mark.parametrize("source, target, gains", [
    ("SlidingModeContour", None, {"Contour.k1": 20.0, "Contour.k2": 20.0,
                                  "Contour.C11": 1000.0, "Contour.C22": 1000.0}),
    ("SlidingModeContour", "TaskFrameContour", {"Contour.k1": 20.0, "Contour.k2": 8.0,
                                                "Contour.C11": 1000.0, "Contour.C22": 2000.0}),
    ("CrossCoupledContour", "TaskFrameContour", {"Contour.Kp": 3e4, "Contour.Ki": 2e5,
                                                 "Contour.Kd": 60.0}),
])
def test_a_containing_law_tunes_to_at_least_the_contained_optimum(short_training, source,
                                                                  target, gains):
    """The contained law's gains mapped exactly (reach.equivalent) give the same objective
    within 2 % (Changes 7), and a short tune of the containing law started from them
    returns a result no worse than that start (Changes 8)."""
    from orchestration.tuning.tune import Problem, optimize

    inner = Problem(source, short_training, noise_reference=1.0)
    outer = Problem(target, short_training, noise_reference=1.0)
    mapped = reach.equivalent(source, gains, target)
    a, b = inner.evaluate_gains([gains])[0], outer.evaluate_gains([mapped])[0]
    assert a.feasible and b.feasible
    assert b.objective == pytest.approx(a.objective, rel=0.02)
    outcome = optimize(outer, 2 + 2 * 4, 0, population=4, starts={"inner": mapped})
    assert outcome.evaluated == 10 and [label for label, _ in outcome.starts] == ["defaults",
                                                                                  "inner"]
    assert outcome.best.feasible and outcome.best.objective <= b.objective


# --- (a.1) at the corners against the hand-derived loop -------------------------------

def _pd_sensitivity(omega, M, Kt, Mn, Ktn, Kp, Kv):
    """The sampled PD on a double integrator (ZOH; the controller reads q_k, v_k) with the
    true M, Kt and the nominal Mn, Ktn of the controller: S = 1 / (1 + L),
    L(z) = (Mn / Ktn)(Kp P_q + Kv P_v), P_q = (Kt/M) h^2 (z + 1) / (2 (z - 1)^2),
    P_v = (Kt/M) h / (z - 1)."""
    z = np.exp(1j * omega * H)
    P_q = Kt / M * H * H * (z + 1) / (2 * (z - 1) ** 2)
    P_v = Kt / M * H / (z - 1)
    return 1.0 / (1.0 + Mn / Ktn * (Kp * P_q + Kv * P_v))


def test_corner_sensitivity_peaks_are_the_hand_derived_loops():
    """A stiff per-axis PD without the observer (velocity ideal): the |S| peak at the
    nominal plant and at each corner (M +-30 %, Kt +-10 %) is the hand formula's worst axis
    on a dense grid; the constraint is the worst of the five (Changes 9)."""
    from orchestration.tuning.robust import linearized_constraints

    base = {"Controller.dob": False, "Plant.velocity_mode": "ideal"}
    gains = {"Controller.Kp.x": 4e5, "Controller.Kv.x": 1200.0, "Controller.Kp.y": 2e5,
             "Controller.Kv.y": 900.0}
    [(constraints, _, peaks)] = linearized_constraints(None, base, [gains])
    dense = np.linspace(2 * math.pi, math.pi / H, 200001)
    hand = {}
    for label, (m, kt) in zip(limits.PLANTS, [(1.0, 1.0), (0.7, 0.9), (0.7, 1.1), (1.3, 0.9),
                                               (1.3, 1.1)], strict=True):
        hand[label] = max(np.max(np.abs(_pd_sensitivity(
            dense, Mn * m, 4.3 * kt, Mn, 4.3, gains[f"Controller.Kp.{a}"],
            gains[f"Controller.Kv.{a}"]))) for a, Mn in (("x", 0.3), ("y", 0.9)))
    assert list(peaks) == list(limits.PLANTS)
    for label in limits.PLANTS:
        assert peaks[label] == pytest.approx(hand[label], rel=1e-4), label
    assert len({round(v, 6) for v in hand.values()}) == 5  # the corners differ
    assert constraints["sensitivity_peak"][0] == max(peaks.values())
    # the light, strong corner has the highest loop gain, hence the highest peak
    assert max(peaks, key=peaks.get) == "M-30 %,Kt+10 %"


# --- the search -----------------------------------------------------------------------

class _Quadratic:
    """A problem of two coordinates whose objective is |u - u*|^2 (every candidate feasible)."""

    names = ("a", "b")

    def __init__(self):
        self.box = reach.SearchBox(None, (
            reach.Coordinate("a", "stiffness", "1/s2", "x", 0.0, 1.0),
            reach.Coordinate("b", "damping", "1/s", "x", 0.0, 1.0)), 1.0, {})
        self.default_gains = {"a": 1.0, "b": 1.0}  # u = (0, 0)
        self.calls = []

    def _one(self, g):
        from orchestration.tuning.tune import Evaluation

        u = self.box.coordinates_of(g)
        return Evaluation(dict(g), float(np.sum((u - [0.7, 0.2]) ** 2)), {}, {})

    def evaluate_gains(self, gains):
        self.calls.append(len(gains))
        return [self._one(g) for g in gains]

    def evaluate(self, U):
        return self.evaluate_gains([self.box.gains(u) for u in U])


def test_restarts_double_the_population_within_the_budget_and_keep_the_starts():
    from orchestration.tuning.search import restarts

    problem = _Quadratic()
    best = {"a": 10 ** 0.7, "b": 10 ** 0.2}  # the optimum itself as a start point
    out = restarts(problem, 200, 0, 6, starts={"exact": best})
    assert problem.calls[0] == 2 and out.evaluated == sum(problem.calls) <= 200
    assert out.best.objective == pytest.approx(0.0, abs=1e-20)
    pops = [r.population for r in out.runs]
    assert pops[:2] == [6, 12]  # IPOP: the second run twice the first's population
    assert all(r.stopped for r in out.runs)
