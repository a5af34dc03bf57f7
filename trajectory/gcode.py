"""G-code part programs: the RS274/NGC subset a contouring test needs, read into an exact path.

:func:`read_gcode` turns a program (``.ngc``, ``.nc``, ``.gcode``) into a :class:`Program`:
the XY toolpath as exact :class:`~trajectory.path.Line` and :class:`~trajectory.path.Arc`
segments in metres (arcs are arcs, so there is no chord error anywhere), the feed of every
segment, which segments are rapid moves, what the planner does at every junction between
segments (:class:`trajectory.corners.CornerPolicy`) and the dwells. The feed planner
(:func:`trajectory.corners.plan_program`) takes it from there.

The subset (docs/contours.md has it with examples):

=====================  ==================================================================
G0, G1                 rapid move (at ``rapid_feed``), straight feed move
G2, G3                 clockwise, counter-clockwise arc: with I, J (the centre; incremental
                       from the start under G91.1, the default, absolute under G90.1) or with
                       R (R > 0 the arc of at most 180 degrees, R < 0 the longer one); I, J
                       with the end at the start: a full circle
G17                    the XY plane (G18, G19 refused, naming the line)
G20, G21               inch, millimetre (the default)
G90, G91               absolute (the default), incremental X, Y
G90.1, G91.1           absolute, incremental (the default) arc centres
G61, G64 [P]           exact stop at every corner (the default); blend within P [program
                       units] (without P: :data:`DEFAULT_BLEND_TOLERANCE`)
G4 P                   dwell P seconds (at rest, so the junction is also a stop)
F                      feed, program units per minute, modal
N, %, ( ), ;           line numbers, program delimiters, comments
M2, M30                end of program (anything after is not read)
Z                      read and ignored (the stage has X and Y): a move in Z alone is a
                       stop of the XY path where it happens; noted once
G40 G49 G54 G80 G94    accepted: they confirm the state this reader assumes
M3-M9, S, T            spindle, coolant, tool: no XY motion, ignored with one note
=====================  ==================================================================

Anything else is refused in one line naming the line number and its text, as is an arc
whose end is not on its circle (the radius at the end differs from the radius at the
start by more than ``radius_tolerance``, 0.002 mm after LinuxCNC's default), an R arc
whose chord is longer than its diameter, an arc or circle of zero radius, and a cutting
move before any F word. An arc within the tolerance keeps its programmed end points: its
centre is moved onto the perpendicular bisector of the chord (the nearest such point), so
the path stays continuous and every arc exact.

The tool starts where the program's first move in X, Y goes when that move is a G0 (a program
positions the tool before it cuts; where it was before is not in the program), else at
the program origin (0, 0) (a machine at its work origin). With
``rapids="skip"`` the G0 moves before the first and after the last feed move are left out
(the path starts where the first feed move starts); a G0 between feed moves is then
refused, since the path would jump. The path is closed when the program ends where it
starts (then the planner may run it for several laps, coming to rest between them: the
junction from the end to the start is a stop).
"""

from __future__ import annotations

import hashlib
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path as FilePath

from trajectory.corners import CornerPolicy
from trajectory.defaults import GCODE_SUFFIXES, RAPIDS
from trajectory.errors import ShapeError, TrajectoryWarning, check_choice, check_positive
from trajectory.gcode_words import tokenize
from trajectory.path import Arc, Line, Path, Segment

#: Feed of G0 moves [m/s] unless ``rapid_feed`` is given (50 mm/s: far below a real
#: machine's rapid, within what the paper's stage can follow).
DEFAULT_RAPID_FEED = 0.05
#: Blend tolerance [m] of a G64 without P (0.01 mm, the closing note's G64 P0.01).
DEFAULT_BLEND_TOLERANCE = 1e-5
#: Largest difference [m] of an I/J arc's radius at its end from its radius at its start
#: (LinuxCNC's default: 0.002 mm).
RADIUS_TOLERANCE = 2e-6
#: Metres per program unit (G21, G20).
UNITS = {"mm": 1e-3, "in": 25.4e-3}
#: Words and codes accepted without effect on the XY path.
_NO_OPS_G = {"17", "40", "49", "54", "80", "94"}
_IGNORED_M = {"3", "4", "5", "6", "7", "8", "9"}
_MOTION = {"0", "1", "2", "3"}
#: The largest program read [lines, bytes]: far beyond a contouring test's, well within memory.
_MAX_LINES = 1_000_000
_MAX_BYTES = 64 * 2**20


