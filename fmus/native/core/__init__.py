"""The native core: build the C blocks of this folder into one shared library and load it.

The C sources beside this module (``block.h``, one ``.c`` per block, ``common.c``, the
registry ``core.c``) are compiled with the layout headers of :mod:`fmus.native.layout` into
``libcontouring_core.so`` (:func:`build`), which :func:`load` opens with :mod:`ctypes`.
Each block is then a :class:`NativeBlock`: ``init(p) -> (x, y)`` and ``step(p, x, u, t, h)
-> y`` over flat arrays of doubles, held bit for bit to the Python block of the same name
(``docs/design.md``, "The native core").

ctypes, not cffi: it is in the standard library (nothing to install, the FMUs' rule for
``components`` kept for the loader too), it needs no compiler to bind (cffi's API mode
compiles an extension module, its ABI mode has about ctypes' per-call cost), and the
interface is a handful of C functions over double arrays.  A ctypes call costs about a
microsecond, more than a block's step, which is why :meth:`NativeBlock.step_many` steps N
runs of a block in one call (``core_step_many``, a loop in C).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD, SAMPLE_PERIOD_PARAMETER, spec
from components.common.atomic import atomic_output
from components.common.errors import ContouringError
from components.parameters import flatten
from fmus.native.layout import STATES, Layout, layout, write_headers

#: The folder of the C sources.
SOURCE_DIR = Path(__file__).resolve().parent
#: The compiler flags of every build of the core: C99, every warning an error, no FMA
#: contraction (an ``a * b + c`` would round once instead of twice: not Python's result).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off", "-O2")
#: The library's file name.
LIBRARY = "libcontouring_core.so"
#: Environment variable naming the folder the library is built in (default:
#: :func:`default_dir`).
DIR_ENV = "CONTOURING_NATIVE_DIR"
#: The message length the blocks may write.
MESSAGE_LENGTH = 512


class NativeCoreError(ContouringError, RuntimeError):
    """The core cannot be built or loaded (no C compiler, a failed compilation)."""


class BlockError(ContouringError, ValueError):
    """A native block refused its parameters or a step; the message is the block's."""


#: The native FMUs' folder (``fmus/native/fmi``), whose table-block C the core carries too.
FMI_DIR = SOURCE_DIR.parent / "fmi"
#: The table blocks the core steps for the direct and batch backends with their FMU's own C
#: (a law with a memory of a length the parameters set, not a ``BlockInfo``):
#: block -> its sources in :data:`FMI_DIR` (:class:`fmus.native.core.tables.NativeRepetitive`).
TABLE_BLOCKS = {"RepetitiveControl": ("repetitive.c", "table.c")}


def sources() -> list[Path]:
    """The C sources of the core, sorted: this folder's, then the table blocks'."""
    table = sorted({FMI_DIR / f for files in TABLE_BLOCKS.values() for f in files})
    return [*sorted(SOURCE_DIR.glob("*.c")), *table]


def compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if none."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


def default_dir() -> Path:
    """Where the library is built: ``build/native`` of a source checkout (the folder that holds
    ``pyproject.toml`` above this package), else the user's cache folder."""
    root = SOURCE_DIR.parents[2]
    if (root / "pyproject.toml").is_file():
        return root / "build" / "native"
    import platformdirs

    return Path(platformdirs.user_cache_dir("contouring-fmus")) / "native"


def build(out_dir: str | Path | None = None, cc: str | None = None,
          flags: Sequence[str] = CFLAGS) -> Path:
    """Compile the core into ``out_dir/libcontouring_core.so`` unless it is up to date.

    ``flags`` are the compiler's (default :data:`CFLAGS`; the sources themselves switch FMA
    contraction off, so another build keeps the bits too: a test builds with GCC's GNU
    dialect and FMA).

    The layout headers are written into ``out_dir/include`` first; the library is rebuilt when
    the sources, headers, flags or compiler change (their SHA-256 in ``<library>.sha256``),
    into a temporary file renamed into place, so a reader never sees half a library.

    Raises
    ------
    NativeCoreError
        With no C compiler (``cc``, ``$CC``), or the compiler's own message when it fails.
    """
    out = Path(out_dir if out_dir is not None else os.environ.get(DIR_ENV) or default_dir())
    cc = cc or compiler()
    if cc is None:
        raise NativeCoreError("no C compiler found (set CC or install gcc): the native core "
                              "cannot be built")
    include = out / "include"
    headers = write_headers(include, also=tuple(TABLE_BLOCKS))
    digest = hashlib.sha256()
    for path in [*sources(), *sorted(SOURCE_DIR.glob("*.h")), *sorted(FMI_DIR.glob("*.h")),
                 *headers]:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    digest.update(" ".join((cc, *flags)).encode())
    library, stamp = out / LIBRARY, out / f"{LIBRARY}.sha256"
    if library.is_file() and stamp.is_file() and stamp.read_text() == digest.hexdigest():
        return library
    with atomic_output(library, mode=0o755) as tmp:  # a failed compile leaves no library
        command = [cc, *flags, "-fPIC", "-shared", f"-I{SOURCE_DIR}", f"-I{FMI_DIR}", f"-I{include}",
                   *map(str, sources()), "-o", str(tmp), "-lm"]
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise NativeCoreError(f"the native core did not compile ({' '.join(command)}):\n"
                                  f"{done.stderr.strip()}")
    stamp.write_text(digest.hexdigest())
    return library


