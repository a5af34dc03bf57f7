"""``contouring fmus build --gains``: the tuned block's FMU starts at the gains of a
``contouring tune`` file, runs as the direct backend with those gains, the other FMUs are the
default ones, a file of another block is refused, and the FMU cache keeps the two apart."""

from __future__ import annotations

import hashlib
import json
import shutil
import tomllib
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from fmpy import read_model_description

from components.catalogue import default_parameters, variables
from components.catalogue import spec as block_spec
from fmus import FMU_NAMES
from fmus._adapter import START_FILE
from fmus.build import BuildError, build_fmus, stale_fmus
from fmus.description import identity_problem
from orchestration.cli import main
from orchestration.engines.cache import RebuildWarning, build_paper_fmus, ensure_fmus, start_values
from orchestration.engines.fmu_check import fmu_problems
from orchestration.results import Results
from orchestration.run import run
from orchestration.tuning.gains import origin, parameters_for
from trajectory.circle import paper_circle

GAINS = Path(__file__).resolve().parents[2] / "orchestration" / "data" / "gains"
SMC = GAINS / "SlidingModeContour.toml"
BASELINE = GAINS / "none.toml"
#: gains file -> (the --contour it is for, the FMU that carries its gains)
CASES = {SMC: ("SlidingModeContour", "SlidingModeContour"), BASELINE: ("none", "AccelerationDOB"),
         GAINS / "CrossCoupledContour.toml": ("CrossCoupledContour", "CrossCoupledContour")}


def _file_gains(path: Path) -> dict[str, float]:
    """The gains as the TOML file spells them, by FMU parameter: ``"Contour.k1"`` -> ``"k1"``
    (read with tomllib here, not through the project's reader)."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    return {key.partition(".")[2]: value for key, value in data["gains"].items()}


def _tuned(path: Path) -> dict:
    block, _ = CASES[path]
    return {"start_values": start_values(parameters_for(path, block), {"Contour": block}),
            "origin": origin(path)}


def _starts(fmu: Path) -> dict[str, str]:
    return {v.name: v.start for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "parameter"}


@pytest.mark.integration
@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("path", list(CASES), ids=lambda p: p.stem)
def test_the_tuned_fmu_declares_the_files_gains_as_start_values(path, fmi_version, fmu_dir, fmu3_dir,
                                                                tmp_path):
    _, name = CASES[path]
    fmu = build_paper_fmus(tmp_path, [name], fmi_version=fmi_version, **_tuned(path))[name]
    starts = _starts(fmu)
    gains = _file_gains(path)
    for parameter, value in gains.items():  # the exact float: its shortest repr
        assert starts[parameter] == repr(value), parameter
        assert float(starts[parameter]) == value
    default = _starts((fmu_dir if fmi_version == 2 else fmu3_dir) / f"{name}.fmu")
    assert {k: v for k, v in starts.items() if k not in gains} == \
           {k: v for k, v in default.items() if k not in gains}  # every other start unchanged
    assert all(default[p] != starts[p] for p in gains)
    # the slave itself holds them (an importer that sets nothing runs with them), the GUID
    # is the one of the content, and the FMU names where its values came from
    assert fmu_problems(fmu) == [] and identity_problem(fmu) is None
    with zipfile.ZipFile(fmu) as zf:
        record = json.loads(zf.read(f"resources/{START_FILE}"))
    assert record["start"] == {p: repr(v) for p, v in gains.items()}
    assert record["origin"]["gains_file"] == path.name
    assert record["origin"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert record["origin"]["tune"]["block"] == CASES[path][0]
    assert record["origin"]["provenance"]["git_commit"] == \
           tomllib.loads(path.read_text())["provenance"]["git_commit"]
    md = read_model_description(str(fmu))
    assert START_FILE in md.description and md.description.startswith(block_spec(name).summary)


@pytest.mark.integration
@pytest.mark.parametrize("path", [SMC, BASELINE], ids=lambda p: p.stem)
def test_the_tuned_fmus_run_as_the_direct_backend_with_the_gains(path, fmu_dir, tmp_path, fmi):
    """The FMU run sets no parameter: the tuned values are the FMU's own start values."""
    block, name = CASES[path]
    for other in ("XYStage", "AccelerationDOB", "SlidingModeContour"):  # only the tuned one built
        shutil.copyfile(fmu_dir / f"{other}.fmu", tmp_path / f"{other}.fmu")
    build_paper_fmus(tmp_path, [name], **_tuned(path))
    table = paper_circle()
    loop = {"blocks": {"Contour": block}}
    fmu = run(table, backend="fmi", fmu_dir=tmp_path, **loop)
    direct = run(table, backend="direct", parameters=parameters_for(path, block), **loop)
    default = run(table, backend="direct", **loop)
    assert fmu.complete and direct.complete, fmu.error
    assert list(fmu.df.columns) == list(direct.df.columns)
    fmi.assert_round_off(fmu.df.to_numpy(), direct.df.to_numpy())
    # the gains change the run (by more than 1 nm of contour error): the comparison tells
    # an FMU that ran its defaults from one that ran the gains
    assert abs(default.df["e_contour"] - direct.df["e_contour"]).max() > 1e-9


