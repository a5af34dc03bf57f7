"""ISO 230-4 circular-test figures and the errors at axis reversals (quadrant glitches).

ISO 230-4:2022 (circular tests for numerically controlled machine tools) judges a circle
driven by two axes from the measured path:

- **radial deviation F**: the deviation of the radius of the least-squares circle of the
  measured path from the nominal radius (``F = R_LSC - R_nominal``); the standard's own
  figures, the largest and smallest deviation of the path from the nominal circle about
  the centre, are ``F_max`` and ``F_min`` (about the least-squares centre);
- **circular deviation G**: the minimum radial separation of two concentric circles
  enclosing the path, their centre the least-squares centre here (the standard allows
  the minimum-zone centre; see docs/metrics.md), for each direction: ``G(cw)``, ``G(ccw)``;
- **bidirectional circular deviation G(b)**: the same band enclosing the clockwise and the
  counter-clockwise paths together, about the least-squares centre of both.

Here the "measured path" is the stage's true position ``q_true`` (not the encoder
reading) over the last full revolution of the reference while it cruises at the feed
(:func:`circle_samples`; the cruise: :func:`cruise_mask`): the start and stop ramps and
the transient after the start are left out, as the standard's overshoot arcs do;
``circle-test`` drives two laps so that a whole revolution of cruise is there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import least_squares

from orchestration.metric_keys import UM

#: The window about an axis reversal in which the peak |e_contour| is taken: from
#: REVERSAL_BEFORE before it to REVERSAL_AFTER after it [s]. The glitch comes after the
#: reversal: on the paper's stage (10 mm circle, 15 mm/s, contour controller on) it peaks
#: 21-24 ms after it. Windows of reversals closer than that overlap (a peak may count for
#: both); the window depends on nothing after it, so a run that stopped early and the
#: batch backend's streamed metrics find the same peaks.
REVERSAL_BEFORE = 0.005
REVERSAL_AFTER = 0.05
#: "At the feed": the reference speed within this fraction of the feed (docs/metrics.md,
#: measured: the exact references hold their feed to 4e-16 and their ramps come within
#: 2.5e-9 of it, which a wider default would count as cruise; the paper's 150 um circle
#: holds its feed to 2.9e-10 but in its last 6 cruise samples).
CRUISE_REL = 1e-9


def least_squares_circle(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Centre and radius ``(xc, yc, R)`` [m] minimising :math:`\\sum (|p_i - c| - R)^2`.

    Started from the algebraic (Kasa) fit and refined by Gauss-Newton (scipy's
    ``least_squares``) on the geometric distances, to round-off.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    mx, my = x.mean(), y.mean()
    u, v = x - mx, y - my  # centred for conditioning
    a = np.column_stack([u, v, np.ones_like(u)])
    sol = np.linalg.lstsq(a, u * u + v * v, rcond=None)[0]
    c0 = np.array([sol[0] / 2, sol[1] / 2])
    r0 = np.sqrt(sol[2] + c0 @ c0)

    def residual(p):
        return np.hypot(u - p[0], v - p[1]) - p[2]

    def jac(p):
        d = np.hypot(u - p[0], v - p[1])
        return np.column_stack([-(u - p[0]) / d, -(v - p[1]) / d, -np.ones_like(d)])

    fit = least_squares(residual, np.array([c0[0], c0[1], r0]), jac=jac, method="lm",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    xc, yc, r = fit.x
    return float(xc + mx), float(yc + my), float(r)


def radial_deviation(x: np.ndarray, y: np.ndarray, nominal_radius: float) -> float:
    """F [m]: least-squares radius minus the nominal radius."""
    return least_squares_circle(x, y)[2] - float(nominal_radius)


def circular_deviation(x: np.ndarray, y: np.ndarray,
                       centre: tuple[float, float] | None = None) -> float:
    """G [m]: the radial band of the path about ``centre`` (default: its least-squares centre)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if centre is None:
        centre = least_squares_circle(x, y)[:2]
    r = np.hypot(x - centre[0], y - centre[1])
    return float(r.max() - r.min())


def bidirectional_deviation(paths: Sequence[tuple[np.ndarray, np.ndarray]]) -> float:
    """G(b) [m]: the band of all ``paths`` (cw and ccw) about their joint least-squares centre."""
    x = np.concatenate([np.asarray(p[0], float) for p in paths])
    y = np.concatenate([np.asarray(p[1], float) for p in paths])
    return circular_deviation(x, y)