class _BlockInfo(ctypes.Structure):
    """``BlockInfo`` of ``block.h``."""


class LoopBlock(ctypes.Structure):
    """``CoreLoopBlock`` of ``core.h``: one block of a loop for :c:func:`core_loop`."""

    _fields_ = [("block", ctypes.c_void_p), ("p", ctypes.c_void_p), ("p_stride", ctypes.c_long),
                ("x", ctypes.c_void_p), ("inputs", ctypes.c_void_p), ("out", ctypes.c_long)]


_P, _L, _I = ctypes.c_void_p, ctypes.c_long, ctypes.c_int


class Loop(ctypes.Structure):
    """``CoreLoop`` of ``core.h``: one loop (its blocks, runs, signal vectors, failures)."""

    _fields_ = [("blocks", _P), ("n_blocks", _I), ("jacobi", _I), ("n_runs", _L), ("sig", _P),
                ("n_sig", _L), ("fail_step", _P), ("fail_block", _P), ("fail_nan", _P),
                ("msgs", _P), ("msglen", ctypes.c_size_t)]


class LoopCall(ctypes.Structure):
    """``CoreLoopCall`` of ``core.h``: one call of :c:func:`core_loop` (its steps, feed and
    recording)."""

    _fields_ = [("ref", _P), ("n_feed", _L), ("ref_steps", _L), ("which", _P), ("end", _P),
                ("k0", _L), ("n_steps", _L), ("t0", ctypes.c_double), ("h", ctypes.c_double),
                ("rec", _P), ("n_rec", _L), ("rec_slots", _P), ("cols", _P), ("rec_width", _L),
                ("n_keep", _L), ("keep_runs", _P), ("keep_out", _P), ("keep_offsets", _P),
                ("keep_step", _L), ("n_keep_slots", _L), ("keep_slots", _P)]


_DOUBLES = ctypes.POINTER(ctypes.c_double)
_INIT = ctypes.CFUNCTYPE(ctypes.c_int, _DOUBLES, _DOUBLES, _DOUBLES, ctypes.c_char_p,
                         ctypes.c_size_t)
_STEP = ctypes.CFUNCTYPE(ctypes.c_int, _DOUBLES, _DOUBLES, _DOUBLES, _DOUBLES, ctypes.c_double,
                         ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t)
_BlockInfo._fields_ = [("name", ctypes.c_char_p), ("np", ctypes.c_int), ("nu", ctypes.c_int),
                       ("ny", ctypes.c_int), ("nx", ctypes.c_int), ("init", _INIT),
                       ("step", _STEP)]


def doubles(values: Sequence[float] | int) -> Any:
    """A ctypes array of doubles: of ``values``, or of that many zeros."""
    if isinstance(values, int):
        return (ctypes.c_double * values)()
    return (ctypes.c_double * len(values))(*values)


