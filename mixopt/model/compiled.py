"""Compile ``casadi.Function`` objects to C once, cache the shared library, call it in batches.

A library is keyed by what determines its code: a name, the topology (e.g. the number of
joints), the CasADi version, the compiler flags, the CPU's instruction set (for a native
build) and a hash of the Python source files that derive the graph. A later run (or a worker
process) with the same key skips the symbolic derivation and the C compiler and just loads
the library. That also sidesteps CasADi's JIT, whose functions recompile when unpickled.

Compiler flags: ``-O3 -march=native`` when the compiler accepts ``-march=native`` (probed
once per process), else ``-O3``. Setting ``MIXOPT_PORTABLE=1`` gives a portable build
(``-O2``, no ``-march``) that runs on any CPU of the same architecture; use it for a cache
shared by machines of different CPUs if one library for all is wanted. A native library's key
includes this CPU's instruction-set features, so a cache shared between different CPUs (a Dask
cluster on one file system) never loads a library built for another CPU. The two builds
agree to about 1e-15 relative, not bit for bit: ``-march=native`` lets the compiler fuse
``a*b + c`` into one fused multiply-add (FMA), which rounds once instead of twice and so
changes the last bits. Results are therefore bit-identical between runs on one kind of CPU,
not between CPUs with different instruction sets; a cluster of mixed CPUs that must agree
bit for bit runs the portable build.

Both builds add :data:`CALL_FLAGS` where the compiler accepts them, because of how CasADi's
generated code calls its helpers. ``casadi_sq``, ``casadi_fmax``, ``casadi_fabs`` and
``casadi_sign`` are ordinary exported functions of the library. Under ``-fPIC`` the compiler
must assume another library may replace them, so it neither inlines them nor calls them
directly: the per-condition graph made about 7,800 calls through the procedure linkage table
per design-angle column. ``-fno-semantic-interposition`` lets it inline them, and changes no
value: the portable build with it is bit-identical to plain ``-O2``. (``-fno-math-errno``, which
makes ``sqrt`` one instruction, was measured too and left out: it made the per-condition graph
another 7-16 % faster but tripled its compile time at ``-O2``, and the drive-sizing graph's more.)

Besides each function CasADi generates, the library holds a ``<name>_batch`` entry point
that loops over N samples in C; :class:`BatchedFunction` calls it through ``ctypes`` on
numpy buffers, so a batch costs one Python call (a few microseconds) plus the arithmetic.
For an SX function that loop is lane-vectorised (:mod:`mixopt.model.lanes`: one pass of the
body evaluates as many samples as a vector register holds); ``lanes=False`` keeps the
scalar template (``_BATCH_TEMPLATE``), which is also what a function the lane module does not
take gets.
(Calling a ``casadi.Function`` per sample costs tens of microseconds, and even
``Function.map`` spends more time converting numpy arrays than computing.)

Libraries live in the self-checking cache of :mod:`mixopt.model.libcache`: verified by a
content hash before loading, rebuilt when corrupt, built once under a file lock, in
``$MIXOPT_CACHE_DIR`` or ``~/.cache/mixopt`` (a temporary folder if that cannot be written).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import threading
from collections.abc import Callable, Iterable, Sequence
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np

from . import csplit, libcache, orphans
from . import lanes as _lanes
from .libcache import cache_dir

__all__ = ["BatchedFunction", "InterpretedFunction", "Library", "c_compiler", "cache_dir", "compile_c",
           "compile_functions", "compile_units", "CALL_FLAGS", "compiler_flags", "cpu_features", "library_key",
           "load_or_build", "portable_build", "PORTABLE_FLAGS"]

PORTABLE_ENV = "MIXOPT_PORTABLE"
#: flags of the portable build (``MIXOPT_PORTABLE=1``): any CPU of the architecture
PORTABLE_FLAGS = ("-O2",)
#: added to both builds where the compiler takes them: CasADi's helper functions inlined (see
#: the module docstring; no value changes)
CALL_FLAGS = ("-fno-semantic-interposition",)
LINK_FLAGS = ("-fPIC", "-shared")
#: Batches of at most this many samples go through per-thread buffers whose addresses are
#: known in advance: reading ``ndarray.ctypes.data`` costs ~2 us per array, more than the
#: copy of a few columns.
STAGED_SAMPLES = 32

_BATCH_TEMPLATE = """
CASADI_SYMBOL_EXPORT int {name}_batch(const casadi_real** arg0, const casadi_int* astride,
                                      casadi_real** res0, const casadi_int* rstride, casadi_int N,
                                      casadi_int* iw, casadi_real* w) {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_int k, i;
  for (i = 0; i < {sz_arg}; ++i) arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) res[i] = 0;
  for (k = 0; k < N; ++k) {{
    for (i = 0; i < {n_in}; ++i) arg[i] = arg0[i] + k * astride[i];
    for (i = 0; i < {n_out}; ++i) res[i] = res0[i] + k * rstride[i];
    if ({name}(arg, res, iw, w, 0)) return 1;
  }}
  return 0;
}}
CASADI_SYMBOL_EXPORT casadi_int {name}_batch_work(casadi_int which) {{
  return which == 0 ? {sz_iw} : {sz_w};
}}
"""


def portable_build() -> bool:
    """True if ``$MIXOPT_PORTABLE`` asks for a portable build (any value but empty, 0, false, no)."""
    return os.environ.get(PORTABLE_ENV, "").strip().lower() not in ("", "0", "false", "no")


def c_compiler() -> str | None:
    """The C compiler to use (``$CC``, then gcc, cc, clang), or None if there is none."""
    for cand in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


@cache
def _accepts(cc: str, flag: str) -> bool:
    """Whether ``cc`` compiles a trivial file with ``flag`` (e.g. clang on some targets lacks -march=native)."""
    try:
        res = subprocess.run([cc, flag, "-x", "c", "-c", "-o", os.devnull, "-"], input="int mixopt_probe;\n",
                             check=False, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0


def compiler_flags(cc: str | None = None, *, portable: bool | None = None) -> tuple[str, ...]:
    """Optimisation flags of a build: :data:`PORTABLE_FLAGS` when portable (default:
    :func:`portable_build`), else ``("-O3", "-march=native")`` if the compiler accepts it,
    else ``("-O3",)``; then each of :data:`CALL_FLAGS` the compiler accepts."""
    cc = cc or c_compiler()
    if portable_build() if portable is None else portable:
        base: tuple[str, ...] = PORTABLE_FLAGS
    else:
        base = ("-O3", "-march=native") if cc and _accepts(cc, "-march=native") else ("-O3",)
    return base + tuple(f for f in CALL_FLAGS if cc and _accepts(cc, f))


@cache
def cpu_features() -> str:
    """The instruction-set identity of this CPU: the architecture and its feature flags.

    From the first ``flags`` (x86) or ``Features`` (ARM) line of ``/proc/cpuinfo``, sorted;
    where there is none (not Linux), the architecture and processor name."""
    feats = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            k, _, v = line.partition(":")
            if k.strip() in ("flags", "Features"):
                feats = " ".join(sorted(v.split()))
                break
    except OSError:
        pass
    return f"{platform.machine()}|{feats or platform.processor()}"


def library_key(name: str, topology: Iterable, sources: Iterable[str | Path],
                flags: Sequence[str] | None = None, *, lanes: bool = True) -> str:
    """Cache key of a library: name + hash of everything that determines its machine code
    (``lanes``: whether its small functions get lane-vectorised batch loops, as
    :func:`load_or_build` builds them; then the lane module's source is part of the key)."""
    flags = tuple(compiler_flags() if flags is None else flags)
    target = cpu_features() if "-march=native" in flags else platform.machine()
    h = hashlib.sha256()
    h.update(f"{name}|{tuple(topology)}|casadi {ca.__version__}|{flags}|{LINK_FLAGS}|{target}|{_BATCH_TEMPLATE}"  # type: ignore[attr-defined]  # not in casadi's stubs
             .encode())
    if lanes:
        h.update(Path(_lanes.__file__).read_bytes())
    for src in sorted(str(s) for s in sources):
        h.update(Path(src).read_bytes())
    return f"{name}_{h.hexdigest()[:16]}"


class _Workspace:
    """One thread's scratch for one function: CasADi's work vectors and the staging buffers
    (their addresses taken once) for small batches."""

    def __init__(self, fn: BatchedFunction):
        self.iw = np.zeros(max(fn.sz_iw, 1), dtype=np.int64)
        self.w = np.zeros(max(fn.sz_w, 1))
        self.ins = [np.zeros((s, STAGED_SAMPLES), order="F") for s in fn.in_sizes]
        self.outs = [np.zeros((s, STAGED_SAMPLES), order="F") for s in fn.out_sizes]
        self.arg = (ctypes.c_void_p * len(self.ins))(*[a.ctypes.data for a in self.ins])
        self.res = (ctypes.c_void_p * len(self.outs))(*[o.ctypes.data for o in self.outs])
        self.iw_p, self.w_p = self.iw.ctypes.data, self.w.ctypes.data
        self.shared = [a[:, 0] for a in self.ins]
        self.views: dict[int, tuple[list[np.ndarray], list[np.ndarray]]] = {}

    def columns(self, N: int):
        if N not in self.views:
            self.views[N] = ([a[:, :N] for a in self.ins], [o[:, :N] for o in self.outs])
        return self.views[N]


class BatchedFunction:
    """Call a compiled function over N samples: ``f(*inputs)`` with each input either shared
    (a 1-D array of the input's size) or per sample (``(size, N)``, one column a sample).
    Returns one ``(size_out, N)`` array per output (Fortran order: columns are contiguous),
    always newly allocated (callers may keep them). Thread-safe: each thread has its own work
    buffers."""

    def __init__(self, lib: ctypes.CDLL, fn: ca.Function, path: str):
        self.name, self.path = fn.name(), path
        self.in_sizes = [fn.sparsity_in(i).numel() for i in range(fn.n_in())]
        self.out_sizes = [fn.sparsity_out(i).numel() for i in range(fn.n_out())]
        self.in_names, self.out_names = fn.name_in(), fn.name_out()
        work = getattr(lib, f"{self.name}_batch_work")
        work.restype, work.argtypes = ctypes.c_longlong, [ctypes.c_longlong]
        self.sz_iw, self.sz_w = int(work(0)), int(work(1))
        self._c = getattr(lib, f"{self.name}_batch")
        self._c.restype = ctypes.c_int
        self._c.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_longlong,
                            ctypes.c_void_p, ctypes.c_void_p]
        self._rstride = (ctypes.c_longlong * len(self.out_sizes))(*self.out_sizes)
        self._astrides: dict[tuple[int, ...], ctypes.Array] = {}
        self._tls = threading.local()

    def _workspace(self) -> _Workspace:
        ws = getattr(self._tls, "ws", None)
        if ws is None:
            ws = self._tls.ws = _Workspace(self)
        return ws

    def _astride(self, strides: tuple[int, ...]) -> ctypes.Array:
        arr = self._astrides.get(strides)
        if arr is None:
            arr = self._astrides[strides] = (ctypes.c_longlong * len(strides))(*strides)
        return arr

    def __call__(self, *inputs: np.ndarray, N: int | None = None) -> list[np.ndarray]:
        if len(inputs) != len(self.in_sizes):
            raise ValueError(f"{self.name} takes {len(self.in_sizes)} inputs {self.in_names}, got {len(inputs)}")
        arrays, strides = [], []
        for name, size, x in zip(self.in_names, self.in_sizes, inputs):
            a = x if type(x) is np.ndarray else np.asarray(x, dtype=np.float64)
            if a.ndim == 2 and a.shape[0] == size:
                if N is None:
                    N = a.shape[1]
                elif a.shape[1] != N:
                    raise ValueError(f"{self.name}: input {name} has {a.shape[1]} samples, expected {N}")
                strides.append(size)
            elif a.shape == (size,):
                strides.append(0)
            else:
                raise ValueError(f"{self.name}: input {name} must have shape ({size},) or ({size}, N), got {a.shape}")
            arrays.append(a)
        N = 1 if N is None else N
        ws = self._workspace()
        astride = self._astride(tuple(strides))
        if N <= STAGED_SAMPLES:
            ins, outs = ws.columns(N)
            for a, s, buf, col in zip(arrays, strides, ins, ws.shared):
                np.copyto(buf if s else col, a)  # converts dtype and layout in the same pass
            if self._c(ws.arg, astride, ws.res, self._rstride, N, ws.iw_p, ws.w_p) != 0:
                raise RuntimeError(f"{self.name}: evaluation failed")
            return [o.copy(order="F") for o in outs]
        arrays = [np.asfortranarray(a, dtype=np.float64) for a in arrays]
        outs = [np.empty((size, N), order="F") for size in self.out_sizes]
        arg = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
        res = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
        if self._c(arg, astride, res, self._rstride, N, ws.iw_p, ws.w_p) != 0:
            raise RuntimeError(f"{self.name}: evaluation failed")
        return outs

    def __reduce__(self):
        return _reload, (self.path, self.name)