@dataclass(frozen=True)
class Program:
    """A part program read by :func:`read_gcode` (SI units).

    Attributes
    ----------
    path : Path
        The XY toolpath: Line and Arc segments [m], closed when the program ends where it
        starts.
    feeds : tuple of float
        Feed of each segment [m/s] (its F word; ``rapid_feed`` for a G0).
    rapid : tuple of bool
        Which segments are G0 moves.
    junctions : tuple of CornerPolicy
        What the planner does between segment i and i + 1 (G61: stop; G64 P: blend), and
        for a closed path a last one from the end to the start (a stop).
    dwells : dict
        Junction index -> seconds at rest (G4).
    source, sha256 : str
        The file and the SHA-256 of its bytes.
    units : str
        ``"mm"`` or ``"in"``, the units of the first move (``"mm, in"`` when both occur).
    lines : tuple of int
        The program line (1-based) of each segment, for messages.
    text : tuple of str
        The program's lines.
    """

    path: Path
    feeds: tuple[float, ...]
    rapid: tuple[bool, ...]
    junctions: tuple[CornerPolicy, ...]
    dwells: dict[int, float] = field(hash=False)
    source: str
    sha256: str
    units: str
    lines: tuple[int, ...]
    text: tuple[str, ...] = field(repr=False)

    def where(self, segment: int) -> str:
        """``"line 12: G1 X10 F600"``: where segment ``segment`` was programmed."""
        line = self.lines[segment]
        return f"line {line}: {self.text[line - 1].strip()}"

    def metadata(self) -> dict:
        """What a reference's sidecar records of the program."""
        return {"file": self.source, "sha256": self.sha256, "units": self.units,
                "segments": len(self.path.segments), "rapid_segments": sum(self.rapid),
                "closed": self.path.closed,
                "corners": {"stop": sum(j.mode == "stop" for j in self.junctions),
                            "blend": sum(j.mode == "blend" for j in self.junctions)},
                "dwells_s": {str(k): v for k, v in sorted(self.dwells.items())}}


class GcodeError(ShapeError):
    """A program this reader cannot take: the message names the file, line and text."""


@dataclass
class _State:
    units: str = "mm"
    absolute: bool = True
    arc_absolute: bool = False
    motion: str | None = None
    feed: float | None = None  # m/s
    blend: float | None = None  # None: G61 exact stop
    position: tuple[float, float] = (0.0, 0.0)  # m


