"""Self-contained FMUs: numpy-free code, a fresh virtual environment with only fmpy (FMI 2.0
and FMI 3.0 FMUs), several FMUs (also of different builds) in one process that has imported
the project."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fmus import FMU_NAMES
from fmus.build import PACKAGE_PREFIX, source_tag

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]

#: Run before the FMU code: make numpy and the project unimportable (after fmpy is imported).
BLOCKER = textwrap.dedent('''
    import sys, importlib.abc
    BLOCKED = {"numpy", "pandas", "scipy", "components", "fmus", "orchestration", "trajectory"}
    for name in [m for m in sys.modules if m.split(".")[0] in BLOCKED]:
        del sys.modules[name]
    class Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"{name} is blocked in this test")
    sys.meta_path.insert(0, Blocker())
''')

#: Extract each FMU given on the command line (fmpy needs numpy for that), then block numpy
#: and run 200 steps of each through FMU2Slave or FMU3Slave (by its FMI version).
RUN_FMUS = textwrap.dedent('''
    import sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    loaded = [(read_model_description(path), extract(path)) for path in sys.argv[1:]]
''') + BLOCKER + textwrap.dedent('''
    for md, unzipdir in loaded:
        fmi3 = md.fmiVersion == "3.0"
        fmu = (FMU3Slave if fmi3 else FMU2Slave)(
            guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="fresh")
        fmu.instantiate()
        if fmi3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        set_real, get_real = (fmu.setFloat64, fmu.getFloat64) if fmi3 else (fmu.setReal, fmu.getReal)
        for k in range(200):
            if ins:
                set_real(ins, [1e-3] * len(ins))
            fmu.doStep(k * 1e-4, 1e-4)
            y = get_real(outs)
        fmu.terminate()
        fmu.freeInstance()
        print("ran", md.fmiVersion, md.modelName, y[0])
    assert "numpy" not in sys.modules, "the FMU code imported numpy"
    print("numpy imported by the FMUs:", "numpy" in sys.modules)
''')


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    return env


def test_bundled_code_imports_with_numpy_blocked(unzipped: dict[str, Path], tmp_path: Path) -> None:
    script = BLOCKER + textwrap.dedent('''
        import sys
        resources = sys.argv[1]
        sys.path.insert(0, resources)
        module = open(resources + "/slavemodule.txt").read().strip()
        cls = getattr(__import__(module), sys.argv[2])
        slave = cls(instance_name="plain", resources=resources)
        slave.exit_initialization_mode()
        ins = [vr for vr, v in slave.vars.items() if v.causality.name == "input"]
        slave.set_real(ins, [1e-3] * len(ins))
        assert slave.do_step(0.0, 1e-4), slave.log_queue
        assert "numpy" not in sys.modules
        assert not any(m.split(".")[0] == "components" for m in sys.modules)
        print("ok", module)
    ''')
    for name in FMU_NAMES:
        out = subprocess.run([sys.executable, "-I", "-c", script, str(unzipped[name] / "resources"), name],
                             capture_output=True, text=True, cwd=tmp_path, env=_clean_env(), timeout=60)
        assert out.returncode == 0, out.stderr
        assert out.stdout.startswith(f"ok {name}_")


def test_fresh_venv_with_only_fmpy(fmu_dir: Path, fmu3_dir: Path, tmp_path: Path) -> None:
    """Both FMI versions' FMUs, each set in its own process.

    Needs the package index (network), as this machine and CI have."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    pip = subprocess.run([str(python), "-m", "pip", "install", "-q", "--disable-pip-version-check", "fmpy"],
                         capture_output=True, text=True, timeout=300, env=_clean_env())
    assert pip.returncode == 0, f"pip install fmpy failed (network?):\n{pip.stderr[-2000:]}"
    listed = subprocess.run([str(python), "-m", "pip", "list", "--format=freeze"], capture_output=True,
                            text=True, check=True).stdout.lower()
    assert "pythonfmu" not in listed and "contouring" not in listed
    for version, directory in (("2.0", fmu_dir), ("3.0", fmu3_dir)):
        paths = [str(directory / f"{n}.fmu") for n in FMU_NAMES]
        out = subprocess.run([str(python), "-I", "-c", RUN_FMUS, *paths], capture_output=True, text=True,
                             cwd=tmp_path, env=_clean_env(), timeout=120)
        assert out.returncode == 0, out.stdout + out.stderr
        assert out.stdout.count(f"ran {version} ") == len(FMU_NAMES)
        assert "numpy imported by the FMUs: False" in out.stdout


