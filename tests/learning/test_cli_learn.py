"""``contouring learn``: the refusals before any work, a short ILC, Ctrl-C keeping what finished."""

from __future__ import annotations

import numpy as np
import pandas as pd
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.learning.ilc import shaped
from orchestration.tuning.linearize import line_table
from trajectory.table import ReferenceTable

CIRCLE = ["--standard", "circle:radius=0.15", "--feed-mm-s", "15"]


def _line(path, n=400, feed=0.01):
    table = line_table(0.0, n, feed)
    table.to_csv(path)
    return table


def invoke(args):
    return CliRunner().invoke(main, ["learn", *args])


def test_trials_zero_refused(tmp_path):
    res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", "0", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "--trials" in res.output and "0 trials learn nothing" in res.output
    assert not (tmp_path / "o").exists()


def test_trials_that_would_fill_the_disk_refused_before_any_work(tmp_path):
    from orchestration.cli.learn import MAX_TRIAL_SAMPLES, MAX_TRIALS

    res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", str(MAX_TRIALS + 1),
                  "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and f"at most {MAX_TRIALS}" in res.output
    # (trials + 1) * samples may not pass 5,000,000: a 100,000-sample line is allowed
    # 5e6 / 1e5 - 1 = 49 trials
    _line(tmp_path / "long.csv", n=100_000)
    res = invoke(["--reference", str(tmp_path / "long.csv"), "--learn", "IterativeLearning",
                  "--trials", "50", "--out", str(tmp_path / "o")])
    assert MAX_TRIAL_SAMPLES == 5_000_000
    assert res.exit_code == 2 and "give at most 49 trials" in res.output, res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