class NativeBlock:
    """One block of the core: its sizes, its :class:`~fmus.native.layout.Layout` and its
    ``init`` and ``step`` (ctypes arrays of doubles, or sequences converted on the way)."""

    def __init__(self, core: Core, info: _BlockInfo, address: int) -> None:
        self.core = core
        self.name = info.name.decode()
        self.np, self.nu, self.ny, self.nx = info.np, info.nu, info.ny, info.nx
        self.layout: Layout = layout(self.name)
        self.address = address
        self._init, self._step = info.init, info.step
        self._msg = ctypes.create_string_buffer(MESSAGE_LENGTH)

    def parameters(self, values: Any = None) -> Any:
        """``p`` for parameter values: a parameter dataclass of the block, or a mapping of
        flat names (``{"M.x": 0.35}``) over the defaults; a choice as its text or index, a
        Boolean as a bool or 0/1.  The values are checked by :meth:`init`.

        Raises
        ------
        BlockError
            For a name the block does not have, listing the known ones.
        """
        given: Mapping[str, Any]
        if values is None:
            given = {}
        elif isinstance(values, Mapping):
            given = values
        else:
            given = flatten(values)
            if spec(self.name).fixed_step:  # the FMU's own parameter, at its default
                given[SAMPLE_PERIOD_PARAMETER] = SAMPLE_PERIOD
        unknown = sorted(set(given) - {q.name for q in self.layout.parameters}
                         - set(self.layout.strings))
        if unknown:
            raise BlockError(f"{self.name}: unknown parameter(s) {unknown}; known: "
                             f"{sorted(q.name for q in self.layout.parameters)}")
        p = []
        for par in self.layout.parameters:
            value = given.get(par.name, par.start)
            if par.choices and isinstance(value, str):
                value = par.choices.index(value)
            p.append(float(value))
        return doubles(p)

    def init(self, p: Any) -> tuple[Any, Any]:
        """The start state and outputs ``(x, y)`` for the parameters ``p``.

        Raises
        ------
        BlockError
            With the block's message for a parameter out of its range.
        """
        x, y = doubles(self.nx), doubles(self.ny)
        if self._init(_as_doubles(p, self.np), x, y, self._msg, MESSAGE_LENGTH):
            raise BlockError(f"{self.name}: {self._msg.value.decode()}")
        return x, y

    def step(self, p: Any, x: Any, u: Any, t: float, h: float, y: Any = None) -> Any:
        """One step: ``x`` advanced in place, the outputs returned (into ``y`` if given).

        Raises
        ------
        BlockError
            With the block's message (a NaN input named, the stage beyond its travel); ``x``
            is then unchanged.
        """
        y = doubles(self.ny) if y is None else y
        if self._step(_as_doubles(p, self.np), x, _as_doubles(u, self.nu), y, t, h, self._msg,
                      MESSAGE_LENGTH):
            raise BlockError(f"{self.name}: {self._msg.value.decode()}")
        return y

    def step_many(self, n: int, p: Any, x: Any, u: Any, y: Any, t: float, h: float,
                  shared_parameters: bool = False, repeat: int = 1) -> None:
        """One step of ``n`` runs (``core_step_many``): row ``r`` of the flat arrays ``x``
        (n * nx), ``u`` (n * nu), ``y`` (n * ny) and of ``p`` (n * np, or one row shared by
        all runs, or with ``repeat`` row ``r // repeat`` of ``n / repeat`` rows); anything
        with the buffer protocol of C doubles (numpy arrays too).

        Raises
        ------
        BlockError
            Naming the first run refused, with its message.
        ValueError
            For a ``repeat`` that is not a positive divisor of ``n``.
        """
        if repeat < 1 or n % repeat:
            raise ValueError(f"repeat must be a positive divisor of n = {n}, got {repeat}")
        rows = 1 if shared_parameters else n // repeat
        refused = self.core.lib.core_step_many(
            self.address, n, _pointer(p, rows * self.np, "p"), 0 if shared_parameters else self.np,
            repeat, _pointer(x, n * self.nx, "x"), _pointer(u, n * self.nu, "u"),
            _pointer(y, n * self.ny, "y"), t, h, self._msg, MESSAGE_LENGTH)
        if refused >= 0:
            raise BlockError(f"{self.name} (run {refused}): {self._msg.value.decode()}")


def _as_doubles(values: Any, n: int) -> Any:
    if isinstance(values, ctypes.Array):
        return values
    if len(values) != n:
        raise ValueError(f"expected {n} values, got {len(values)}")
    return doubles(values)


def _pointer(values: Any, size: int, name: str) -> Any:
    """A pointer to ``size`` C doubles of ``values``: a ctypes array or a numpy float64
    array, C-contiguous (checked: the C side trusts the sizes)."""
    if isinstance(values, ctypes.Array):
        if ctypes.sizeof(values) < size * ctypes.sizeof(ctypes.c_double):
            raise ValueError(f"{name} holds fewer than {size} doubles")
        return ctypes.cast(values, ctypes.c_void_p)
    interface = getattr(values, "__array_interface__", None)
    if (interface is None or interface["typestr"] != "<f8" or not values.flags.c_contiguous
            or values.size < size):
        raise ValueError(f"{name} must be a C-contiguous float64 array of at least {size} values")
    return ctypes.c_void_p(interface["data"][0])


