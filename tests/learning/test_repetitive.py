"""RepetitiveControl on a pure sinusoidal disturbance of the lap frequency, by hand.

Toy loop: the measured position is the command one sample late plus a disturbance,
q(n) = q_cmd(n-1) + d(n), d = D sin(2 pi n / N), the table at rest (q_ref = 0), so the loop
is T = z^-1 and the lead p = 1 makes L T = gamma.  With N = 100.5 samples (a fractional lap)
the memory is read halfway between two samples: the mean of the two, which scales a
sinusoid of the lap's period by cos(pi / N) with no phase; the binomial FIR of 2m + 1 taps
scales it by cos^{2m}(pi / N).  So Q_eff = cos^{2m+1}(pi / N) and, lap to lap,
e_{l+1} = Q_eff (1 - gamma) e_l + (1 - Q_eff) d: with gamma = 1 the disturbance is removed to
(1 - Q_eff) D from the second lap on (0.44 % of it for m = 4), and its first lap is d itself.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from components.learning import RepetitiveControl, RepetitiveParams, binomial
from components.parameters import ParameterError
from trajectory.table import COLUMNS, ReferenceTable

H = 1e-4
LAP = 100.5
M = 4


@pytest.fixture
def rest_table(tmp_path):
    n = 800
    data = pd.DataFrame({c: np.zeros(n) for c in COLUMNS})
    data["t"] = np.arange(n) * H
    return str(ReferenceTable(data, {"source": "rest"}).to_csv(tmp_path / "rest.csv"))


def _amplitude(x: np.ndarray, n: np.ndarray) -> float:
    w = 2 * math.pi / LAP
    basis = np.column_stack([np.sin(w * n), np.cos(w * n)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(*coef))


def test_lap_disturbance_removed_to_the_stated_level(rest_table) -> None:
    D = 1e-6
    rc = RepetitiveControl(RepetitiveParams(table=rest_table, lap_period=LAP * H, gain=1.0,
                                            lead=1, taps=M))
    cmd = rc.output_values()[:2]
    errors = []
    for n in range(700):
        d = D * math.sin(2 * math.pi * n / LAP)
        q = [cmd[0] + d, cmd[1] + 0.5 * d]
        errors.append(q)
        cmd = rc.step_values(q, H)[:2]
    e = np.array(errors)
    n = np.arange(len(e))
    first = n < LAP - 2 * M - 2  # before the memory reaches back to lap 1
    third = (n >= 2 * LAP + 2 * M + 2) & (n < 3 * LAP)  # lap 3, its windows inside lap 2
    level = 1 - math.cos(math.pi / LAP) ** (2 * M + 1)
    assert level == pytest.approx(0.0044, abs=1e-4)  # the stated level: 0.44 % of D
    assert _amplitude(e[first, 0], n[first]) == pytest.approx(D, rel=1e-9)
    assert _amplitude(e[third, 0], n[third]) == pytest.approx(level * D, rel=2e-3)
    assert _amplitude(e[third, 1], n[third]) == pytest.approx(0.5 * level * D, rel=2e-3)


def test_binomial_weights_sum_to_one_and_are_symmetric() -> None:
    w = binomial(3)
    assert w == [1 / 64, 6 / 64, 15 / 64, 20 / 64, 15 / 64, 6 / 64, 1 / 64]


def test_no_period_is_one_lap_and_a_lap_shorter_than_its_windows_is_refused(rest_table) -> None:
    # lap_period 0: the table's 800 samples are one lap, so within them nothing is learned:
    # the block plays the table (at rest) whatever error it sees (a run refuses a reference
    # that is not periodic before it starts: orchestration.system.played_parameters)
    rc = RepetitiveControl(RepetitiveParams(table=rest_table, lead=1, taps=M))
    assert rc.lap_samples == 800
    for _ in range(700):
        assert rc.step_values([1e-6, -1e-6], H) == [0.0] * 6
    with pytest.raises(ParameterError, match="must name a reference table"):
        RepetitiveControl(RepetitiveParams())
    with pytest.raises(ParameterError, match="at least 51 samples"):
        RepetitiveControl(RepetitiveParams(table=rest_table, lap_period=40 * H, taps=46))


def test_taps_beyond_a_finite_weight_scale_are_refused() -> None:
    """4.0 ** m overflows a double at m = 512 (2^1024): refused by name, as the native FMU
    refuses it, instead of an OverflowError from the weights."""
    assert binomial(511)[511] > 0.0 and math.isfinite(4.0 ** 511)
    with pytest.raises(OverflowError):
        binomial(512)
    with pytest.raises(ParameterError, match=r"parameter 'taps' must be at most 511 .*got 512"):
        RepetitiveParams(taps=512)


def test_lap_period_from_the_record_and_refusals() -> None:
    from orchestration.learning.ilc import LearningError
    from orchestration.learning.repetitive import lap_period

    data = pd.DataFrame({c: np.zeros(3) for c in COLUMNS})
    data["t"] = np.arange(3) * H
    five = ReferenceTable(data, {"parameters": {"laps": 5, "feed": 0.015},
                                 "summary": {"path_length_m": 5 * 2 * math.pi * 150e-6}})
    assert lap_period(five) == pytest.approx(2 * math.pi * 150e-6 / 0.015, rel=1e-12)
    one = ReferenceTable(data, {"parameters": {"laps": 1, "feed": 0.015}})
    with pytest.raises(LearningError, match="not periodic: it is 1 lap"):
        lap_period(one)
    with pytest.raises(LearningError, match="no record of laps"):
        lap_period(ReferenceTable(data, {"source": "x"}))