def test_rc_on_a_reference_that_is_not_periodic_refused(tmp_path):
    res = invoke([*CIRCLE, "--laps", "1", "--learn", "RepetitiveControl", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "standard circle:radius=0.15: the reference is not periodic: it is 1 lap" in res.output
    assert not (tmp_path / "o").exists()


def test_a_learned_table_of_another_reference_refused_by_name(tmp_path):
    a = _line(tmp_path / "a.csv")
    _line(tmp_path / "b.csv", feed=0.02)
    learned = shaped(a, np.full((len(a.data), 2), 1e-7), "a.csv")
    learned.to_csv(tmp_path / "learned.csv")
    res = invoke(["--reference", str(tmp_path / "b.csv"), "--learn", "IterativeLearning",
                  "--trials", "1", "--learned", str(tmp_path / "learned.csv"),
                  "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert f"learned on the reference 'a.csv', not on '{tmp_path / 'b.csv'}'" in res.output


def test_output_folder_that_is_a_file_refused(tmp_path):
    (tmp_path / "o").write_text("x")
    res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", "1", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--out" in res.output


def test_short_ilc_writes_the_tables_and_ctrl_c_keeps_the_finished_trials(tmp_path, monkeypatch):
    _line(tmp_path / "ref.csv")
    out = tmp_path / "o"
    res = invoke(["--reference", str(tmp_path / "ref.csv"), "--learn", "IterativeLearning",
                  "--trials", "2", "--contour", "none", "--out", str(out)])
    assert res.exit_code == 0, res.output
    table = pd.read_csv(out / "trials.csv")
    assert list(table["trial"]) == [0, 1, 2]
    # the learning lowers the tracking lag of the plain run (the start from rest on the line)
    assert table["mean_abs_e_t_um"].is_monotonic_decreasing
    assert (out / "learned_2.csv").is_file() and (out / "error_vs_trial.png").is_file()
    learned = ReferenceTable.read_csv(out / "learned_0.csv")
    assert learned.metadata["learned"]["reference"] == str(tmp_path / "ref.csv")

    import orchestration.run as run_module

    real, calls = run_module.run, []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(run_module, "run", interrupted)
    out2 = tmp_path / "o2"
    res = invoke(["--reference", str(tmp_path / "ref.csv"), "--learn", "IterativeLearning",
                  "--trials", "3", "--contour", "none", "--out", str(out2)])
    assert res.exit_code == 130
    assert not (out2 / "trials.csv").exists()
    partial = pd.read_csv(out2 / "trials.partial.csv")
    assert list(partial["trial"]) == [0]


def test_run_with_repetitive_control(tmp_path):
    ref = tmp_path / "two.csv"
    res = CliRunner().invoke(main, ["trajectory", "--standard", "circle:radius=0.15",
                                    "--feed-mm-s", "15", "--laps", "2", "--out", str(ref)])
    assert res.exit_code == 0, res.output
    out = tmp_path / "rc.csv"
    res = CliRunner().invoke(main, ["run", "--reference", str(ref), "--learn", "RepetitiveControl",
                                    "--backend", "direct", "--out", str(out)])
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out)
    e, t = np.abs(df["e_contour [m]"].to_numpy()), df["t [s]"].to_numpy()
    lap = 2 * np.pi * 0.15e-3 / 0.015
    first, second = e[t < lap].mean(), e[(t >= lap) & (t < 2 * lap)].mean()
    assert second < 0.7 * first  # learned over one lap (the plain run's second lap is worse)
    one = tmp_path / "one.csv"
    CliRunner().invoke(main, ["trajectory", "--standard", "circle:radius=0.15", "--feed-mm-s",
                              "15", "--out", str(one)])
    res = CliRunner().invoke(main, ["run", "--reference", str(one), "--learn", "RepetitiveControl",
                                    "--backend", "direct"])
    assert res.exit_code == 2 and "not periodic: it is 1 lap" in res.output


def test_learn_repetitive_writes_the_lap_table(tmp_path):
    out = tmp_path / "rc"
    res = invoke([*CIRCLE, "--laps", "2", "--learn", "RepetitiveControl", "--out", str(out)])
    assert res.exit_code == 0, res.output
    laps = pd.read_csv(out / "laps.csv")
    assert list(laps["lap"]) == ["1", "2", "rest"]
    assert laps["mean_abs_e_contour_um"].iloc[1] < laps["mean_abs_e_contour_um"].iloc[0]
    assert (out / "laps.csv.json").is_file()


def test_gain_t_only_for_the_cross_coupled_block(tmp_path):
    res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", "1", "--gain-t", "0.5",
                  "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--gain-t" in res.output


def test_an_fir_longer_than_the_lap_refused_in_one_line(tmp_path):
    # the 0.15 mm circle at 30 mm/s: a lap of 2 pi 0.15 / 30 s = 314 samples; 400 taps need
    # 400 + 0 (lead) + 2 (a_ahead) + 3 = 405
    res = invoke(["--standard", "circle:radius=0.15", "--feed-mm-s", "30", "--laps", "2",
                  "--learn", "RepetitiveControl", "--q-taps", "400", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "at least 405 samples" in res.output and "Traceback" not in res.output
    # beyond 511 taps the weights' 4.0 ** m is not a finite double: refused naming the option
    for taps in ("512", "1000"):
        res = invoke([*CIRCLE, "--laps", "2", "--learn", "RepetitiveControl", "--q-taps", taps,
                      "--out", str(tmp_path / "o")])
        assert res.exit_code == 2 and "Traceback" not in res.output
        assert f"'--q-taps': {taps} is not in the range 0<=x<=511" in res.output


def test_q_cutoff_auto_takes_l3s_choice_and_a_bad_value_is_refused(tmp_path):
    _line(tmp_path / "ref.csv")
    res = invoke(["--reference", str(tmp_path / "ref.csv"), "--learn", "IterativeLearning",
                  "--trials", "1", "--q-cutoff-hz", "fast", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--q-cutoff-hz" in res.output and "'fast'" in res.output
    res = invoke(["--reference", str(tmp_path / "ref.csv"), "--learn", "IterativeLearning",
                  "--trials", "1", "--q-cutoff-hz", "auto", "--signal", "q_true",
                  "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert "(L3) Q cutoff 500 Hz" in res.output  # Table 1's loop: 500 Hz meets (L3)
    assert pd.read_csv(tmp_path / "o" / "trials.csv")["trial"].tolist() == [0, 1]


def test_a_bad_set_is_refused_in_one_line_before_any_work(tmp_path):
    """--set goes through the blocks' own checks before the (L1) check and the trials; the
    learning block's settings are options, not Reference.* values."""
    cases = [
        (["--set", "Foo.bar=1"], "no component 'Foo'"),
        (["--set", "Plant.M.x=abc"], "parameter 'Plant.M.x' expects a float"),
        (["--set", "Plant.M.x=-1"], "parameter 'M.x' must be > 0, got -1.0"),
        (["--set", "Contour.nosuch=1"], "unknown parameter 'Contour.nosuch'"),
        (["--contour", "none", "--set", "Contour.k1=3"], "no component 'Contour'"),
    ]
    for extra, said in cases:
        res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", "1", *extra,
                      "--out", str(tmp_path / "o")])
        assert res.exit_code == 2, (extra, res.output)
        assert said in res.output and "--set" in res.output, (extra, res.output)
        assert "Traceback" not in res.output and "(L1)" not in res.output
        assert not (tmp_path / "o").exists()
    res = invoke([*CIRCLE, "--laps", "2", "--learn", "RepetitiveControl", "--set",
                  "Reference.gain=0.5", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "set by its options (--gain, --lead, --q-taps)" in res.output


def test_an_unreadable_learned_table_or_out_folder_is_one_line(tmp_path):
    (tmp_path / "plain.csv").write_text("q_ref.x,q_ref.y\n0,0\n")  # no sidecar
    res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", "1", "--learned",
                  str(tmp_path / "plain.csv"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert "--learned" in res.output and "plain.csv.json' does not exist" in res.output
    unwritable = "/proc/contouring-learn/o"  # /proc takes no new folder, not even root's
    res = invoke([*CIRCLE, "--learn", "IterativeLearning", "--trials", "1", "--out", unwritable])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert f"cannot write {unwritable}: No such file or directory" in res.output