def feed_speed(speed: np.ndarray) -> float:
    """The feed a reference cruises at [m/s]: the median of its speed over the samples faster
    than half its largest speed (the moving samples; NaN if it never moves).

    The cruise of a circle test is most of its moving samples, so the median is a cruise
    speed; the largest speed is not, on a spline reference: the paper's 150 um circle
    overshoots its feed by 1.4e-6 (relative) in the last samples before the stop ramp
    (docs/metrics.md), and a band about that overshoot holds no cruise.
    """
    speed = np.asarray(speed, float)
    top = float(speed.max()) if len(speed) else 0.0
    if not top > 0.0:
        return float("nan")
    return float(np.median(speed[speed > 0.5 * top]))


def cruise_mask(df, feed: float | None = None, rel: float = CRUISE_REL) -> np.ndarray:
    """The samples of the cruise: every sample from the first to the last whose reference
    speed is at the feed, ``|v - feed| <= rel * feed`` (after the start ramp, before the
    stop ramp; whatever the speed does in between counts as cruise).

    ``feed`` [m/s] defaults to :func:`feed_speed`; ``rel`` is the tolerance, relative to
    the feed (:data:`CRUISE_REL`, docs/metrics.md: widen it for a reference whose speed
    ripples more than that near the ends of its cruise).
    """
    try:
        rel = float(rel)
    except (TypeError, ValueError):
        rel = math.nan
    if not (math.isfinite(rel) and rel >= 0):
        raise ValueError(f"cruise tolerance rel: expected a nonnegative fraction of the feed, "
                         f"got {rel!r}")
    speed = np.hypot(df["v_ref.x"].to_numpy(), df["v_ref.y"].to_numpy())
    feed = feed_speed(speed) if feed is None else float(feed)
    mask = np.zeros(len(speed), bool)
    at = np.flatnonzero(np.abs(speed - feed) <= rel * feed) if math.isfinite(feed) else []
    if len(at):
        mask[at[0]:at[-1] + 1] = True
    return mask


def circle_samples(df, centre: tuple[float, float] = (0.0, 0.0), feed: float | None = None,
                   rel: float = CRUISE_REL) -> tuple[np.ndarray, np.ndarray]:
    """The true position ``(x, y)`` [m] over the last revolution of the cruise
    (:func:`cruise_mask` with ``feed`` and ``rel``; at most 360 degrees of the reference
    about ``centre``, ending where the cruise ends; the whole cruise if it is shorter)."""
    keep = np.flatnonzero(cruise_mask(df, feed, rel))
    if len(keep) == 0:
        return np.zeros(0), np.zeros(0)
    angle = np.unwrap(np.arctan2(df["q_ref.y"].to_numpy()[keep] - centre[1],
                                 df["q_ref.x"].to_numpy()[keep] - centre[0]))
    last = np.abs(angle - angle[-1]) < 2 * np.pi
    keep = keep[last]
    return df["q_true.x"].to_numpy()[keep], df["q_true.y"].to_numpy()[keep]


#: How far [fraction of its radius] a reference may depart from a circle and still count as
#: one for the ISO 230-4 figures (an image's EFD circle is within 1e-3).
CIRCLE_REL = 1e-2


def check_circle(df, centre: tuple[float, float] = (0.0, 0.0)) -> None:
    """Refuse a run whose reference is not a circle about ``centre`` [m] (its distance from
    ``centre`` varies by more than :data:`CIRCLE_REL` of its median): the ISO 230-4 figures
    are for circles, not for an open path or another shape.

    Raises
    ------
    ValueError
        Naming how far the reference departs from a circle, in um.
    """
    if not len(df):
        return
    r = np.hypot(df["q_ref.x"].to_numpy() - centre[0], df["q_ref.y"].to_numpy() - centre[1])
    mid = float(np.median(r))
    off = float(np.max(np.abs(r - mid)))
    if not off <= CIRCLE_REL * mid:
        raise ValueError(
            f"ISO 230-4 figures are for a circle: the reference's distance from the centre "
            f"({centre[0] * 1e3:g}, {centre[1] * 1e3:g}) mm departs from its median "
            f"{mid * 1e3:.4g} mm by up to {off * 1e6:.4g} um (an open path or another shape)")