class InterpretedFunction:
    """The same call convention as :class:`BatchedFunction` on CasADi's SX virtual machine
    (no C compiler needed; slower)."""

    def __init__(self, fn: ca.Function):
        self.fn, self.name = fn, fn.name()
        self.in_sizes = [fn.sparsity_in(i).numel() for i in range(fn.n_in())]
        self.out_sizes = [fn.sparsity_out(i).numel() for i in range(fn.n_out())]
        self.in_names, self.out_names = fn.name_in(), fn.name_out()
        self._maps: dict[tuple, ca.Function] = {}

    def __call__(self, *inputs: np.ndarray, N: int | None = None) -> list[np.ndarray]:
        arrays = [np.asarray(x, dtype=np.float64) for x in inputs]
        shared = tuple(i for i, a in enumerate(arrays) if a.ndim == 1)
        per = [a.shape[1] for a in arrays if a.ndim == 2]
        N = per[0] if per else (N or 1)
        key = (N, shared)
        if key not in self._maps:
            self._maps[key] = self.fn.map(f"{self.name}_map{N}", "serial", N, list(shared), [])
        args = [a if a.ndim == 1 else a.reshape(a.shape[0], -1) for a in arrays]
        res = self._maps[key](*args)
        out = res if isinstance(res, (list, tuple)) else [res]
        return [np.asarray(o).reshape(size, N, order="F") for o, size in zip(out, self.out_sizes)]


