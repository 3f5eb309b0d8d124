"""Compile ``casadi.Function``s to C once, cache the shared library, call it in batches.

A library is keyed by what determines its code: a name, the topology (e.g. the number of
joints), the CasADi version, the compiler flags and a hash of the Python source files that
derive the graph. A later run (or a worker process) with the same key skips the symbolic
derivation and the C compiler and just loads the library. That also sidesteps CasADi's JIT,
whose functions recompile when unpickled.

Besides each function CasADi generates, the library holds a ``<name>_batch`` entry point
that loops over N samples in C; :class:`BatchedFunction` calls it through ``ctypes`` on
numpy buffers without copies, so a batch costs one Python call (a few microseconds) plus the
arithmetic. (Calling a ``casadi.Function`` per sample costs tens of microseconds, and even
``Function.map`` spends more time converting numpy arrays than computing.)

The cache folder is ``$MIXOPT_CACHE_DIR`` or ``~/.cache/mixopt``. Writes go to a temporary
file that is renamed into place, so concurrent processes never see half a library.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

CFLAGS = ("-O2", "-fPIC", "-shared")
_BATCH_TEMPLATE = """
CASADI_SYMBOL_EXPORT int {name}_batch(const casadi_real** arg0, const casadi_int* astride,
                                      casadi_real** res0, const casadi_int* rstride, casadi_int N) {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_int k, i;
  casadi_int* iw = (casadi_int*) malloc(sizeof(casadi_int) * {sz_iw});
  casadi_real* w = (casadi_real*) malloc(sizeof(casadi_real) * {sz_w});
  if (!iw || !w) {{ free(iw); free(w); return 2; }}
  for (i = 0; i < {sz_arg}; ++i) arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) res[i] = 0;
  for (k = 0; k < N; ++k) {{
    for (i = 0; i < {n_in}; ++i) arg[i] = arg0[i] + k * astride[i];
    for (i = 0; i < {n_out}; ++i) res[i] = res0[i] + k * rstride[i];
    if ({name}(arg, res, iw, w, 0)) {{ free(iw); free(w); return 1; }}
  }}
  free(iw);
  free(w);
  return 0;
}}
"""


def cache_dir() -> Path:
    d = Path(os.environ.get("MIXOPT_CACHE_DIR") or Path.home() / ".cache" / "mixopt")
    d.mkdir(parents=True, exist_ok=True)
    return d


def c_compiler() -> str | None:
    """The C compiler to use (``$CC``, then gcc, cc, clang), or None if there is none."""
    for cand in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cand and shutil.which(cand):
            return cand
    return None


def library_key(name: str, topology: Iterable, sources: Iterable[str | Path]) -> str:
    h = hashlib.sha256()
    h.update(f"{name}|{tuple(topology)}|casadi {ca.__version__}|{CFLAGS}|{_BATCH_TEMPLATE}".encode())
    for src in sorted(str(s) for s in sources):
        h.update(Path(src).read_bytes())
    return f"{name}_{h.hexdigest()[:16]}"


class BatchedFunction:
    """Call a compiled function over N samples: ``f(*inputs)`` with each input either shared
    (a 1-D array of the input's size) or per sample (``(size, N)``, one column a sample).
    Returns one ``(size_out, N)`` array per output (Fortran order: columns are contiguous)."""

    def __init__(self, lib: ctypes.CDLL, fn: ca.Function, path: str):
        self.name, self.path = fn.name(), path
        self.in_sizes = [fn.sparsity_in(i).numel() for i in range(fn.n_in())]
        self.out_sizes = [fn.sparsity_out(i).numel() for i in range(fn.n_out())]
        self.in_names, self.out_names = fn.name_in(), fn.name_out()
        self._c = getattr(lib, f"{self.name}_batch")
        self._c.restype = ctypes.c_int

    def __call__(self, *inputs: np.ndarray, N: int | None = None) -> list[np.ndarray]:
        if len(inputs) != len(self.in_sizes):
            raise ValueError(f"{self.name} takes {len(self.in_sizes)} inputs {self.in_names}, got {len(inputs)}")
        arrays, strides = [], []
        for name, size, x in zip(self.in_names, self.in_sizes, inputs):
            a = np.asarray(x, dtype=np.float64)
            if a.ndim == 2 and a.shape[0] == size:
                if N is None:
                    N = a.shape[1]
                elif a.shape[1] != N:
                    raise ValueError(f"{self.name}: input {name} has {a.shape[1]} samples, expected {N}")
                a = np.asfortranarray(a)
                strides.append(size)
            elif a.shape == (size,):
                a = np.ascontiguousarray(a)
                strides.append(0)
            else:
                raise ValueError(f"{self.name}: input {name} must have shape ({size},) or ({size}, N), got {a.shape}")
            arrays.append(a)
        N = 1 if N is None else N
        outs = [np.empty((size, N), order="F") for size in self.out_sizes]
        arg = (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])
        res = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
        astr = (ctypes.c_longlong * len(arrays))(*strides)
        rstr = (ctypes.c_longlong * len(outs))(*self.out_sizes)
        if self._c(arg, astr, res, rstr, ctypes.c_longlong(N)) != 0:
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
        out = self._maps[key](*args)
        out = out if isinstance(out, (list, tuple)) else [out]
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
        _LIBRARIES[path] = Library(Path(path))
    return _LIBRARIES[path][name]


def load_or_build(name: str, topology: Iterable, sources: Iterable[str | Path],
                  builder: Callable[[], dict[str, ca.Function]]) -> Library:
    """The cached library for ``(name, topology, sources)``, compiling it first if needed.

    ``builder`` is called only on a cache miss; it returns every function of the library.
    """
    key = library_key(name, topology, sources)
    so = cache_dir() / f"{key}.so"
    funcs = None
    if not so.exists():
        funcs = builder()
        compile_functions(list(funcs.values()), key, so)
    if str(so) not in _LIBRARIES:
        _LIBRARIES[str(so)] = Library(so, funcs)
    return _LIBRARIES[str(so)]


def compile_functions(funcs: Sequence[ca.Function], key: str, so: Path) -> None:
    """Generate C for ``funcs`` (plus batch loops), compile it to ``so`` atomically."""
    cc = c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set $CC, or install gcc); use compiled=False instead")
    with tempfile.TemporaryDirectory(prefix="mixopt_cg_") as tmp:
        cg = ca.CodeGenerator(f"{key}.c", {"with_header": False})
        for f in funcs:
            cg.add(f)
        src = "#include <stdlib.h>\n" + cg.dump()
        for f in funcs:
            src += _BATCH_TEMPLATE.format(name=f.name(), sz_arg=max(f.sz_arg(), 1), sz_res=max(f.sz_res(), 1),
                                          sz_iw=max(f.sz_iw(), 1), sz_w=max(f.sz_w(), 1),
                                          n_in=f.n_in(), n_out=f.n_out())
        c_file = Path(tmp) / f"{key}.c"
        c_file.write_text(src)
        out = Path(tmp) / f"{key}.so"
        res = subprocess.run([cc, *CFLAGS, str(c_file), "-o", str(out), "-lm"], capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"compiling {key}.c failed:\n{res.stderr[-4000:]}")
        fd, tmp_so = tempfile.mkstemp(dir=so.parent, suffix=".so.tmp")
        os.close(fd)
        shutil.copyfile(out, tmp_so)
        os.replace(tmp_so, so)
