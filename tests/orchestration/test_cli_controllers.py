"""``contouring controllers``: every block that can fill the contour role, with its parameters."""

from __future__ import annotations

import subprocess
import sys

from click.testing import CliRunner

from components.catalogue import for_role
from components.roles import CONTOUR
from orchestration.cli import main

#: The paper's block and the four it cites, first and in this order; a block added to the
#: catalogue for the contour role is listed after them (no list here to edit).
CITED = ["SlidingModeContour", "CrossCoupledContour", "VariableGainCrossCoupled",
         "TaskFrameContour", "PolarContour"]
CONTOURS = list(for_role(CONTOUR))


def test_lists_the_blocks_with_i_c_outputs_and_their_parameters():
    assert CONTOURS[:len(CITED)] == CITED
    out = CliRunner().invoke(main, ["controllers"])
    assert out.exit_code == 0, out.output
    text = out.output
    for name in CONTOURS:
        assert f"\n{name}  " in text
    for other in ("XYStage", "AccelerationDOB", "TrajectoryReference"):
        assert other not in text
    # a parameter line each: name, default, unit, description (the design rule's values)
    assert "  Kp      = 7000 A/m  proportional gain of the PID on eps" in text
    assert "  Ki_n    = 0 A/m.s  integral gain" in text
    assert "  k1          = 10 A.s/m  control gain, normal direction (Eq. 27)" in text
    assert "  enabled   = true  apply the contour current" in text
    assert "  in: q, v   out: i_c, e_r" in text  # the polar block reads no reference
    assert "(none)  the acceleration controller alone" in text


def test_listing_imports_no_numerical_package():
    code = ("import sys\nfrom orchestration.cli import main\n"
            "try:\n    main(['controllers'])\nexcept SystemExit:\n    pass\n"
            "print(' '.join(sorted({m.partition('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(out.split("\n")[-2].split())
    assert not loaded & {"numpy", "pandas", "scipy", "fmpy", "cv2"}