class Library:
    """A compiled shared library of functions: ``lib[name]`` batched, ``lib.external(name)`` as CasADi."""

    def __init__(self, path: Path, functions: dict[str, ca.Function] | None = None):
        self.path = path
        self._lib = ctypes.CDLL(str(path))
        self._batched: dict[str, BatchedFunction] = {}
        self._external: dict[str, ca.Function] = dict(functions or {})

    def external(self, name: str) -> ca.Function:
        """The function as a ``casadi.Function`` (for use inside other CasADi graphs)."""
        if name not in self._external:
            self._external[name] = ca.external(name, str(self.path))
        return self._external[name]

    def __getitem__(self, name: str) -> BatchedFunction:
        if name not in self._batched:
            self._batched[name] = BatchedFunction(self._lib, self.external(name), str(self.path))
        return self._batched[name]


_LIBRARIES: dict[str, Library] = {}


def _reload(path: str, name: str) -> BatchedFunction:
    if path not in _LIBRARIES:
        reason = libcache.check(Path(path))
        if reason is not None:  # the parent verified it; something changed the file since
            raise RuntimeError(f"compiled library {path} cannot be loaded: {reason}; rerun to rebuild it")
        _LIBRARIES[path] = Library(Path(path))
    return _LIBRARIES[path][name]