def _tuned_set(defaults: Path, out: Path, fmi_version: int = 2, **tuned) -> Path:
    """``out`` holding the FMUs of ``defaults`` with the ones ``tuned`` names (``start_values``
    and ``origin`` of :func:`build_paper_fmus`, by default the SMC gains file's) rebuilt."""
    tuned = tuned or _tuned(SMC)
    out.mkdir()
    for name in FMU_NAMES:
        shutil.copyfile(defaults / f"{name}.fmu", out / f"{name}.fmu")
    build_paper_fmus(out, list(tuned["start_values"]), fmi_version=fmi_version, **tuned)
    return out


@pytest.mark.integration
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_a_run_on_tuned_fmus_records_the_gains_they_ran_with(fmi_version, fmu_dir, fmu3_dir, tmp_path):
    """The results name the values the tuned FMU started at, not the catalogue's defaults:
    the gains file's exactly, every parameter it does not cover at its default."""
    tuned = _tuned_set(fmu_dir if fmi_version == 2 else fmu3_dir, tmp_path / "tuned", fmi_version)
    table = paper_circle()
    res = run(table, backend={2: "fmi", 3: "fmi3"}[fmi_version], fmu_dir=tuned)
    direct = run(table, backend="direct")
    assert res.complete, res.error
    recorded, sources = res.attrs["parameters"]["Contour"], res.attrs["parameter_sources"]["Contour"]
    gains = _file_gains(SMC)
    defaults = default_parameters("SlidingModeContour")
    assert set(recorded) == {"kind", *defaults}
    for parameter, value in gains.items():  # the file's float, bit for bit
        assert type(recorded[parameter]) is float and recorded[parameter] == value, parameter
        assert recorded[parameter] != defaults[parameter]
    for parameter, value in defaults.items():
        if parameter not in gains:
            assert type(recorded[parameter]) is type(value) and recorded[parameter] == value, parameter
    assert set(sources.values()) == {"fmu start value"}  # the run set no Contour parameter
    # the FMUs the gains do not touch record what the direct backend records
    assert {c: p for c, p in res.attrs["parameters"].items() if c != "Contour"} == \
           {c: p for c, p in direct.attrs["parameters"].items() if c != "Contour"}
    assert res.attrs["parameter_sources"]["Plant"]["q0.x"] == "set"
    assert direct.attrs["parameter_sources"]["Contour"]["k1"] == "default"


