"""Outputs never destroy inputs (issue 21): every command refuses, before anything runs
(exit 2, one line), an output that is one of its inputs or another of its outputs (the
same file, not only the same spelling), and an output that is not a regular file."""

from __future__ import annotations

import os
import shutil
import stat

import pytest

from components.common.atomic import OutputError, atomic_output, check_outputs
from orchestration.experiments import SHAPES_DIR
from orchestration.results import result_files
from trajectory.table import sidecar_path


@pytest.fixture
def ref_csv(circle_reference_csv):
    return circle_reference_csv(0.01)  # 100 samples: every refusal comes before the run


def run_args(ref_csv, *extra):
    return ["run", "--reference", ref_csv, "--backend", "direct", "--quiet", *extra]


def snapshot(*paths):
    return {p: p.read_bytes() for p in paths}


def test_run_out_onto_its_reference_is_refused_and_the_table_survives(refused, ref_csv):
    before = snapshot(ref_csv, sidecar_path(ref_csv))
    refused(run_args(ref_csv, "--out", ref_csv), code=2, names=["--out", "--reference", "overwritten"])
    assert snapshot(ref_csv, sidecar_path(ref_csv)) == before


def test_the_same_file_under_another_name_is_caught(refused, ref_csv, tmp_path):
    before = ref_csv.read_bytes()
    hard, soft = tmp_path / "hard.csv", tmp_path / "soft.csv"
    os.link(ref_csv, hard)
    soft.symlink_to(ref_csv)
    dotted = tmp_path / "." / ref_csv.name
    for alias in (hard, soft, dotted):
        refused(run_args(ref_csv, "--out", alias), code=2, names=["--out", "the input --reference"])
    assert ref_csv.read_bytes() == before and soft.is_symlink()


def test_the_reference_sidecar_is_an_input_too(refused, ref_csv):
    side = sidecar_path(ref_csv)
    before = side.read_bytes()
    refused(run_args(ref_csv, "--out", side), code=2, names=["--out", str(side.name)])
    assert side.read_bytes() == before


def test_two_outputs_onto_one_file_are_refused_before_anything_is_written(refused, ref_csv, tmp_path):
    png = tmp_path / "r.png"
    refused(run_args(ref_csv, "--out", png, "--plot", png), code=2,
            names=["--plot", "r.png", "also the output --out"], absent=[png, sidecar_path(png)])


