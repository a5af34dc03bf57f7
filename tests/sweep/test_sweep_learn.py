"""``[sweep] learn`` (issue 28 item 1): the Reference role's learning block in every run of
a sweep, as ``--learn`` on the command line; without it (or ``none``) the sweep is the one
it was, run ids and columns alike."""

from __future__ import annotations

import pytest

from orchestration.sweep import SweepError, parse_sweep
from orchestration.sweep.worker import ReferenceOutcome, run_point, run_points

BASE = {"sweep": {"name": "t", "backend": "direct"}, "base": [{"experiment": "circle"}]}
RC = "RepetitiveControl"


def _sweep(**head):
    return parse_sweep({**BASE, "sweep": {**BASE["sweep"], **head}})


def test_learn_is_in_every_point_and_a_column_and_none_is_no_learning() -> None:
    plain, learned, none = _sweep(), _sweep(learn=RC), _sweep(learn="none")
    assert {p.learn for p in learned.points} == {RC} and len(learned.points) == 2
    assert "learn" in learned.columns and "learn" not in plain.columns
    # learning makes other runs; none is the sweep without the key
    assert not {p.run_id for p in plain.points} & {p.run_id for p in learned.points}
    assert [p.run_id for p in none.points] == [p.run_id for p in plain.points]
    assert none.columns == plain.columns and {p.learn for p in none.points} == {None}


def test_a_learning_block_that_does_not_fit_the_role_is_refused() -> None:
    with pytest.raises(SweepError, match=r"\[sweep\] learn: .*AccelerationDOB"):
        _sweep(learn="AccelerationDOB")


@pytest.mark.integration
def test_the_points_learn_on_the_direct_and_the_batch_backends() -> None:
    from orchestration.experiments import EXPERIMENTS

    reference = ReferenceOutcome(EXPERIMENTS[0].reference())  # the 5-lap circle of the base
    plain, learned = _sweep(), _sweep(learn=RC)
    rows = {}
    for name, sweep in (("plain", plain), ("learned", learned)):
        rows[name] = [run_point(p, reference, "direct", sweep.order, sweep.step_size, None,
                                False)[0] for p in sweep.points]
    assert [r["status"] for r in rows["learned"]] == ["ok", "ok"]
    assert [r["learn"] for r in rows["learned"]] == [RC, RC]
    for p, q in zip(rows["plain"], rows["learned"], strict=True):
        assert q["mean_abs_e_contour_um"] < p["mean_abs_e_contour_um"]
    batch = [row for row, _ in run_points(list(learned.points), reference, learned.order,
                                          learned.step_size, False)]
    for direct, row in zip(rows["learned"], batch, strict=True):
        assert row["status"] == "ok"
        assert row["mean_abs_e_contour_um"] == pytest.approx(direct["mean_abs_e_contour_um"],
                                                             rel=1e-9)
