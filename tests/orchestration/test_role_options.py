"""The roles' options are made from the role table (issue 26 item 7, issue 28 item 1):
``--<flag> NAME|none`` for each role with a :class:`components.roles.Pick`, on every
command that builds the loop; ``--learn none`` is the loop without the option."""

from __future__ import annotations

import dataclasses
import json

import click
import pytest
from click.testing import CliRunner

from components.catalogue import for_role
from components.roles import CONTOUR, PICKED, REFERENCE, ROLES, Pick, Role, role
from orchestration.cli import main
from orchestration.cli.common import role_choices, role_options_for


def _command(roles):
    @click.command()
    @role_options_for(roles)
    def command(picked):
        click.echo(repr(sorted(picked.items())))

    return command


def test_a_role_added_to_a_copy_of_the_table_gets_its_option() -> None:
    wobble = Role("Wobble", "a role of this test", (), (), optional=True,
                  pick=Pick("wobble", "The block of the wobble role."))
    roles = (*PICKED, wobble)
    runner = CliRunner()
    help_text = runner.invoke(_command(roles), ["--help"]).output
    assert "--wobble [none]" in help_text and "The block of the wobble role." in help_text
    assert runner.invoke(_command(roles), ["--wobble", "none"]).output.strip() == \
        "[('Wobble', 'none')]"
    # without the entry, no option
    assert runner.invoke(_command(PICKED), ["--wobble", "none"]).exit_code == 2
    # each option given lands in picked under its role; none given: nothing
    both = runner.invoke(_command(roles), ["--contour", "none", "--learn", "RepetitiveControl"])
    assert both.output.strip() == "[('Contour', 'none'), ('Reference', 'RepetitiveControl')]"
    assert runner.invoke(_command(roles), []).output.strip() == "[]"


def test_the_choices_are_the_catalogues_blocks_for_the_role() -> None:
    assert [r.name for r in PICKED] == [REFERENCE, CONTOUR]  # the roles in stepping order
    assert role_choices(role(CONTOUR)) == (*for_role(CONTOUR), "none")
    # the Reference role offers only the blocks that read the loop: not the plain player
    assert "TrajectoryReference" in for_role(REFERENCE)
    assert role_choices(role(REFERENCE)) == ("RepetitiveControl", "none")
    # a pick that takes sources offers the plain player too
    sources = dataclasses.replace(role(REFERENCE).pick, sources=True)
    assert role_choices(dataclasses.replace(role(REFERENCE), pick=sources)) == \
        (*for_role(REFERENCE), "none")
    assert {r.name for r in ROLES if r.pick is None} == {"Controller", "Plant"}


@pytest.mark.parametrize("command", ["run", "paper", "circle-test", "export-ssp"])
def test_every_command_that_builds_the_loop_has_the_options(command) -> None:
    out = CliRunner().invoke(main, [command, "--help"]).output
    assert "--learn [RepetitiveControl|none]" in out and "--contour [" in out


def test_the_container_has_the_options() -> None:
    out = CliRunner().invoke(main, ["fmus", "container", "--help"]).output
    assert "--learn [RepetitiveControl|none]" in out and "--contour [" in out


def test_learn_none_is_the_run_without_the_option(circle_reference_csv, tmp_path) -> None:
    ref = circle_reference_csv(0.02)
    outs = []
    for extra in ([], ["--learn", "none"]):
        out = tmp_path / f"run{len(outs)}.csv"
        res = CliRunner().invoke(main, ["run", "--reference", str(ref), "--backend", "direct",
                                        "--quiet", "--out", str(out), *extra])
        assert res.exit_code == 0, res.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1] and len(outs[0]) > 10_000


def test_learn_refuses_a_fractional_look_ahead_and_a_reference_that_is_not_periodic(circle_reference_csv,
                                                              tmp_path) -> None:
    ref = str(circle_reference_csv(0.02))
    res = CliRunner().invoke(main, ["run", "--reference", ref, "--backend", "direct",
                                    "--learn", "RepetitiveControl", "--v-ahead", "0.5"])
    assert res.exit_code == 2
    assert "plays whole samples ahead: --v-ahead must be a whole number" in res.output
    # the analytic circle has no record of laps: not periodic, said before any run
    res = CliRunner().invoke(main, ["run", "--reference", ref, "--backend", "direct",
                                    "--learn", "RepetitiveControl"])
    assert res.exit_code == 2 and "not periodic: it has no record of laps" in res.output
    # an archive's RepetitiveControl FMU takes its lap period from the table's record too
    res = CliRunner().invoke(main, ["export-ssp", "--reference", ref, "--out",
                                    str(tmp_path / "a.ssp"), "--learn", "RepetitiveControl"])
    assert res.exit_code == 2 and "not periodic: it has no record of laps" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "a.ssp").exists()


@pytest.mark.integration
def test_circle_test_learns_with_learn(tmp_path) -> None:
    runs = {}
    for name, extra in (("plain", []), ("rc", ["--learn", "RepetitiveControl"])):
        out = tmp_path / name
        res = CliRunner().invoke(main, ["circle-test", "--size-mm", "0.3", "--feed-mm-s", "15",
                                        "--laps", "3", "--out", str(out), *extra])
        assert res.exit_code == 0, res.output
        runs[name] = json.loads((out / "circle_test.json").read_text())
    assert runs["rc"]["learn"] == "RepetitiveControl" and "learn" not in runs["plain"]
    # the ISO 230-4 bidirectional deviation G(b) over the cruise (3 laps: the last two
    # learned) falls well below the plain loop's (measured: 5.41 -> 0.53 um)
    assert runs["rc"]["Gb_um"] < 0.2 * runs["plain"]["Gb_um"]


@pytest.mark.integration
def test_paper_runs_take_the_learning_block(tmp_path) -> None:
    from orchestration.experiments import EXPERIMENTS, run_paper

    kwargs = {"backend": "direct", "experiments": (EXPERIMENTS[0],)}
    plain = run_paper(tmp_path / "plain", **kwargs)
    learned = run_paper(tmp_path / "rc", blocks={REFERENCE: "RepetitiveControl"}, **kwargs)
    assert list(learned["status"]) == ["ok", "ok"]
    for p, q in zip(plain["mean_abs_e_contour_um"], learned["mean_abs_e_contour_um"],
                    strict=True):
        assert q < p  # every run of the circle learns over its 5 laps
    sidecar = tmp_path / "rc" / "circle_acceleration_contour.csv.json"
    assert json.loads(sidecar.read_text())["blocks"][REFERENCE] == "RepetitiveControl"
