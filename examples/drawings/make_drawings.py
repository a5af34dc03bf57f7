"""Write the example drawings of README's CAD lines (run from the repository root).

- ``drawing.svg``: a 30 x 10 mm slot, one closed path of lines, a circular arc and a
  cubic Bezier;
- ``drawing.dxf``: a 20 x 12 mm plate outline (LWPOLYLINE, 2 mm corner arcs as bulges) and
  a 6 mm bore (CIRCLE) in it: two closed contours, the longer (the outline) is taken;
- ``open.dxf``: an open LWPOLYLINE (a 10 mm step with a 2 mm radius), for ``--open``;
- ``points.csv``: 36 points on a 12 x 8 mm superellipse, in mm;
- ``part.ngc``: the circle-diamond-square test part (``contouring shapes --gcode``).
"""

import math
import subprocess
from pathlib import Path

import ezdxf

HERE = Path(__file__).parent

(HERE / "drawing.svg").write_text(
    '<svg xmlns="http://www.w3.org/2000/svg" width="40mm" height="20mm" viewBox="-5 -5 40 20">\n'
    '  <path d="M 0 0 L 25 0 A 5 5 0 0 1 25 10 L 0 10 C -4 10 -4 0 0 0 Z" fill="none" '
    'stroke="black"/>\n</svg>\n', encoding="utf-8")

bulge = math.tan(math.pi / 8)  # a quarter circle
w, h, r = 10.0, 6.0, 2.0
doc = ezdxf.new()
doc.header["$INSUNITS"] = 4  # mm
msp = doc.modelspace()
msp.add_lwpolyline([(w, 0, 0), (w, h - r, bulge), (w - r, h, 0), (-(w - r), h, bulge),
                    (-w, h - r, 0), (-w, -(h - r), bulge), (-(w - r), -h, 0), (w - r, -h, bulge),
                    (w, -(h - r), 0)], format="xyb", close=True)
msp.add_circle((0.0, 0.0), 3.0)
doc.saveas(HERE / "drawing.dxf")

doc = ezdxf.new()
doc.header["$INSUNITS"] = 4
doc.modelspace().add_lwpolyline([(0, 0, 0), (8, 0, bulge), (10, 2, 0), (10, 10, 0)],
                                format="xyb")
doc.saveas(HERE / "open.dxf")

rows = ["x [mm],y [mm]"]
for k in range(36):
    u = 2 * math.pi * k / 36
    c, s = math.cos(u), math.sin(u)
    rows.append(f"{6 * math.copysign(abs(c) ** 0.5, c):.6f},{4 * math.copysign(abs(s) ** 0.5, s):.6f}")
(HERE / "points.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")

subprocess.run(["contouring", "shapes", "--gcode", "circle-diamond-square", "--feed-mm-s", "10",
                "--out", str(HERE / "part.ngc")], check=True)
