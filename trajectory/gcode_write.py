"""A path written as a G-code program (the subset :mod:`trajectory.gcode` reads).

``contouring shapes --gcode NAME --out FILE`` writes a standard contour this way, so the
same part goes into another CNC tool: millimetres (G21), absolute coordinates (G90), XY
plane (G17), incremental arc centres (G91.1), one G0 to the start, G1 lines and G2/G3
arcs with I, J (a full circle as one G2/G3 back to its start), the feed in mm/min and the
corner mode (G61 exact stop, or G64 P<tolerance in mm>). Coordinates carry 9 decimals of
a millimetre (1e-12 m), so the program reads back to the same path to far better than
1e-9 m.
"""

from __future__ import annotations

import math

import numpy as np

from trajectory.errors import ShapeError, check_positive
from trajectory.path import Arc, Line, Path, Segment


def world_segments(path: Path) -> list[Segment]:
    """The segments of ``path`` as it is evaluated: its scale, rotation or mirror, offset
    and direction applied (lines and arcs only; a curve is refused)."""
    from trajectory.cad import reverse_segment

    m = np.asarray(path.matrix, float).reshape(2, 2)
    det = float(np.linalg.det(m))
    if not np.allclose(m.T @ m, np.eye(2), atol=1e-12):
        raise ShapeError(f"{path.source or 'the path'}: not a similarity; cannot write G-code")
    theta = math.atan2(m[1, 0], m[0, 0])
    k, o = path.scale, np.asarray(path.offset, float)

    def point(p) -> tuple[float, float]:
        q = k * (m @ np.asarray(p, float)) + o
        return float(q[0]), float(q[1])

    out: list[Segment] = []
    for seg in path.segments:
        if isinstance(seg, Line):
            out.append(Line(point(seg.a), point(seg.b)))
        elif isinstance(seg, Arc):
            start, sweep = (theta + seg.start, seg.sweep) if det > 0 else (theta - seg.start,
                                                                          -seg.sweep)
            out.append(Arc(point(seg.center), k * seg.radius, start, sweep))
        else:
            raise ShapeError(f"{path.source or 'the path'}: a {type(seg).__name__} segment; "
                             "G-code carries lines and circular arcs only")
    if path.backwards:
        out = [reverse_segment(s) for s in reversed(out)]
    return out


def _mm(value: float) -> str:
    text = f"{value * 1e3:.9f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def gcode_text(path: Path, feed: float, *, blend: float | None = None, name: str = "") -> str:
    """The program of ``path`` (module docstring) at ``feed`` [m/s]; ``blend`` [m]: G64 P
    with that tolerance instead of G61."""
    check_positive("feed", feed, "m/s")
    if blend is not None:
        check_positive("blend", blend, "m")
    segments = world_segments(path)
    start = segments[0].ends()[0]
    mode = "G61" if blend is None else f"G64 P{_mm(blend)}"
    lines = ["%", f"(contouring-fmus: {name or path.source}, mm, feed mm/min)",
             f"G21 G90 G17 G91.1 {mode}", f"G0 X{_mm(start[0])} Y{_mm(start[1])}"]
    f = f" F{feed * 6e4:.6g}"
    for seg in segments:
        a, b = seg.ends()
        end = f"X{_mm(b[0])} Y{_mm(b[1])}"
        if isinstance(seg, Line):
            lines.append(f"G1 {end}{f}")
        else:
            c = np.asarray(seg.center) - a
            lines.append(f"{'G3' if seg.sweep > 0 else 'G2'} {end} I{_mm(c[0])} J{_mm(c[1])}{f}")
        f = ""  # the feed is modal
    lines += ["M2", "%"]
    return "\n".join(lines) + "\n"