class Core:
    """The loaded library: ``core[name]`` is the :class:`NativeBlock` of a catalogue block;
    :meth:`table_block` makes a table block of :data:`TABLE_BLOCKS`."""

    def table_block(self, kind: str, params: Any = None, columns: Any = None) -> Any:
        """The table block ``kind`` (:data:`TABLE_BLOCKS`) in C, as the Python block's
        ``block(params, columns)`` makes it (:class:`fmus.native.core.tables.NativeRepetitive`)."""
        from fmus.native.core.tables import NativeRepetitive

        if kind not in TABLE_BLOCKS:
            raise KeyError(f"{kind} is no table block of the core; those: {list(TABLE_BLOCKS)}")
        return NativeRepetitive(self, params, columns)

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.lib = lib = ctypes.CDLL(str(path))
        lib.core_block_count.restype = ctypes.c_int
        lib.core_block_at.restype = ctypes.c_void_p
        lib.core_block_at.argtypes = [ctypes.c_int]
        lib.core_step_many.restype = ctypes.c_long
        lib.core_step_many.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p,
                                       ctypes.c_long, ctypes.c_long, ctypes.c_void_p,
                                       ctypes.c_void_p,
                                       ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                       ctypes.c_char_p, ctypes.c_size_t]
        lib.core_loop.restype = ctypes.c_long
        lib.core_loop.argtypes = [ctypes.POINTER(Loop), ctypes.POINTER(LoopCall)]
        lib.core_loop_sizeof.restype = ctypes.c_size_t
        lib.core_loop_sizeof.argtypes = [ctypes.c_int]
        for which, struct in enumerate((LoopBlock, Loop, LoopCall)):
            if lib.core_loop_sizeof(which) != ctypes.sizeof(struct):
                raise NativeCoreError(f"{path}: core.h's {struct.__name__} is not "
                                      f"{struct.__qualname__}'s layout here: rebuild it")
        lib.core_modal_reciprocals.restype = None
        lib.core_modal_reciprocals.argtypes = [_L, _L, _L, _I, _P, _P, _P]
        from fmus.native.core.tables import bind

        bind(lib)  # the table blocks' C (TABLE_BLOCKS)
        self.blocks: dict[str, NativeBlock] = {}
        for i in range(lib.core_block_count()):
            address = lib.core_block_at(i)
            info = _BlockInfo.from_address(address)
            block = NativeBlock(self, info, address)
            self.blocks[block.name] = block
        missing = sorted(set(STATES) - set(self.blocks))
        if missing:
            raise NativeCoreError(f"{path} lacks the blocks {missing}: rebuild it")
        for block in self.blocks.values():
            sizes = (len(block.layout.parameters), len(block.layout.inputs),
                     len(block.layout.outputs), len(block.layout.states))
            if sizes != (block.np, block.nu, block.ny, block.nx):
                raise NativeCoreError(f"{path}: {block.name} has (np, nu, ny, nx) = "
                                      f"{(block.np, block.nu, block.ny, block.nx)}, the catalogue "
                                      f"{sizes}: rebuild it")

    def modal_reciprocals(self, z: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """``1.0 / (z[..., None] - lam[:, None, :])`` of ``z`` ``(g, f)`` or ``(1, f)`` (one
        grid for all) and ``lam`` ``(g, n)``, complex: numpy's bits, in C (``modal.c``; the
        tuning's |S| peaks, :func:`orchestration.tuning.constraints.modal_reciprocals`)."""
        z = np.ascontiguousarray(z, dtype=complex)
        lam = np.ascontiguousarray(lam, dtype=complex)
        (g, n), f = lam.shape, z.shape[-1]
        if z.shape not in ((g, f), (1, f)):
            raise ValueError(f"z must have shape ({g}, f) or (1, f) beside lam {lam.shape}, "
                             f"got {z.shape}")
        out = np.empty((g, f, n), dtype=complex)
        self.lib.core_modal_reciprocals(g, f, n, len(z) > 1, z.ctypes.data, lam.ctypes.data,
                                        out.ctypes.data)
        return out

    def __getitem__(self, name: str) -> NativeBlock:
        spec(name)  # an unknown name: the catalogue's error, listing the known ones
        try:
            return self.blocks[name]
        except KeyError:
            raise NativeCoreError(f"block {name!r} has no native implementation; native: "
                                  f"{sorted(self.blocks)}") from None


_LOADED: dict[Path, Core] = {}


def load(out_dir: str | Path | None = None) -> Core:
    """The core, built if needed (:func:`build`) and loaded once per process.

    Raises
    ------
    NativeCoreError
        As :func:`build`.
    """
    path = build(out_dir)
    if path not in _LOADED:
        _LOADED[path] = Core(path)
    return _LOADED[path]


#: The environment variable that chooses the blocks the backends step (:func:`chosen`).
CORE_ENV = "CONTOURING_CORE"
#: Its values: ``auto`` (the default: the direct backend on the core when it builds, the
#: batch and the linearization on numpy), ``native`` (every backend on the core; an error
#: when it cannot be built), ``python`` (the Python blocks everywhere, for checking).
CORE_CHOICES = ("auto", "native", "python")
#: What ``auto`` puts on the core (the batch and the linearization stay on numpy this
#: release: their last bits differ from numpy's, docs/performance.md).
AUTO_NATIVE = ("direct",)
_SAID: list[str] = []
_CHOSEN: list[Core] = []
_UNCOVERED: set[tuple[str, str]] = set()


def chosen() -> str:
    """The value of :data:`CORE_ENV` (``auto`` when unset).

    Raises
    ------
    NativeCoreError
        For another value, naming the variable and the choices.
    """
    value = os.environ.get(CORE_ENV, "").strip().lower() or "auto"
    if value not in CORE_CHOICES:
        raise NativeCoreError(f"{CORE_ENV} must be one of {list(CORE_CHOICES)}, got {value!r}")
    return value


def for_backend(backend: str) -> Core | None:
    """The loaded core if ``backend`` (``"direct"``, ``"batch"``, ``"linearize"``) is to run
    on it (:func:`chosen`), else None: the Python blocks.

    Under ``auto`` a core that cannot be built (no C compiler, a failed compilation) is
    said once per process, in one line on stderr, and the Python blocks run.

    Raises
    ------
    NativeCoreError
        Under ``native`` when the core cannot be built.
    """
    choice = chosen()
    if choice == "python" or (choice == "auto" and backend not in AUTO_NATIVE):
        return None
    if _SAID:  # tried in this process, and said
        if choice == "native":
            raise NativeCoreError(_SAID[0])
        return None
    if _CHOSEN:  # built and loaded once per process (a build checks every source's hash)
        return _CHOSEN[0]
    try:
        _CHOSEN.append(load())
        return _CHOSEN[0]
    except NativeCoreError as exc:
        if choice == "native":
            raise
        if not _SAID:
            _SAID.append(str(exc))
            first = str(exc).splitlines()[0]
            sys.stderr.write(f"contouring: {first}; running on the Python blocks\n")
        return None


def say_python_blocks(backend: str, kinds: Sequence[str]) -> None:
    """Say that ``kinds`` (blocks with no C law in the loaded core) run on the Python blocks
    of ``backend`` although ``CONTOURING_CORE=native`` asked for the core: one line on
    stderr, once per process per backend and block (a block of ``components`` need not have
    a C law of the core's loop: RepetitiveControl, whose C is its native FMU's,
    ``fmus/native/fmi/repetitive.c``, stepped on its own (:data:`TABLE_BLOCKS`) while the
    loop around it runs on the Python blocks; the results are the same bits)."""
    if chosen() != "native":
        return
    new = sorted({k for k in kinds if (backend, k) not in _UNCOVERED})
    if new:
        _UNCOVERED.update((backend, k) for k in new)
        tables = [k for k in new if k in TABLE_BLOCKS]
        runs = ("the loop" if tables else "it" if len(new) == 1 else "them")
        also = f" ({', '.join(tables)} on its native FMU's C)" if tables else ""
        sys.stderr.write(f"contouring: no C law (fmus/native/core) for {', '.join(new)}: the "
                         f"{backend} backend runs {runs} on the Python blocks{also}\n")


def main() -> int:
    """``python -m fmus.native.core``: build the core (``make .venv/.installed`` runs it);
    without a C compiler one line says so and the Python blocks will run (exit 0)."""
    try:
        path = build()
    except NativeCoreError as exc:
        print(f"contouring: {str(exc).splitlines()[0]}; the backends run on the Python blocks")
        return 0
    print(f"contouring: native core {path}")
    return 0
