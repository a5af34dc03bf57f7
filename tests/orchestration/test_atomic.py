"""The atomic-output rule: a requested file is complete or absent."""

import stat

import pytest

from orchestration.atomic import atomic_output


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
