"""The one helper that makes an archive's FMUs (orchestration.engines.cache.loop_fmus), for
the SSP export and the container alike: the player built with the table, the other blocks
from the FMU cache, and no cache player built only to be replaced."""

import shutil
import warnings
import zipfile

from fmpy import read_model_description

from fmus import FMU_NAMES
from orchestration.engines import cache
from orchestration.engines.cache import RebuildWarning, loop_fmus
from orchestration.engines.run_description import describe
from trajectory.table import ReferenceTable


def test_the_player_carries_the_table_and_the_cache_player_is_never_built(fmu_dir, tmp_path,
                                                                           monkeypatch, circle_csv):
    # a current cache of every block but the player, which it lacks
    store = tmp_path / "cache"
    store.mkdir()
    for name in FMU_NAMES:
        if name != "TrajectoryReference":
            shutil.copyfile(fmu_dir / f"{name}.fmu", store / f"{name}.fmu")
    monkeypatch.setattr(cache, "DEFAULT_FMU_DIRS", {2: store, 3: tmp_path / "cache3"})
    table = ReferenceTable.read_csv(circle_csv)  # 500 samples of 1e-4 s
    system = describe(table, source="player", v_ahead=None, a_ahead=None).system
    with warnings.catch_warnings():
        warnings.simplefilter("error", RebuildWarning)  # nothing of the cache rebuilt
        built = loop_fmus(system, table, tmp_path / "work")
    assert sorted(built) == sorted({c.kind for c in system.components})
    assert not (store / "TrajectoryReference.fmu").exists()
    assert built["TrajectoryReference"].parent == tmp_path / "work"
    assert all(built[k] == store / f"{k}.fmu" for k in built if k != "TrajectoryReference")
    with zipfile.ZipFile(built["TrajectoryReference"]) as zf:
        carried = zf.read("resources/reference.csv")
    assert carried == table.to_csv(tmp_path / "ref.csv").read_bytes()
    md = read_model_description(str(built["TrajectoryReference"]))
    assert len(table) == 500 and md.defaultExperiment.stopTime == repr(0.05)  # 500 steps