def load_or_build(name: str, topology: Iterable, sources: Iterable[str | Path],
                  builder: Callable[[], dict[str, ca.Function]], *, flags: Sequence[str] | None = None,
                  what: str = "first run with this code; can take a minute", lanes: bool = True,
                  split_above: int | None = None) -> Library:
    """The cached library for ``(name, topology, sources)``, compiling it first if needed.

    Parameters
    ----------
    name, topology, sources : what the cache key is made of (see :func:`library_key`)
    builder : callable - returns every function of the library; called only on a cache miss
    flags : sequence of str, optional - optimisation flags (default :func:`compiler_flags`)
    what : str, optional - a few words for the progress line of a long build
    lanes : bool, optional - lane-vectorised batch loops for the functions that take them
        (:mod:`mixopt.model.lanes`; default True; False: the scalar loop for every function)
    split_above : int, optional - functions of more instructions are compiled in parts
        (default :data:`mixopt.model.lanes.SPLIT_INSTRUCTIONS`; see :func:`compile_functions`)
    """
    flags = tuple(compiler_flags() if flags is None else flags)
    key = library_key(name, (*topology, *(() if split_above is None else (("split_above", int(split_above)),))),
                      sources, flags, lanes=lanes)
    funcs: dict[str, ca.Function] = {}

    def build(out: Path) -> None:
        funcs.update(builder())
        compile_functions(list(funcs.values()), key, out, flags, lanes=lanes, split_above=split_above)

    so = libcache.ensure(key, build, what=what)
    if str(so) not in _LIBRARIES:
        try:
            _LIBRARIES[str(so)] = Library(so, funcs or None)
        except OSError as e:  # checksum fine but not loadable here (e.g. copied from another system)
            libcache.quarantine(so, f"it cannot be loaded: {e}")
            so = libcache.ensure(key, build, what=what)
            _LIBRARIES[str(so)] = Library(so, funcs or None)
    return _LIBRARIES[str(so)]


