"""Roles of the loop: which block fits which role, and the refusals (issue 17, item 1)."""

from __future__ import annotations

import pytest

from components.catalogue import CATALOGUE, fill, for_role
from components.ports import Port
from components.roles import CONTOUR, PLANT, ROLES, RoleError, misfit, role, source_role


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_every_entry_fits_each_role_it_declares(name):
    entry = CATALOGUE[name]
    assert entry.roles, f"{name} declares no role"
    for r in entry.roles:
        assert fill(r, name) is entry


def test_every_role_that_must_be_filled_has_a_block():
    for r in ROLES:
        assert for_role(r.name) or r.optional


def test_a_block_in_the_wrong_role_is_refused_naming_the_ports_and_units():
    with pytest.raises(RoleError) as exc:
        fill(CONTOUR, "XYStage")
    text = str(exc.value)
    assert "XYStage" in text and CONTOUR in text
    assert "i.x [A]" in text  # an input the role does not offer
    assert "i_c.x [A], i_c.y [A] are missing" in text  # outputs the role needs


def test_a_unit_mismatch_is_named():
    r = role(CONTOUR)
    problems = misfit(r, [Port("q.x", "mm", "")], [Port("i_c.x", "A", ""), Port("i_c.y", "mA", "")])
    assert problems == ["input q.x is in mm, the role offers it in m",
                        "output i_c.y is in mA, the role needs A"]


def test_a_block_using_a_subset_of_the_offered_ports_fits():
    # a contour block may read a_ref (curvature feed-forward) or leave v out
    r = role(CONTOUR)
    inputs = [p for p in r.offers if not p.name.startswith("v.")]
    assert misfit(r, inputs, r.needs) == []


def test_unknown_role_lists_the_roles():
    with pytest.raises(RoleError, match="Reference, Contour, Controller, Plant"):
        role("Amplifier")


def test_signals_come_from_the_role_that_needs_them_as_outputs():
    filled = [r.name for r in ROLES]
    assert source_role("i_c.x", filled) == CONTOUR
    assert source_role("q.y", filled) == PLANT
    assert source_role("i_c.x", [r for r in filled if r != CONTOUR]) is None
