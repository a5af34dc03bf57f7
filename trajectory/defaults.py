"""The choices and default values of trajectory generation, importable without numpy.

The command line builds its ``--help`` from these, so ``contouring trajectory --help``
needs neither OpenCV, scipy nor ruckig; the modules that use them import them from here.
"""

from __future__ import annotations

from components.table import SAMPLE_PERIOD

#: Boundary tracers of Section 3.1: OpenCV contours or the paper's tracking window.
METHODS = ("contour", "tracking")
#: Sense of traversal as the image is seen.
DIRECTIONS = ("ccw", "cw")
#: Which pixels are the shape (auto: the border is background).
POLARITIES = ("auto", "dark", "light")

#: Default limit of the tangential acceleration during the ramps, m/s2.
DEFAULT_MAX_ACCEL = 1.0
#: Default limit of the tangential jerk during the ramps, m/s3.
DEFAULT_MAX_JERK = 100.0

#: The paper's sampling period (10 kHz control loop), s.
DEFAULT_SAMPLE_TIME = SAMPLE_PERIOD
#: The paper's first experiment: 15 mm/s, m/s.
DEFAULT_FEED = 0.015
#: Number of EFD harmonics n (Eq. 16).
DEFAULT_HARMONICS = 30
#: Feed profiles of exact paths: the paper's constant feed, or limited by the axes.
FEED_PROFILES = ("constant", "limited")
#: File suffixes read as CAD drawings (trajectory.cad), not as images.
DRAWING_SUFFIXES = (".svg", ".dxf", ".csv")
#: File suffixes read as G-code part programs (trajectory.gcode).
GCODE_SUFFIXES = (".ngc", ".nc", ".gcode")
#: What ``rapids`` does with G0 moves: keep them (at the rapid feed) or leave them out.
RAPIDS = ("keep", "skip")
#: Most samples a reference may have: 200 s at 10 kHz.  Making a trajectory needs about
#: 0.8 kB of memory per sample (measured: 0.35 GB for 236 000 samples), its CSV 170 B, so
#: the limit means about 1.6 GB and 0.34 GB.  The estimate is made before any array exists.
MAX_SAMPLES = 2_000_000