def compile_functions(funcs: Sequence[ca.Function], key: str, out: Path, flags: Sequence[str] | None = None, *,
                      lanes: bool = True, progress: Callable[[int, int], None] | None = None,
                      split_above: int | None = None) -> None:
    """Generate C for ``funcs`` (plus batch loops: lane-vectorised where ``lanes``, the build
    (:func:`mixopt.model.lanes.applies`) and the function (:func:`mixopt.model.lanes.batch_source`)
    take it, else scalar) and compile it into the shared library ``out``.

    A function of more than ``split_above`` instructions (default
    :data:`mixopt.model.lanes.SPLIT_INSTRUCTIONS`) is compiled in parts: its lane body by
    :func:`mixopt.model.lanes.split_source`, and CasADi's own C of the library by
    :func:`mixopt.model.csplit.split` (at ``-O0`` where the batches run lane loops, else at
    :data:`mixopt.model.lanes.LARGE_OPT`), the units in parallel (``progress(done, total)``
    after each)."""
    cg = ca.CodeGenerator(f"{key}.c", {"with_header": False})
    for f in funcs:
        cg.add(f)
    flags = tuple(compiler_flags() if flags is None else flags)
    lanes = lanes and _lanes.applies(flags, cpu_features())
    loops: list[str | None] = []
    units: list[str] = []
    split_above = _lanes.SPLIT_INSTRUCTIONS if split_above is None else int(split_above)
    big = [f.n_instructions() > split_above for f in funcs]
    for f, large in zip(funcs, big):
        split = _lanes.split_source(f) if lanes and large else None
        loops.append(split[0] if split else _lanes.batch_source(f) if lanes and not large else None)
        units += split[1] if split else []
    lane_flags = _lanes.build_flags(flags, [f for f, loop in zip(funcs, loops) if loop])
    dump = cg.dump()
    scalar_units: list[str] = []
    if any(big):  # gcc takes minutes on one function this large (see mixopt.model.csplit)
        dump, scalar_units = csplit.split(dump, f"{key}_s")
    # _GNU_SOURCE before the first header: glibc then declares sincos, which the lane loops call
    src = "#define _GNU_SOURCE\n#include <stdlib.h>\n" + dump + (_lanes.prelude() if any(loops) else "")
    for f, loop in zip(funcs, loops):
        src += loop or _BATCH_TEMPLATE.format(
            name=f.name(), sz_arg=max(f.sz_arg(), 1), sz_res=max(f.sz_res(), 1), sz_iw=f.sz_iw(), sz_w=f.sz_w(),
            n_in=f.n_in(), n_out=f.n_out())
    if units or scalar_units:
        # CasADi's own C of a function with a lane loop only serves single calls: -O0
        rest = tuple(f for f in lane_flags if not f.startswith("-O"))
        low = ("-O0" if units else _lanes.LARGE_OPT, *rest)
        compile_units([src, *units, *scalar_units], key, out, lane_flags, progress=progress,
                      unit_flags=[lane_flags] * (1 + len(units)) + [low] * len(scalar_units))
    else:
        compile_c(src, key, out, lane_flags)