def test_several_fmus_and_builds_in_one_process_with_the_project(
    fmi, fmu_dir: Path, unzipped: dict[str, Path], tmp_path: Path
) -> None:
    import components  # the project's own package is loaded in this process

    # a second build from modified sources (another "version"), made in a copy of the tree
    tree = tmp_path / "tree"
    for package in ("components", "fmus"):
        shutil.copytree(ROOT / package, tree / package, ignore=shutil.ignore_patterns("__pycache__"))
    stage = tree / "components" / "stage.py"
    stage.write_text(stage.read_text().replace('"true position"', '"true position, version 2"'))
    other = tmp_path / "other"
    code = f"from fmus.build import build_fmus; build_fmus({str(other)!r}, names=['XYStage'])"
    build = subprocess.run([sys.executable, "-c", code],
                           cwd=tree, capture_output=True, text=True, timeout=120,
                           env={**_clean_env(), "PYTHONPATH": str(tree)})
    assert build.returncode == 0, build.stderr
    from fmpy import extract, read_model_description

    other_dir = Path(extract(str(other / "XYStage.fmu"), unzipdir=str(tmp_path / "other_x")))
    descriptions = {v.name: v.description for v in read_model_description(str(other_dir)).modelVariables}
    assert "version 2" in descriptions["q_true.x"]
    drivers = [fmi.Driver(unzipped[name], instance=f"{name}-1") for name in FMU_NAMES]
    stages = [drivers[FMU_NAMES.index("XYStage")],
              fmi.Driver(unzipped["XYStage"], instance="XYStage-2"),
              fmi.Driver(other_dir, instance="XYStage-v2")]
    drivers += stages[1:]
    try:
        for k in range(100):
            for d in drivers:
                d.step(k * 1e-4, 1e-4, [1e-3] * len(d.inputs))
        assert stages[0].outputs_now() == stages[1].outputs_now() == stages[2].outputs_now()
    finally:
        for d in drivers:
            d.close()
    tags = {m.split(".")[0] for m in sys.modules if m.startswith(PACKAGE_PREFIX)}
    assert PACKAGE_PREFIX + source_tag() in tags
    assert len(tags) >= 2  # both builds' code loaded side by side
    assert components.__file__.startswith(str(ROOT))  # the project's package is untouched


#: Many instances of one FMU in one process, every third with an invalid parameter (which
#: pythonfmu 0.7 and pythonfmu3 0.3 answer by releasing the class, instance and log queue too
#: often), half of
#: those terminated after the fatal status as careless importers do, the Python object of
#: each instance dropped at once, the garbage collector run after each: an object freed
#: while still referenced crashes the process.
MANY_INSTANCES = textwrap.dedent('''
    import gc, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    unzipdir = extract(sys.argv[1])
    md = read_model_description(unzipdir)
    fmi3 = md.fmiVersion == "3.0"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]

    def instance(k):
        fmu = (FMU3Slave if fmi3 else FMU2Slave)(
            guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"i{k}")
        fmu.instantiate(loggingOn=False, **({"logMessage": lambda *a: None} if fmi3 else {}))
        set_real = fmu.setFloat64 if fmi3 else fmu.setReal
        if k % 3 == 0:
            set_real([vr["M.x"]], [-1.0])
        if not fmi3:
            fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        try:
            fmu.exitInitializationMode()
        except Exception:
            if k % 2 == 0:
                fmu.terminate()
            fmu.freeInstance()
            return None
        set_real([vr["i.x"], vr["i.y"]], [1e-3, 1e-3])
        fmu.doStep(0.0, 1e-4)
        y = (fmu.getFloat64 if fmi3 else fmu.getReal)(outs)
        fmu.terminate()
        fmu.freeInstance()
        return y

    results = []
    for k in range(30):
        results.append(instance(k))
        gc.collect()
    module = sys.modules[md.coSimulation.modelIdentifier + "_" + md.version.rpartition("+")[2]]
    print("failed", results.count(None), "class", module.XYStage.__name__, "q.x", results[1][0])
''')


@pytest.mark.parametrize("version", [2, 3])
def test_many_instances_and_invalid_parameters_in_one_process(fmu_dir: Path, fmu3_dir: Path, tmp_path: Path,
                                                              version: int) -> None:
    directory = fmu_dir if version == 2 else fmu3_dir
    out = subprocess.run([sys.executable, "-c", MANY_INSTANCES, str(directory / "XYStage.fmu")],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr  # -11: a segmentation fault
    assert "failed 10 class XYStage q.x 0.0" in out.stdout
