"""The atomic-output rule: a requested file is complete or absent."""

import stat

import pytest

from components.common.atomic import atomic_output


def test_written_file_appears_whole_with_readable_mode(tmp_path):
    out = tmp_path / "sub" / "run.csv"
    with atomic_output(out) as tmp:
        assert tmp.parent == out.parent
        assert not out.exists()
        tmp.write_text("a,b\n1,2\n")
    assert out.read_text() == "a,b\n1,2\n"
    assert stat.S_IMODE(out.stat().st_mode) == 0o644
    assert list(out.parent.iterdir()) == [out]


def test_failure_leaves_nothing_and_keeps_an_older_file(tmp_path):
    out = tmp_path / "run.csv"
    out.write_text("old\n")
    with pytest.raises(OSError, match="disk full"), atomic_output(out) as tmp:
        tmp.write_text("half")
        raise OSError("disk full")
    assert out.read_text() == "old\n"
    assert list(tmp_path.iterdir()) == [out]


def test_files_that_belong_together_appear_together_or_not_at_all(tmp_path):
    from components.common.atomic import atomic_outputs

    csv, side = tmp_path / "ref.csv", tmp_path / "ref.json"
    side.write_text("old\n")
    with pytest.raises(OSError, match="disk full"), atomic_outputs([csv, side]) as (t_csv, t_side):
        t_csv.write_text("whole\n")  # the first is finished, the second fails
        raise OSError("disk full")
    assert sorted(tmp_path.iterdir()) == [side] and side.read_text() == "old\n"
    with atomic_outputs([csv, side]) as (t_csv, t_side):
        t_csv.write_text("a\n")
        t_side.write_text("b\n")
    assert (csv.read_text(), side.read_text()) == ("a\n", "b\n")
    assert sorted(tmp_path.iterdir()) == sorted([csv, side])  # no temporary file left


def test_a_device_among_the_outputs_refuses_them_all_before_anything_is_written(tmp_path):
    from components.common.atomic import OutputError, atomic_outputs

    with pytest.raises(OutputError, match="/dev/null is a character device") as info, \
            atomic_outputs([tmp_path / "run.csv", "/dev/null"]):
        pytest.fail("the writer must not run")
    assert info.value.parameters == ("path",) and isinstance(info.value, ValueError)
    assert list(tmp_path.iterdir()) == []