def circle_figures(df, nominal_radius: float, centre: tuple[float, float] = (0.0, 0.0),
                   feed: float | None = None, rel: float = CRUISE_REL) -> dict[str, float]:
    """``F_um``, ``G_um`` and the least-squares centre and radius of one run, from the true
    position over the last revolution of the cruise (:func:`circle_samples`, ``feed`` and
    ``rel`` as for :func:`cruise_mask`)."""
    check_circle(df, centre)
    x, y = circle_samples(df, centre, feed, rel)
    if len(x) < 3:
        return dict.fromkeys(("F_um", "G_um", "F_max_um", "F_min_um", "lsc_centre_x_um",
                              "lsc_centre_y_um", "lsc_radius_um"), float("nan"))
    xc, yc, r = least_squares_circle(x, y)
    radial = np.hypot(x - xc, y - yc) - nominal_radius
    return {"F_um": (r - nominal_radius) * UM, "G_um": circular_deviation(x, y, (xc, yc)) * UM,
            "F_max_um": float(radial.max()) * UM, "F_min_um": float(radial.min()) * UM,
            "lsc_centre_x_um": xc * UM, "lsc_centre_y_um": yc * UM, "lsc_radius_um": r * UM}


def reversal_windows(t: np.ndarray, v_ref_x: np.ndarray,
                     v_ref_y: np.ndarray) -> list[tuple[str, int, int, int]]:
    """``(axis, k, k_lo, k_hi)`` of each point k where an axis velocity of the reference
    changes sign (samples at rest are skipped), with its window of rows ``k_lo..k_hi``
    (inclusive, :data:`REVERSAL_BEFORE` before to :data:`REVERSAL_AFTER` after); in time
    order."""
    t = np.asarray(t, float)
    eps = 1e-9 * (t[1] - t[0]) if len(t) > 1 else 0.0
    out = []
    for axis, v in (("x", v_ref_x), ("y", v_ref_y)):
        sign = np.sign(np.asarray(v, float))
        moving = np.flatnonzero(sign != 0)
        if len(moving) < 2:
            continue
        for k in moving[1:][sign[moving[1:]] != sign[moving[:-1]]]:
            lo = int(np.searchsorted(t, t[k] - REVERSAL_BEFORE - eps, side="left"))
            hi = int(np.searchsorted(t, t[k] + REVERSAL_AFTER + eps, side="right")) - 1
            out.append((axis, int(k), lo, hi))
    return sorted(out, key=lambda w: w[1])


def reversals(df) -> list[dict]:
    """Where an axis velocity of the reference changes sign, and the peak |e_contour| in its
    window (:func:`reversal_windows`: the quadrant glitch), one dict each (SI and um)."""
    t = df["t"].to_numpy()
    e = np.abs(df["e_contour"].to_numpy())
    out = []
    for axis, k, lo, hi in reversal_windows(t, df["v_ref.x"].to_numpy(), df["v_ref.y"].to_numpy()):
        j = lo + int(np.argmax(e[lo:hi + 1]))
        out.append({"axis": axis, "t_s": float(t[k]), "x_m": float(df["q_ref.x"].iloc[k]),
                    "y_m": float(df["q_ref.y"].iloc[k]), "peak_e_contour_um": float(e[j] * UM),
                    "t_peak_s": float(t[j])})
    return out


def reversal_summary(peaks_um: Sequence[float]) -> dict[str, float]:
    """``reversals``, ``max_reversal_e_contour_um``, ``mean_reversal_e_contour_um`` of the
    peaks (one per reversal, um)."""
    peaks = list(peaks_um)
    return {"reversals": len(peaks),
            "max_reversal_e_contour_um": float(max(peaks)) if peaks else float("nan"),
            "mean_reversal_e_contour_um": float(np.mean(peaks)) if peaks else float("nan")}


def path_metrics(df) -> dict[str, float]:
    """The reversal metrics of a run (:func:`reversal_summary`), when it has the columns.

    The circle's F, G and G(b) are not among them: they need the whole run (and G(b) two);
    see :func:`circle_figures` and ``contouring circle-test``.
    """
    if not all(c in df for c in ("t", "v_ref.x", "v_ref.y", "e_contour", "q_ref.x")) or len(df) == 0:
        return {}
    return reversal_summary([r["peak_e_contour_um"] for r in reversals(df)])