@pytest.mark.integration
def test_a_set_value_wins_over_the_tuned_start_value_in_the_sidecar(fmu_dir, tmp_path, fmi,
                                                                    circle_reference_csv):
    """``contouring run --fmu-dir tuned --set Contour.k1=50``: the sidecar records 50 for k1
    and the file's gains for the rest, and those are what ran: the direct backend given
    the recorded values gives the same run."""
    tuned = _tuned_set(fmu_dir, tmp_path / "tuned")
    out = tmp_path / "run.csv"
    result = CliRunner().invoke(main, ["run", "--reference", str(circle_reference_csv()),
                                       "--fmu-dir", str(tuned), "--set", "Contour.k1=50",
                                       "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    sidecar = json.loads(out.with_name(out.name + ".json").read_text())
    recorded, sources = sidecar["parameters"]["Contour"], sidecar["parameter_sources"]["Contour"]
    gains = _file_gains(SMC)
    assert recorded["k1"] == 50.0 and sources["k1"] == "set"
    for parameter in set(gains) - {"k1"}:
        assert recorded[parameter] == gains[parameter] and sources[parameter] == "fmu start value"
    ran = Results.read(out)
    values = {f"{c}.{p}": v for c, params in ran.attrs["parameters"].items()
              for p, v in params.items() if p != "kind"}
    direct = run(circle_reference_csv(), backend="direct", parameters=values)
    assert list(ran.df.columns) == list(direct.df.columns)
    fmi.assert_round_off(ran.df.to_numpy(), direct.df.to_numpy())


@pytest.mark.integration
def test_the_saturated_fraction_counts_at_the_current_limit_the_fmu_ran_with(fmu_dir, tmp_path):
    """An XYStage FMU that starts at i_max = 0.5 A (the default 3 A): the applied current never
    exceeds 0.5 A, so a fraction counted at the default limit would be 0; the metric counts the
    steps at 0.5 A, as its definition does (either axis at the limit)."""
    limit = 0.5
    tuned = _tuned_set(fmu_dir, tmp_path / "tuned",
                       start_values={"XYStage": {"i_max.x": limit, "i_max.y": limit}},
                       origin={"note": "a lower current limit"})
    res = run(paper_circle(), backend="fmi", fmu_dir=tuned)
    assert res.complete, res.error
    plant = res.attrs["parameters"]["Plant"]
    assert plant["i_max.x"] == plant["i_max.y"] == limit == float(_starts(tuned / "XYStage.fmu")["i_max.x"])
    assert res.attrs["parameter_sources"]["Plant"]["i_max.y"] == "fmu start value"
    applied = np.abs(res.df[["i_applied.x", "i_applied.y"]].to_numpy())
    assert applied.max() <= limit < default_parameters("XYStage")["i_max.x"]
    at_limit = (applied >= limit * (1 - 1e-12)).any(axis=1)
    assert at_limit.any()
    assert res.metrics["saturated_fraction"] == at_limit.mean()


@pytest.mark.integration
def test_cli_builds_the_set_with_only_the_tuned_fmu_changed(fmu_dir, tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["fmus", "build", "--gains", str(SMC), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"built {len(FMU_NAMES)} FMUs (FMI 2.0)" in result.output
    assert "SlidingModeContour.fmu  (" in result.output and f"start values from {SMC}" in result.output
    for name in FMU_NAMES:
        same = (out / f"{name}.fmu").read_bytes() == (fmu_dir / f"{name}.fmu").read_bytes()
        assert same == (name != "SlidingModeContour"), name
    tuned = read_model_description(str(out / "SlidingModeContour.fmu"))
    assert tuned.guid != read_model_description(str(fmu_dir / "SlidingModeContour.fmu")).guid


@pytest.mark.parametrize("args, names", [
    (["--gains", str(GAINS / "CrossCoupledContour.toml")],
     [GAINS / "CrossCoupledContour.toml", "is for the block CrossCoupledContour",
      "the FMUs are built for SlidingModeContour", "--contour"]),
    (["--gains", str(SMC), "--contour", "CrossCoupledContour"],
     [SMC, "is for the block SlidingModeContour", "the FMUs are built for CrossCoupledContour"]),
    (["--gains", str(BASELINE)], [BASELINE, "is for the block none", "built for SlidingModeContour"]),
], ids=["other-block", "other-contour", "baseline-without-contour-none"])
def test_cli_refuses_a_gains_file_of_another_block(args, names, tmp_path, refused):
    out = tmp_path / "out"
    refused(["fmus", "build", *args, "--out", out], code=2, names=names, absent=[out])


@pytest.mark.parametrize("args, names", [
    (["--gains", str(SMC)], ["--gains needs --out", "FMU cache"]),
    (["--contour", "none"], ["--contour", "give --gains too"]),
])
def test_cli_refuses_gains_into_the_cache_and_contour_alone(args, names, tmp_path, refused,
                                                            monkeypatch):
    monkeypatch.setenv("CONTOURING_FMUS_CACHE", str(tmp_path / "cache"))
    refused(["fmus", "build", *args], code=2, names=names, absent=[tmp_path / "cache"])


@pytest.mark.integration
def test_the_cache_keeps_default_and_tuned_fmus_apart(fmu_dir, tmp_path):
    tuned = _tuned(SMC)
    folder = tmp_path / "cache"
    folder.mkdir()
    for name in FMU_NAMES:
        shutil.copyfile(fmu_dir / f"{name}.fmu", folder / f"{name}.fmu")
    # a default FMU is not the tuned one: stale for the gains, and not replaced unasked
    assert stale_fmus(folder) == ()
    assert stale_fmus(folder, start_values=tuned["start_values"]) == ("SlidingModeContour",)
    with pytest.raises(BuildError, match="already exist"):
        build_paper_fmus(folder, ["SlidingModeContour"], overwrite=False, **tuned)
    build_paper_fmus(folder, ["SlidingModeContour"], **tuned)
    # ... and the tuned one is stale for a run of the defaults: rebuilt, never handed to it
    assert stale_fmus(folder, start_values=tuned["start_values"]) == ()
    assert stale_fmus(folder) == ("SlidingModeContour",)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ensure_fmus(folder)
    assert [w.category for w in caught] == [RebuildWarning]
    assert "SlidingModeContour" in str(caught[0].message) and "start values" in str(caught[0].message)
    assert (folder / "SlidingModeContour.fmu").read_bytes() == \
           (fmu_dir / "SlidingModeContour.fmu").read_bytes()


def test_start_values_for_an_fmu_not_built_or_a_parameter_it_lacks_are_refused(tmp_path):
    with pytest.raises(BuildError, match=r"start values for \['SlidingModeContour'\], which this "
                                         r"build does not make"):
        build_fmus(tmp_path / "out", names=["XYStage"], start_values={"SlidingModeContour": {"k1": 1.0}})
    with pytest.raises(BuildError, match="start values of XYStage: unknown parameter"):
        build_fmus(tmp_path / "out", names=["XYStage"], start_values={"XYStage": {"k1": 1.0}})
    with pytest.raises(BuildError, match=r"start values of SlidingModeContour: .*k1"):
        build_fmus(tmp_path / "out", names=["SlidingModeContour"],
                   start_values={"SlidingModeContour": {"k1": -1.0}})
    assert not (tmp_path / "out").exists()
    # the catalogue's parameters are what the start values may name (sample_period is not one)
    assert "sample_period" in {v.name for v in variables(block_spec("SlidingModeContour"))}
    with pytest.raises(BuildError, match="unknown parameter"):
        build_fmus(tmp_path / "out", names=["SlidingModeContour"],
                   start_values={"SlidingModeContour": {"sample_period": 2e-4}})