def test_a_partial_name_colliding_with_an_input_is_refused(refused, ref_csv, tmp_path):
    # run.csv's partial name is run.partial.csv: a run cut short would replace that input
    partial_ref = tmp_path / "run.partial.csv"
    shutil.copy(ref_csv, partial_ref)
    shutil.copy(sidecar_path(ref_csv), sidecar_path(partial_ref))
    before = partial_ref.read_bytes()
    refused(["run", "--reference", partial_ref, "--backend", "direct", "--quiet", "--out",
             tmp_path / "run.csv"], code=2, names=["--out", "run.partial.csv"])
    assert partial_ref.read_bytes() == before


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_a_device_is_refused_not_replaced(refused, ref_csv, device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    refused(run_args(ref_csv, "--out", device), code=2, names=[device, "character device"])
    assert stat.S_ISCHR(os.stat(device).st_mode)  # still the device node, not a 2.7 MB CSV


def test_a_fifo_is_refused_not_replaced(refused, ref_csv, tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    refused(run_args(ref_csv, "--out", fifo), code=2, names=["pipe.csv", "FIFO"])
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


@pytest.mark.integration
def test_trajectory_plot_onto_its_image_is_refused_and_the_image_survives(refused, tmp_path):
    image = tmp_path / "shape.png"
    shutil.copy(SHAPES_DIR / "circle.png", image)
    before = image.read_bytes()
    out = tmp_path / "s.csv"
    refused(["trajectory", image, "--size-mm", "0.3", "--out", out, "--plot", image], code=2,
            names=["--plot", "the input IMAGE"], absent=[out, sidecar_path(out)])
    assert image.read_bytes() == before


def test_export_ssp_and_the_container_refuse_their_reference_as_out(refused, ref_csv):
    before = ref_csv.read_bytes()
    refused(["export-ssp", "--reference", ref_csv, "--out", ref_csv], code=2,
            names=["--out", "--reference"])
    refused(["fmus", "container", "--reference", ref_csv, "--out", sidecar_path(ref_csv)],
            code=2, names=["--out", "--reference"])
    assert ref_csv.read_bytes() == before


def test_fmus_build_refuses_a_device_or_file_as_its_folder(refused, ref_csv):
    refused(["fmus", "build", "--reference", ref_csv, "--out", "/dev/null"], code=2,
            names=["/dev/null", "not a folder"])
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_sweep_refuses_an_output_that_is_one_of_its_bases(refused, ref_csv, tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    base = out / "results.csv"  # the reference table a base reads, where results.csv would go
    shutil.copy(ref_csv, base)
    shutil.copy(sidecar_path(ref_csv), sidecar_path(base))
    before = base.read_bytes()
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nname = "s"\nbackend = "direct"\ncontrollers = ["acceleration"]\n'
                    '[[base]]\nreference = "sweep/results.csv"\n')
    refused(["sweep", spec, "--out", out, "--quiet"], code=2,
            names=["--out", "results.csv", "[[base]]"])
    assert base.read_bytes() == before and sorted(p.name for p in out.iterdir()) == [
        "results.csv", "results.csv.json"]


def test_check_outputs_names_the_parameter(tmp_path):
    a = tmp_path / "a.csv"
    a.write_text("x\n")
    with pytest.raises(OutputError, match=r"out .*a\.csv is the input reference") as info:
        check_outputs({"reference": a}, {"out": tmp_path / "." / "a.csv"})
    assert info.value.parameter == "out"
    # distinct files pass, whether or not they exist; None is skipped
    check_outputs({"reference": a, "other": None}, {"out": tmp_path / "b.csv", "plot": None})


def test_result_files_lists_sidecars_and_partial_names(tmp_path):
    assert [p.name for p in result_files(tmp_path / "r.csv")] == [
        "r.csv", "r.csv.json", "r.partial.csv", "r.partial.csv.json"]
    assert [p.name for p in result_files(tmp_path / "r.parquet")] == ["r.parquet", "r.partial.parquet"]


def test_atomic_output_never_replaces_a_device(tmp_path):
    with pytest.raises(OutputError, match="character device"), atomic_output("/dev/null") as tmp:
        tmp.write_text("x")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_write_error_names_the_file_not_its_temporary(tmp_path, disk_fault):
    disk_fault("read-only folder")
    with pytest.raises(PermissionError) as info, atomic_output(tmp_path / "L.fmu"):
        pass
    assert info.value.filename == str(tmp_path / "L.fmu") and ".tmp" not in str(info.value)


def test_sweep_refuses_a_base_image_where_an_axis_figure_would_go(refused, tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    image = out / "plot_feed.png"  # the figure of the axis "feed" would replace it
    shutil.copy(SHAPES_DIR / "circle.png", image)
    before = image.read_bytes()
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nname = "s"\nbackend = "direct"\ncontrollers = ["acceleration"]\n'
                    '[[base]]\nimage = "sweep/plot_feed.png"\nsize = 0.0003\n'
                    '[vary]\nfeed = [0.01, 0.02]\n')
    refused(["sweep", spec, "--out", out, "--quiet"], code=2, names=["--out", "plot_feed.png", "[[base]]"])
    assert image.read_bytes() == before


def test_the_library_writers_never_replace_a_device_either(tmp_path):
    import numpy as np
    import pandas as pd

    from trajectory.table import COLUMNS, ReferenceTable, TableError

    t = np.arange(3) * 1e-4
    table = ReferenceTable(pd.DataFrame(dict.fromkeys(COLUMNS, t)))
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    for target in ("/dev/null", fifo):
        with pytest.raises(TableError, match="not a regular file"):
            table.to_csv(target)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert not os.path.exists("/dev/null.json")



def test_circle_test_refuses_a_device_as_its_folder(refused):
    refused(["circle-test", "--size-mm", "0.3", "--out", "/dev/null"], code=2,
            names=["--out /dev/null", "character device, not a folder"])
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
