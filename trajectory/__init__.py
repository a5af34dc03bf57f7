"""Trajectory generation from an image of a closed shape (paper Section 3).

Image -> ordered boundary points (Section 3.1) -> elliptic Fourier fit (Eq. 16) ->
jerk-limited constant-feed profile -> time-based spline approximation (Eq. 17) -> a
reference table of ``t, s, q_ref.*, v_ref.*, a_ref.*`` at :math:`T_s = 10^{-4}` s, in SI
units. Of the project this package imports only :mod:`components.table`, the
standard-library core of the table format that the TrajectoryReference FMU carries too.

Public API
----------
One call, parameters in, trajectory object out:

``generate(image, **parameters) -> Generation``
    Everything computed (boundary, EFD in px and m, feed profile, samples, table).
``generate_reference(image, **parameters) -> ReferenceTable``
    Only the table. Parameters (SI) are the fields of :class:`ReferenceParameters`:
    ``size`` [m] or ``pixel_size`` [m/px] (exactly one), ``feed`` [m/s] = 0.015,
    ``harmonics`` = 30, ``method`` = "contour" | "tracking", ``direction`` = "ccw" | "cw",
    ``laps`` = 1, ``sample_time`` [s] = 1e-4, ``max_accel`` [m/s2] = 1,
    ``max_jerk`` [m/s3] = 100, ``polarity`` = "auto" | "dark" | "light",
    ``threshold`` (grey level, Otsu if None), ``blur_sigma_px`` = 1, ``center`` = True.

The table:

``ReferenceTable(data, metadata=None)``
    ``.data`` (DataFrame, columns :data:`COLUMNS`), ``.metadata`` (dict), ``.sample_time``,
    ``.duration``, ``.path_length``,
    ``.shifted(v_ahead=1, a_ahead=2)`` (look-ahead columns of Section 3.3; 0, 0 = off),
    ``.to_csv(path)`` (CSV + ``path + ".json"`` sidecar), ``ReferenceTable.read_csv(path)``
    (exact round trip).

The stages, for finer control:

``acquire_boundary(image, method=, direction=, polarity=, threshold=, blur_sigma_px=, step_px=)``
    -> :class:`Boundary` (Section 3.1); ``evolving_square_start(mask)``; ``load_image``.
``fit_efd(points, harmonics) -> EllipticFourier`` (Eq. 16; ``.position``, ``.derivative``,
    ``.scaled``, ``.extent``); ``reconstruction_error(efd, points)``; ``ArcLength(efd)``.
``plan_feed(length, feed, max_accel=, max_jerk=) -> FeedProfile`` (ruckig).
``time_based_spline(efd, arc, profile, sample_time) -> SampledReference`` (Eq. 17);
    ``curve_kinematics(efd, u, s_dot, s_ddot)`` (the analytic velocity and acceleration).
``plot_generation(generation, path)`` (:mod:`trajectory.plot`, imported on demand).

Part programs (:mod:`trajectory.gcode`, docs/contours.md):

``read_gcode(file, rapids="keep") -> Program`` (exact lines and arcs [m], a feed per
    segment, the corner policy of every junction, the dwells, the file's SHA-256);
    ``generate_program(program, axis_accel=, axis_jerk=) -> PathGeneration`` (its
    ``.table``: planned by :func:`trajectory.corners.plan_program`).

Errors are :class:`TrajectoryError` (a ``ValueError``) subclasses: :class:`ImageError`,
:class:`ShapeError`, :class:`TrajectoryParameterError`, :class:`TableError`; decisions taken for the
user warn with :class:`TrajectoryWarning`.
"""

import importlib

#: Where each public name lives: the package imports a module only when one of its names is
#: first used, so ``from trajectory.errors import ...`` (the command line's start-up) does
#: not pull in OpenCV, scipy and ruckig.
_HOMES = {
    "trajectory.acquisition": ("Boundary", "acquire_boundary", "evolving_square_start",
                               "load_image"),
    "trajectory.efd": ("ArcLength", "EllipticFourier", "fit_efd", "reconstruction_error"),
    "trajectory.errors": ("ImageError", "ShapeError", "TableError", "TrajectoryError",
                          "TrajectoryParameterError", "TrajectoryWarning"),
    "trajectory.feed": ("FeedProfile", "plan_feed"),
    "trajectory.gcode": ("GcodeError", "Program", "read_gcode"),
    "trajectory.program": ("generate_program",),
    "trajectory.pipeline": ("Generation", "ReferenceParameters", "generate",
                            "generate_reference"),
    "trajectory.spline": ("SampledReference", "curve_kinematics", "time_based_spline"),
    "trajectory.table": ("COLUMNS", "UNITS", "ReferenceTable", "sidecar_path"),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    """Import the public name ``name`` from its module on first use (PEP 562)."""
    module = _HOME_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'trajectory' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOME_OF])


__all__ = [
    "COLUMNS",
    "UNITS",
    "ArcLength",
    "Boundary",
    "EllipticFourier",
    "FeedProfile",
    "GcodeError",
    "Generation",
    "ImageError",
    "Program",
    "ReferenceParameters",
    "ReferenceTable",
    "SampledReference",
    "ShapeError",
    "TableError",
    "TrajectoryError",
    "TrajectoryParameterError",
    "TrajectoryWarning",
    "acquire_boundary",
    "curve_kinematics",
    "evolving_square_start",
    "fit_efd",
    "generate",
    "generate_program",
    "generate_reference",
    "load_image",
    "plan_feed",
    "read_gcode",
    "reconstruction_error",
    "sidecar_path",
    "time_based_spline",
]