def read_gcode(file: str | FilePath, *, rapids: str = "keep", rapid_feed: float = DEFAULT_RAPID_FEED,
               radius_tolerance: float = RADIUS_TOLERANCE) -> Program:
    """Read a G-code program (module docstring) into a :class:`Program`.

    Parameters
    ----------
    file : path
        The program (``.ngc``, ``.nc``, ``.gcode``).
    rapids : {"keep", "skip"}
        Keep the G0 moves (at ``rapid_feed``) or leave them out of the path.
    rapid_feed : float
        Feed of the G0 moves [m/s].
    radius_tolerance : float
        Largest difference [m] between an arc's radius at its start and at its end.

    Raises
    ------
    GcodeError
        One line: the file, the line number and its text, what is wrong.
    """
    check_choice("rapids", rapids, RAPIDS)
    check_positive("rapid_feed", rapid_feed, "m/s")
    check_positive("radius_tolerance", radius_tolerance, "m")
    source = str(file)
    if FilePath(file).suffix.lower() not in GCODE_SUFFIXES:
        raise GcodeError(f"{source}: expected a G-code program ending in {', '.join(GCODE_SUFFIXES)}")
    try:
        size = FilePath(file).stat().st_size
        if size > _MAX_BYTES:
            raise GcodeError(f"{source}: {size / 2**20:.4g} MiB; expected a program of at most "
                             f"{_MAX_BYTES / 2**20:g} MiB")
        raw = FilePath(file).read_bytes()
        text = raw.decode("utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise GcodeError(f"{source}: cannot read ({exc})") from None
    lines = text.splitlines()
    if len(lines) > _MAX_LINES:
        raise GcodeError(f"{source}: {len(lines)} lines; expected at most {_MAX_LINES}")
    reader = _Reader(source, lines, rapids == "skip", rapid_feed, radius_tolerance)
    reader.run()
    return reader.program(hashlib.sha256(raw).hexdigest())


class _Reader:
    """The interpreter: one :meth:`block` per line, the segments and junctions gathered."""

    def __init__(self, source: str, lines: list[str], skip_rapids: bool, rapid_feed: float,
                 radius_tolerance: float) -> None:
        self.source, self.text = source, lines
        self.skip_rapids, self.rapid_feed, self.tol = skip_rapids, rapid_feed, radius_tolerance
        self.state = _State()
        self.segments: list[Segment] = []
        self.feeds: list[float] = []
        self.rapid: list[bool] = []
        self.lines: list[int] = []
        self.junctions: list[CornerPolicy] = []
        self.dwells: dict[int, float] = {}
        self.stop_next = False  # a dwell or a Z move since the last segment
        self.skipped = 0  # the line of a G0 left out since the last segment
        self.positioned = False  # a first G0 (or a feed move) has set where the tool starts
        self.pending_dwell = 0.0
        self.units_seen: list[str] = []
        self.notes: set[str] = set()
        self.line = 0

    def fail(self, what: str, parameters: tuple[str, ...] = ()) -> GcodeError:
        return GcodeError(f"{self.source}: line {self.line}: {self.text[self.line - 1].strip()!r}:"
                          f" {what}", parameters=parameters)

    def run(self) -> None:
        started = False
        for line, text in enumerate(self.text, start=1):
            self.line = line
            stripped = text.strip()
            if stripped.startswith("%"):
                if started:
                    break  # the closing %: the program ends
                started = True
                continue
            started = True
            try:
                words = tokenize(text)
            except ValueError as exc:
                raise self.fail(str(exc)) from None
            if words and self.block(words):
                break
        for note in sorted(self.notes):
            warnings.warn(f"{self.source}: {note}", TrajectoryWarning, stacklevel=4)

    def block(self, words: list[tuple[str, str]]) -> bool:
        """Execute one line (RS274/NGC order: feed, dwell, plane, units, distance modes,
        path control, motion, stop); True at M2/M30."""
        values: dict[str, float] = {}
        gcodes, mcodes = [], []
        for i, (letter, number) in enumerate(words):
            if letter == "N":
                if i:
                    raise self.fail("an N word must come first")
                continue
            if letter == "G":
                gcodes.append(_code(number))
            elif letter == "M":
                mcodes.append(_code(number))
            elif letter in "XYZIJRFP":
                if letter in values:
                    raise self.fail(f"{letter} given twice")
                values[letter] = float(number)
            elif letter in "ST":
                self.notes.add("S and T words ignored (no spindle or tool here)")
            else:
                raise self.fail(f"unsupported word {letter}{number} (docs/contours.md lists the "
                                "G-code subset)")
        motion = None
        st = self.state
        for m in mcodes:
            if m in ("2", "30"):
                continue
            if m not in _IGNORED_M:
                raise self.fail(f"unsupported M{m} (M2, M30 end the program; M3-M9 are ignored)")
            self.notes.add("M3-M9 ignored (spindle, coolant, tool change: no XY motion)")
        dwell = False
        for g in gcodes:
            if g in _MOTION:
                if motion is not None:
                    raise self.fail(f"two motion codes G{motion} and G{g} on one line")
                motion = g
            elif g == "4":
                dwell = True
            elif g in ("18", "19"):
                raise self.fail(f"G{g} selects the {'XZ' if g == '18' else 'YZ'} plane; only "
                                "G17 (XY) is supported: the stage has X and Y")
            elif g in ("20", "21"):
                st.units = "in" if g == "20" else "mm"
            elif g in ("90", "91"):
                st.absolute = g == "90"
            elif g in ("90.1", "91.1"):
                st.arc_absolute = g == "90.1"
            elif g == "61":
                st.blend = None
            elif g == "64":
                p = values.pop("P", None)
                if p is not None and not (math.isfinite(p) and p > 0):
                    raise self.fail(f"G64 P must be a positive tolerance, got {p:g}")
                st.blend = DEFAULT_BLEND_TOLERANCE if p is None else p * UNITS[st.units]
            elif g not in _NO_OPS_G:
                raise self.fail(f"unsupported G{g} (docs/contours.md lists the G-code subset)")
        k = UNITS[st.units]
        if "F" in values:
            f = values.pop("F")
            if not (math.isfinite(f) and f > 0):
                raise self.fail(f"F must be a positive feed, got {f:g}")
            st.feed = f * k / 60.0
        if dwell:
            p = values.pop("P", None)
            if p is None or not (math.isfinite(p) and p >= 0):
                raise self.fail("G4 needs P, the dwell in seconds (>= 0)")
            self.pending_dwell += p
            self.stop_next = True
        if "P" in values:
            raise self.fail("P belongs to G4 or G64")
        if motion is not None:
            st.motion = motion
        axes = {a: values.pop(a) for a in "XYZ" if a in values}
        arc_words = {a: values.pop(a) for a in "IJR" if a in values}
        if axes or arc_words or motion is not None:
            self.move(axes, arc_words)
        return any(m in ("2", "30") for m in mcodes)

    def move(self, axes: dict[str, float], arc_words: dict[str, float]) -> None:
        st = self.state
        if st.motion is None:
            raise self.fail("axis words without a motion mode (G0, G1, G2 or G3) in effect")
        k = UNITS[st.units]
        if "Z" in axes:
            self.notes.add("Z words ignored (the stage has X and Y; a move in Z alone stops "
                           "the XY path there)")
        x0, y0 = st.position
        end = [x0, y0]
        for i, axis in enumerate("XY"):
            if axis in axes:
                end[i] = axes[axis] * k if st.absolute else end[i] + axes[axis] * k
        end_t = (end[0], end[1])
        if st.motion in ("0", "1") and arc_words:
            raise self.fail(f"{', '.join(arc_words)} with G{st.motion}: only arcs take I, J, R")
        rapid = st.motion == "0"
        if rapid and not self.positioned and ("X" in axes or "Y" in axes):
            st.position, self.positioned = end_t, True  # the first G0 in X, Y positions the tool
            return
        if st.motion in ("0", "1"):
            if end_t == st.position:
                if "Z" in axes:
                    self.stop_next = True  # a move in Z alone: the XY path stops there
                return
            segment: Segment = Line(st.position, end_t)
        else:
            segment = self.arc(st.position, end_t, arc_words, k)
        self.positioned = True
        if not rapid and st.feed is None:
            raise self.fail("a feed move before any F word: give the feed (F, units per minute)")
        st.position = end_t
        if rapid and self.skip_rapids:
            self.skipped = self.skipped or self.line
            return
        self.add(segment, self.rapid_feed if rapid else st.feed, rapid)

    def arc(self, start, end, words: dict[str, float], k: float) -> Arc:
        cw = self.state.motion == "2"
        sx, sy = start
        ex, ey = end
        if "R" in words:
            if "I" in words or "J" in words:
                raise self.fail("an arc takes R or I, J, not both")
            r = words["R"] * k
            chord = math.hypot(ex - sx, ey - sy)
            if chord == 0.0:
                raise self.fail("an R arc needs an end point other than its start (a full "
                                "circle takes I, J)")
            if r == 0.0:
                raise self.fail("R = 0: an arc of zero radius")
            half = 0.5 * chord
            if abs(r) < half:
                if half - abs(r) > self.tol:
                    raise self.fail(f"R = {abs(r) / k:g} is less than half the chord "
                                    f"({half / k:g}): no such arc")
                r = math.copysign(half, r)
            h = math.sqrt(max(r * r - half * half, 0.0))
            ux, uy = (ex - sx) / chord, (ey - sy) / chord
            # the centre is left of the chord for a short CCW or a long CW arc
            side = 1.0 if (r > 0) != cw else -1.0
            cx = 0.5 * (sx + ex) - side * h * uy
            cy = 0.5 * (sy + ey) + side * h * ux
        else:
            if "I" not in words and "J" not in words:
                raise self.fail("an arc needs I, J (its centre) or R (its radius)")
            i, j = words.get("I", 0.0) * k, words.get("J", 0.0) * k
            cx, cy = (i, j) if self.state.arc_absolute else (sx + i, sy + j)
            r0 = math.hypot(sx - cx, sy - cy)
            r1 = math.hypot(ex - cx, ey - cy)
            if r0 == 0.0:
                raise self.fail("the arc's centre is its start point: zero radius")
            if abs(r1 - r0) > self.tol:
                raise self.fail(f"the end is {r1 / k:.6g} from the centre, the start "
                                f"{r0 / k:.6g}: radii differ by {abs(r1 - r0) / k:.3g} "
                                f"(tolerance {self.tol / k:.3g} {self.state.units})")
            if (sx, sy) != (ex, ey):  # keep the ends: the centre onto the chord's bisector
                mx, my = 0.5 * (sx + ex), 0.5 * (sy + ey)
                chord = math.hypot(ex - sx, ey - sy)
                nx, ny = -(ey - sy) / chord, (ex - sx) / chord
                t = (cx - mx) * nx + (cy - my) * ny
                cx, cy = mx + t * nx, my + t * ny
        radius = math.hypot(sx - cx, sy - cy)
        a0 = math.atan2(sy - cy, sx - cx)
        a1 = math.atan2(ey - cy, ex - cx)
        if (sx, sy) == (ex, ey):
            sweep = -2.0 * math.pi if cw else 2.0 * math.pi
        elif cw:
            sweep = -((a0 - a1) % (2.0 * math.pi))
        else:
            sweep = (a1 - a0) % (2.0 * math.pi)
        return Arc((cx, cy), radius, a0, sweep)

    def add(self, segment: Segment, feed: float, rapid: bool) -> None:
        if self.segments and self.skipped:
            raise self.fail(f"the G0 of line {self.skipped} between feed moves is left out by "
                            "rapids skip, so the path would jump; give rapids keep",
                            parameters=("rapids",))
        self.skipped = 0
        if self.segments:
            stop = self.stop_next or self.state.blend is None
            self.junctions.append(CornerPolicy("stop") if stop else
                                  CornerPolicy("blend", self.state.blend))
            if self.pending_dwell:
                self.dwells[len(self.segments) - 1] = self.pending_dwell
        elif self.pending_dwell:
            self.notes.add("a dwell before the first move is left out (the reference starts "
                           "at rest)")
        self.pending_dwell, self.stop_next = 0.0, False
        self.segments.append(segment)
        self.feeds.append(float(feed))
        self.rapid.append(rapid)
        self.lines.append(self.line)
        if self.state.units not in self.units_seen:
            self.units_seen.append(self.state.units)

    def program(self, sha256: str) -> Program:
        if not self.segments:
            raise GcodeError(f"{self.source}: no XY move in the program")
        if self.pending_dwell:
            warnings.warn(f"{self.source}: a dwell after the last move is left out (the "
                          "reference ends at rest)", TrajectoryWarning, stacklevel=3)
        start = self.segments[0].ends()[0]
        finish = self.segments[-1].ends()[1]
        closed = math.hypot(*(finish - start)) <= 1e-12
        junctions = list(self.junctions)
        if closed:
            junctions.append(CornerPolicy("stop"))  # a program starts and ends at rest
        path = Path(tuple(self.segments), closed=closed, source=self.source,
                    self_intersecting=True)
        return Program(path=path, feeds=tuple(self.feeds), rapid=tuple(self.rapid),
                       junctions=tuple(junctions), dwells=dict(self.dwells), source=self.source,
                       sha256=sha256, units=", ".join(self.units_seen), lines=tuple(self.lines),
                       text=tuple(self.text))


def _code(number: str) -> str:
    """A G or M number as written -> its canonical text: ``"01"`` -> ``"1"``, ``"90.10"`` -> ``"90.1"``."""
    value = float(number)
    return f"{value:g}"