def _run(cmd: list[str], key: str, n_flags: int) -> None:
    try:
        res = orphans.run_tied(cmd)  # killed with this process: no orphan compiler
    except OSError as e:
        res = subprocess.CompletedProcess(cmd, -1, "", str(e))
    if res.returncode != 0:
        raise RuntimeError(
            f"compiling {key}.c with {' '.join(cmd[:1 + n_flags])} failed (exit {res.returncode}):\n"
            f"{(res.stderr or res.stdout or '(no output)')[-4000:]}\n"
            f"The compiler is $CC (now {os.environ.get('CC', 'unset')!r}), else gcc, cc or clang on PATH: set CC "
            f"to a working C compiler, or pass compiled=False to use CasADi's interpreter (slower).")


def _compiler() -> str:
    cc = c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set $CC, or install gcc); use compiled=False instead")
    return cc


def compile_c(src: str, key: str, out: Path, flags: Sequence[str] | None = None) -> None:
    """Compile the C source ``src`` into the shared library ``out`` (``key`` names the files)."""
    cc = _compiler()
    flags = tuple(compiler_flags(cc) if flags is None else flags)
    with orphans.scratch_dir() as tmp:
        c_file = Path(tmp) / f"{key}.c"
        c_file.write_text(src)
        _run([cc, *flags, *LINK_FLAGS, str(c_file), "-o", str(out), "-lm"], key, len(flags))


def compile_units(srcs: Sequence[str], key: str, out: Path, flags: Sequence[str] | None = None, *,
                  jobs: int | None = None, progress: Callable[[int, int], None] | None = None,
                  unit_flags: Sequence[Sequence[str]] | None = None) -> None:
    """Compile the translation units ``srcs`` (``jobs`` at a time, default one per core) and
    link them into the shared library ``out``; ``progress(done, total)`` after each unit;
    ``unit_flags``: each unit's own flags instead of ``flags``."""
    from concurrent.futures import ThreadPoolExecutor

    cc = _compiler()
    flags = tuple(compiler_flags(cc) if flags is None else flags)
    with orphans.scratch_dir() as tmp:
        objs = []
        for k, src in enumerate(srcs):
            (Path(tmp) / f"{key}_{k}.c").write_text(src)
            objs.append(str(Path(tmp) / f"{key}_{k}.o"))
        done = [0]
        lock = threading.Lock()

        def one(k: int) -> None:
            fl = flags if unit_flags is None else tuple(unit_flags[k])
            _run([cc, *fl, "-fPIC", "-c", str(Path(tmp) / f"{key}_{k}.c"), "-o", objs[k]], key, len(fl))
            with lock:
                done[0] += 1
                if progress is not None:
                    progress(done[0], len(srcs))

        if progress is not None:
            progress(0, len(srcs))
        with ThreadPoolExecutor(max_workers=jobs or os.cpu_count() or 1) as pool:
            list(pool.map(one, range(len(srcs))))
        _run([cc, "-shared", *objs, "-o", str(out), "-lm"], key, 0)
