"""Lane-vectorised batch loops: CasADi's straight-line C rewritten to evaluate several samples at once.

An SX function's generated C is one straight-line body over scalar locals ``aNNN``. Every
sample of a batch runs that same body, so :func:`batch_source` rewrites it once with each
local a vector of doubles (GCC/Clang vector extensions: ``+ - * /`` act lane by lane), one
lane per sample: a pass of the body evaluates as many samples as the target's widest vector
register holds (the C picks it: 8 with AVX-512, 4 with AVX, else 2; at most
:data:`MAX_WIDTH`). The exported ``<name>_batch`` entry point keeps the scalar loop's signature
(:class:`mixopt.model.compiled.BatchedFunction` calls either alike):

- it copies each per-sample input into a lane-major staging block (input element ``j`` of lane
  ``l`` at ``j*lanes + l``; a shared input is broadcast once per call), runs the lane body,
  and copies the lanes' outputs back to their samples;
- a last, partial group of samples is padded with copies of its first sample, so a sample's
  value never depends on where it sits in a batch or on what else is in it.

What stays exact: ``+ - * /`` and ``sqrt`` are correctly rounded in every lane as in scalar
code; ``sin``, ``cos``, ``pow`` and the other libm calls run lane by lane through the same libm
(``sin`` and ``cos`` of one value through one ``sincos``, as GCC does in scalar code); a lane
whose argument has lane 0's bits takes lane 0's result, so a padded pass, or a pass whose
lanes share a point (the derivative directions of :mod:`mixopt.evaluation.tangents`), calls
libm once per operation instead of once per lane. What can change: under ``-march=native``
the compiler fuses ``a*b + c`` into FMAs, and it picks other pairs in vector code than in
scalar code, so the last bits differ from the scalar build (about
1e-16 relative; the tests hold them to 1e-12).

Speed (measured on this project's 2-core AVX-512 machine while writing this module, lane
loop against the scalar loop, same flags): 1.6-2.3x on the 4-joint arm's dynamics (1.56x in
``benchmarks.perf_dynamics``), 4.7x on a 16-joint arm's Lagrangian inverse dynamics (38,000
instructions), and 1.96x on the mixing arm's per-condition evaluation graph (142,629
instructions, 8,256 locals; ``benchmarks.perf_eval``). A call of fewer samples than a pass
holds still costs the whole pass: one design's evaluation took 0.80 ms against 0.62 ms with the
scalar loop, while a population's cost per design halved. Two things decided the evaluation
graph's figure:

- ``sqrt`` must be one vector instruction. Lane by lane, scalar ``sqrt``'s ``errno`` check
  (a compare and a branch per lane) made the same graph 0.81x the scalar loop.
- Large lane functions compile at ``-O1`` (:data:`LARGE_OPT`, for bodies over
  :data:`LARGE_INSTRUCTIONS`): the per-condition graph then compiled in 13 s and ran at
  51,000 columns/s; at ``-O3`` it compiled in 253 s and ran at 47,000 (its scheduling keeps
  more vectors live, and they spill). Explicit vector code needs no auto-vectoriser. Small
  functions keep the library's flags: at ``-O1`` the 4-joint inverse dynamics ran 20 % slower.
- A lane body of more than :data:`SPLIT_INSTRUCTIONS` (or a library's ``split_above``) is
  compiled in parts (:func:`split_source`): functions of :data:`PART_STATEMENTS` statements,
  :data:`UNIT_PARTS` to a translation unit, compiled in parallel. As one function, the
  460,000-instruction tangent of the per-condition graph took gcc 288 s and 6.5 GB even at
  ``-O0``; in parts, each unit of 50,000 statements takes about 6.6 s at ``-O1``. A value used
  only in its own part stays a local of that part; one read by a later part is stored to a
  work array (the slot of its CasADi name) and read back from there.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import casadi as ca

__all__ = ["LARGE_INSTRUCTIONS", "LARGE_OPT", "MAX_WIDTH", "PART_STATEMENTS", "SPLIT_INSTRUCTIONS", "UNIT_PARTS", "applies",
           "batch_source", "build_flags", "prelude", "split_source"]

#: the most samples per pass of a lane body (8 doubles: one AVX-512 register; the C picks 8, 4
#: or 2 by the target's instruction set, see the prelude); the work buffers are sized for it
MAX_WIDTH = 8
#: a library with a lane function of more instructions than this compiles at :data:`LARGE_OPT`
#: (see the module docstring for the measurements either side)
LARGE_INSTRUCTIONS = 50_000
LARGE_OPT = "-O1"
#: a lane function of more instructions than this is compiled in parts (:func:`split_source`)
SPLIT_INSTRUCTIONS = 200_000
#: statements per part of a split lane body
PART_STATEMENTS = 2_000
#: parts per translation unit of a split lane body (about 6.6 s of gcc at -O1 on this machine)
UNIT_PARTS = 25

_PRELUDE = r"""
/* lanes per pass: one register of the target's widest vector unit (AVX-512: 8 doubles,
   AVX: 4, else 2). Wider than the registers, vector code costs the compiler far more memory
   (8 lanes on SSE2 took gcc past 16 GB on the evaluation graph). */
#if defined(__AVX512F__)
#define MIXOPT_LANES 8
#elif defined(__AVX__)
#define MIXOPT_LANES 4
#else
#define MIXOPT_LANES 2
#endif
typedef double mixopt_vd __attribute__((vector_size(8 * MIXOPT_LANES)));
typedef long long mixopt_vl __attribute__((vector_size(8 * MIXOPT_LANES)));
#if MIXOPT_LANES == 8
#define VB(s) ((mixopt_vd){s, s, s, s, s, s, s, s})
#elif MIXOPT_LANES == 4
#define VB(s) ((mixopt_vd){s, s, s, s})
#else
#define VB(s) ((mixopt_vd){s, s})
#endif
static inline mixopt_vd vsel(mixopt_vl m, mixopt_vd a, mixopt_vd b) {
  return (mixopt_vd)((m & (mixopt_vl)a) | (~m & (mixopt_vl)b)); }
static inline mixopt_vd vsq(mixopt_vd x) { return x*x; }
/* fabs clears the sign bit, the one bit of -0.0 */
static inline mixopt_vd vfabs(mixopt_vd x) { return (mixopt_vd)((mixopt_vl)x & ~(mixopt_vl)VB(-0.)); }
/* fmax's rule: the larger, or the one that is not NaN (x86's maxpd alone returns y for a NaN x) */
static inline mixopt_vd vfmax(mixopt_vd x, mixopt_vd y) { return vsel((mixopt_vl)((x > y) | (y != y)), x, y); }
static inline mixopt_vd vfmin(mixopt_vd x, mixopt_vd y) { return vsel((mixopt_vl)((x < y) | (y != y)), x, y); }
static inline mixopt_vd vsign(mixopt_vd x) {
  return vsel((mixopt_vl)(x < 0), VB(-1.), vsel((mixopt_vl)(x > 0), VB(1.), x)); }
static inline mixopt_vd vtruth(mixopt_vl m) { return vsel(m, VB(1.), VB(0.)); }
static inline mixopt_vd vif0(mixopt_vd c, mixopt_vd x) { return vsel((mixopt_vl)(c != 0), x, VB(0.)); }
/* sqrt is correctly rounded in every instruction set, so the vector instruction equals the
   scalar one; a loop of scalar sqrt keeps its errno check per lane and does not vectorise
   (it made the evaluation graph's lane loop slower than the scalar loop) */
#if MIXOPT_LANES == 8
#include <immintrin.h>
static inline mixopt_vd vsqrt(mixopt_vd x) { return (mixopt_vd)_mm512_sqrt_pd((__m512d)x); }
#elif MIXOPT_LANES == 4
#include <immintrin.h>
static inline mixopt_vd vsqrt(mixopt_vd x) { return (mixopt_vd)_mm256_sqrt_pd((__m256d)x); }
#elif defined(__SSE2__)
#include <emmintrin.h>
static inline mixopt_vd vsqrt(mixopt_vd x) { return (mixopt_vd)_mm_sqrt_pd((__m128d)x); }
#else
static inline mixopt_vd vsqrt(mixopt_vd x) { mixopt_vd r; int l;
  for (l = 0; l < MIXOPT_LANES; ++l) r[l] = sqrt(x[l]); return r; }
#endif
/* a lane holding lane 0's bits takes lane 0's libm result (the same function of the same
   bits): the padded lanes of a partial pass, and the lanes of a shared input (such as the
   point whose derivative directions are the lanes) call libm once */
#define MIXOPT_SAME(b, l) ((b)[l] == (b)[0])
/* sin and cos of one value through one sincos where the C library has it (glibc), as GCC
   merges them in scalar code */
#ifdef __GLIBC__
static inline void vsincos(mixopt_vd x, mixopt_vd* s, mixopt_vd* c) { int l; double sl, cl;
  mixopt_vl b = (mixopt_vl)x;
  for (l = 0; l < MIXOPT_LANES; ++l) {
    if (l && MIXOPT_SAME(b, l)) { (*s)[l] = (*s)[0]; (*c)[l] = (*c)[0]; continue; }
    sincos(x[l], &sl, &cl); (*s)[l] = sl; (*c)[l] = cl; } }
#else
static inline void vsincos(mixopt_vd x, mixopt_vd* s, mixopt_vd* c) { int l;
  mixopt_vl b = (mixopt_vl)x;
  for (l = 0; l < MIXOPT_LANES; ++l) {
    if (l && MIXOPT_SAME(b, l)) { (*s)[l] = (*s)[0]; (*c)[l] = (*c)[0]; continue; }
    (*s)[l] = sin(x[l]); (*c)[l] = cos(x[l]); } }
#endif
"""

# libm functions run lane by lane (exactly the scalar values)
_UNARY = ("sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "exp",
          "log", "log10", "floor", "ceil", "erf", "expm1", "log1p")
_BINARY = ("pow", "atan2", "fmod", "copysign", "hypot")
_LANE_FN = ("static inline mixopt_vd v{f}({params}) {{ mixopt_vd r; int l; {bits}"
            "r[0] = {f}({first}); "
            "for (l = 1; l < MIXOPT_LANES; ++l) r[l] = {same} ? r[0] : {f}({args}); return r; }}\n")

_HELPERS = {"sqrt": "vsqrt", "casadi_sq": "vsq", "casadi_fabs": "vfabs", "fabs": "vfabs", "casadi_fmax": "vfmax",
            "fmax": "vfmax", "casadi_fmin": "vfmin", "fmin": "vfmin", "casadi_sign": "vsign",
            # CasADi's own helpers for these call libm's under C99 (which every build here is)
            "casadi_log1p": "vlog1p", "casadi_expm1": "vexpm1",
            **{f: f"v{f}" for f in _UNARY + _BINARY}}

_NUM = r"-?(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?"
_OPD = rf"(?:a\d+|{_NUM})"
_LOAD = re.compile(r"(a\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;")
_STORE = re.compile(r"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=(a\d+);")
_CONST = re.compile(rf"(a\d+)=({_NUM});")
_COPY = re.compile(r"(a\d+)=([at]\d+);")
_ARITH = re.compile(rf"(a\d+)=\(({_OPD})([-+*/])({_OPD})\);")
_NEG = re.compile(r"(a\d+)=\(-(a\d+)\);")
_CMP = re.compile(rf"(a\d+)=\(({_OPD})(<=|<|==|!=)({_OPD})\);")
_NOT = re.compile(r"(a\d+)=\(!(a\d+)\);")
_IF0 = re.compile(r"(a\d+)=\((a\d+)\?(a\d+):0\);")
_CALL = re.compile(rf"(a\d+)=([a-z_0-9]+)\(({_OPD})(?:,({_OPD}))?\);")
_TRIG = re.compile(r"\s*(a\d+)=(sin|cos)\((a\d+)\);")


def prelude() -> str:
    """The lane count, vector types and helpers every lane body uses (once per C file)."""
    src = _PRELUDE
    for f in _UNARY:
        src += _LANE_FN.format(f=f, params="mixopt_vd x", args="x[l]", bits="mixopt_vl b = (mixopt_vl)x; ",
                               same="MIXOPT_SAME(b, l)", first="x[0]")
    for f in _BINARY:
        src += _LANE_FN.format(f=f, params="mixopt_vd x, mixopt_vd y", args="x[l], y[l]",
                               bits="mixopt_vl b = (mixopt_vl)x, c = (mixopt_vl)y; ",
                               same="(MIXOPT_SAME(b, l) && MIXOPT_SAME(c, l))", first="x[0], y[0]")
    return src


def _operand(tok: str) -> str:
    return tok if tok.startswith("a") else f"VB({tok})"


def _statement(s: str) -> str | None:
    """One statement of CasADi's body in lane form, or None if it is not one this module knows."""
    if m := _LOAD.fullmatch(s):
        return f"{m[1]}=*(const mixopt_vd*)(S{m[2]}+{m[3]}*MIXOPT_LANES);"
    if m := _STORE.fullmatch(s):
        return f"*(mixopt_vd*)(T{m[1]}+{m[2]}*MIXOPT_LANES)={m[3]};"
    if m := _CONST.fullmatch(s):
        return f"{m[1]}=VB({m[2]});"
    if _COPY.fullmatch(s) or _NEG.fullmatch(s):
        return s
    if m := _ARITH.fullmatch(s):
        # a literal stays a scalar operand: the vector extension broadcasts it exactly
        return s if m[2].startswith("a") or m[4].startswith("a") else f"{m[1]}=VB({m[2]}{m[3]}{m[4]});"
    if m := _CMP.fullmatch(s):
        return f"{m[1]}=vtruth((mixopt_vl)({_operand(m[2])}{m[3]}{_operand(m[4])}));"
    if m := _NOT.fullmatch(s):
        return f"{m[1]}=vtruth((mixopt_vl)({m[2]}==0));"
    if m := _IF0.fullmatch(s):
        return f"{m[1]}=vif0({m[2]},{m[3]});"
    if m := _CALL.fullmatch(s):
        helper = _HELPERS.get(m[2])
        binary = m[2] in _BINARY or helper in ("vfmax", "vfmin")
        if helper is None or binary != (m[4] is not None):
            return None
        args = [_operand(m[3])] + ([_operand(m[4])] if binary else [])
        return f"{m[1]}={helper}({','.join(args)});"
    return None


def _merge_sincos(body: list[str]) -> tuple[list[str], list[str]]:
    """``sin(x)`` and ``cos(x)`` of the same value of ``x`` as one ``vsincos`` (a line of its
    own, already in lane form) before the first of them. Returns the body and the temporaries it
    declares."""
    version: dict[str, int] = {}
    calls: dict[tuple[str, int], list[tuple[int, str, str]]] = {}
    for i, line in enumerate(body):
        if m := _TRIG.fullmatch(line):
            calls.setdefault((m[3], version.get(m[3], 0)), []).append((i, m[2], m[1]))
        if m := re.match(r"\s*(a\d+)=", line):
            version[m[1]] = version.get(m[1], 0) + 1
    out, temps = list(body), list[str]()
    before: dict[int, str] = {}
    for (x, _), uses in calls.items():
        if {kind for _, kind, _ in uses} != {"sin", "cos"}:
            continue
        s, c = f"t{len(temps)}", f"t{len(temps) + 1}"
        temps += [s, c]
        for i, kind, dst in uses:
            out[i] = f"{dst}={s if kind == 'sin' else c};"
        before[uses[0][0]] = f"vsincos({x},&{s},&{c});"
    return [line for i, stmt in enumerate(out) for line in ((before[i], stmt) if i in before else (stmt,))], temps


def _body(fn: ca.Function) -> list[str] | None:
    cg = ca.CodeGenerator(f"{fn.name()}_lanes.c", {"with_header": False})
    cg.add(fn)
    m = re.search(r"static int casadi_f0\(.*?\{\n(.*?)\n  return 0;\n\}", cg.dump(), re.S)
    return None if m is None else [line.strip() for line in m[1].splitlines() if line.strip()]


def _lane_body(fn: ca.Function) -> tuple[list[str], list[str]] | None:
    """``(declared locals, statements)`` of ``fn``'s body in lane form, or None (see :func:`batch_source`)."""
    if not fn.is_a("SXFunction") or fn.sz_iw() != 0:
        return None
    body = _body(fn)
    if body is None:
        return None
    decls = [s for s in body if s.startswith("casadi_real ")]
    merged, temps = _merge_sincos([s for s in body if not s.startswith("casadi_real ")])
    lines = []
    for s in merged:
        out = s if s.startswith("vsincos(") else _statement(s)
        if out is None:
            return None
        lines.append(out)
    return [d[len("casadi_real "):] for d in decls] + ([", ".join(temps) + ";"] if temps else []), lines


_VAR = re.compile(r"\b[at]\d+\b")
_DEF = re.compile(r"([at]\d+)=(?!=)")


def _ref(name: str, local: frozenset[str], slot: dict[str, int]) -> str:
    return name if name in local else f"v[{slot[name]}]"


def _split(lines: list[str], part: int, slot: dict[str, int]) -> list[tuple[list[str], list[str]]]:
    """``lines`` cut into parts of ``part`` statements: ``(locals, statements)`` per part.

    A value (one assignment of a local) that is used only in the part that computes it stays a
    local of that part; one used in a later part is also stored to ``v[slot]`` of the work
    array ``v``, and read from there. CasADi's names are already allocated so that two values
    alive at once never share one, so the slot of a local's name is free for its value."""
    where: list[int] = []  # per statement: the part
    version: dict[str, int] = {}
    uses: list[list[tuple[str, int]]] = []
    defs: list[list[tuple[str, int]]] = []
    crossing: set[tuple[str, int]] = set()
    born: dict[tuple[str, int], int] = {}
    for i, line in enumerate(lines):
        p = i // part
        if line.startswith("vsincos("):
            x, *outs = _VAR.findall(line)
            used, defined = [x], outs
        elif m := _DEF.match(line):
            used, defined = _VAR.findall(line[m.end():]), [m[1]]
        else:  # a store to an output
            used, defined = _VAR.findall(line), []
        u = [(v, version.get(v, 0)) for v in used]
        for key in u:
            if born.get(key, p) != p:
                crossing.add(key)
        for v in defined:
            version[v] = version.get(v, 0) + 1
            born[(v, version[v])] = p
        d = [(v, version[v]) for v in defined]
        where.append(p)
        uses.append(u)
        defs.append(d)
    parts: list[tuple[list[str], list[str]]] = []
    for i, line in enumerate(lines):
        p = where[i]
        if p == len(parts):
            parts.append(([], []))
        names, body = parts[p]
        local = {v for v, ver in uses[i] if born[(v, ver)] == p}
        m = None if line.startswith("vsincos(") else _DEF.match(line)
        head, rest = ("", line) if m is None else (line[:m.end()], line[m.end():])
        if line.startswith("vsincos("):  # its outputs are locals of this part (written through &tN)
            x = uses[i][0][0]
            rest = line.replace(f"({x},", f"({x if x in local else f'v[{slot[x]}]'},", 1)
        else:
            here = frozenset(local)
            rest = _VAR.sub(lambda v: _ref(v[0], here, slot), rest)  # noqa: B023 - used at once, in this pass
        body.append(head + rest)
        for v, ver in defs[i]:
            if v not in names:
                names.append(v)
            if (v, ver) in crossing:
                body.append(f"v[{slot[v]}]={v};")
    return parts


def _entry(fn: ca.Function, call: str, extra_work: int) -> list[str]:
    """The exported ``<name>_batch`` and ``<name>_batch_work`` around the lane body's call ``call``."""
    name, n_in, n_out = fn.name(), fn.n_in(), fn.n_out()
    in_sizes = [fn.sparsity_in(i).numel() for i in range(n_in)]
    out_sizes = [fn.sparsity_out(i).numel() for i in range(n_out)]
    offsets, total = [], 0
    for size in in_sizes + out_sizes:
        offsets.append(total)
        total += max(size, 1) * MAX_WIDTH
    W = "MIXOPT_LANES"
    c = [f"CASADI_SYMBOL_EXPORT int {name}_batch(const casadi_real** arg0, const casadi_int* astride,",
         "    casadi_real** res0, const casadi_int* rstride, casadi_int N, casadi_int* iw, casadi_real* w) {",
         "  double* buf = (double*)(((unsigned long long)w + 63ULL) & ~63ULL);  /* aligned for any lane count */",
         "  casadi_int k0, l, j, n, kk;",
         "  (void)iw;"]
    for i, size in enumerate(in_sizes):
        c.append(f"  double* S{i} = buf + {offsets[i]};")
        c.append(f"  if (astride[{i}] == 0) for (j = 0; j < {size}; ++j) for (l = 0; l < {W}; ++l) "
                 f"S{i}[j*{W}+l] = arg0[{i}][j];")
    for i in range(n_out):
        c.append(f"  double* T{i} = buf + {offsets[n_in + i]};")
    if extra_work:
        c.append(f"  mixopt_vd* v = (mixopt_vd*)(buf + {total});")
    c.append(f"  for (k0 = 0; k0 < N; k0 += {W}) {{")
    c.append(f"    n = N - k0 < {W} ? N - k0 : {W};")
    for i, size in enumerate(in_sizes):
        c.append(f"    if (astride[{i}]) for (l = 0; l < {W}; ++l) {{ kk = (k0 + (l < n ? l : 0)) * astride[{i}]; "
                 f"for (j = 0; j < {size}; ++j) S{i}[j*{W}+l] = arg0[{i}][kk+j]; }}")
    c.append(f"    {call}")
    for i, size in enumerate(out_sizes):
        c.append(f"    for (l = 0; l < n; ++l) {{ kk = (k0 + l) * rstride[{i}]; "
                 f"for (j = 0; j < {size}; ++j) res0[{i}][kk+j] = T{i}[j*{W}+l]; }}")
    c += ["  }", "  return 0;", "}",
          f"CASADI_SYMBOL_EXPORT casadi_int {name}_batch_work(casadi_int which) {{",
          f"  return which == 0 ? 0 : {total + extra_work * MAX_WIDTH + MAX_WIDTH};", "}"]
    return c


def _signature(fn: ca.Function) -> tuple[str, str]:
    ins, outs = [f"S{i}" for i in range(fn.n_in())], [f"T{i}" for i in range(fn.n_out())]
    sig = ", ".join([f"const double* restrict {a}" for a in ins] + [f"double* restrict {a}" for a in outs])
    return sig, ", ".join(ins + outs)


def batch_source(fn: ca.Function) -> str | None:
    """C of ``<name>_batch`` as a lane loop, and of ``<name>_batch_work`` (the doubles of work
    it needs); None if ``fn`` is not an SX function, or its body has a statement this module
    does not know (the caller then keeps the scalar loop). Needs :func:`prelude` earlier in the
    file."""
    lane = _lane_body(fn)
    if lane is None:
        return None
    vars_, lines = lane
    sig, args = _signature(fn)
    c = [f"static void {fn.name()}_lanes({sig}) {{", *[f"  mixopt_vd {v}" for v in vars_], *[f"  {s}" for s in lines],
         "}", *_entry(fn, f"{fn.name()}_lanes({args});", 0)]
    return "\n".join(c) + "\n"


def split_source(fn: ca.Function, part: int | None = None) -> tuple[str, list[str]] | None:
    """:func:`batch_source` with the lane body cut into functions of ``part`` statements
    (default :data:`PART_STATEMENTS`), for a body too large for the compiler in one function
    (see the module docstring): ``(entry C, units)``. The entry C goes with :func:`prelude`
    in the library's main file; each unit is a file of its own (with its own prelude) of
    :data:`UNIT_PARTS` parts, compiled separately and linked in."""
    lane = _lane_body(fn)
    if lane is None:
        return None
    part = PART_STATEMENTS if part is None else int(part)
    _, lines = lane
    names = sorted({v for line in lines for v in _VAR.findall(line)}, key=lambda v: (v[0], int(v[1:])))
    slot = {v: k for k, v in enumerate(names)}
    parts = _split(lines, part, slot)
    sig, args = _signature(fn)
    psig = f"{sig}, mixopt_vd* restrict v"
    pname = [f"{fn.name()}_lanes_{k}" for k in range(len(parts))]
    hidden = '__attribute__((visibility("hidden"))) void '
    units = []
    for u in range(0, len(parts), UNIT_PARTS):
        src = ["#define _GNU_SOURCE", "#include <math.h>", prelude()]
        for k in range(u, min(u + UNIT_PARTS, len(parts))):
            locals_, body = parts[k]
            src += [f"{hidden}{pname[k]}({psig}) {{"]
            src += [f"  mixopt_vd {', '.join(locals_[j:j + 50])};" for j in range(0, len(locals_), 50)]
            src += [f"  {s}" for s in body] + ["}"]
        units.append("\n".join(src) + "\n")
    c = [*[f"{hidden}{p}({psig});" for p in pname],
         f"static void {fn.name()}_lanes({psig}) {{", *[f"  {p}({args}, v);" for p in pname], "}",
         *_entry(fn, f"{fn.name()}_lanes({args}, v);", len(slot))]
    return "\n".join(c) + "\n", units


def applies(flags: Sequence[str], cpu: str) -> bool:
    """Whether a build with ``flags`` on the CPU ``cpu`` (:func:`mixopt.model.compiled.cpu_features`)
    gets lane loops: a native build (``-march=native``) on a CPU with AVX (4 or 8 lanes). A
    portable build keeps the scalar loop: at SSE2's 2 lanes, gcc took over 3 minutes and 7 GB
    on the evaluation graph (against 39 s with AVX-512), for at most 2 lanes' gain."""
    return "-march=native" in flags and "avx" in cpu.split("|")[-1].split()


def build_flags(flags: Sequence[str], lane_functions: Sequence[ca.Function]) -> tuple[str, ...]:
    """The compiler flags of a library whose lane loops are those of ``lane_functions``:
    ``flags`` with its ``-O`` level replaced by :data:`LARGE_OPT` if one of them has more than
    :data:`LARGE_INSTRUCTIONS` instructions (see the module docstring), else ``flags``."""
    if not any(f.n_instructions() > LARGE_INSTRUCTIONS for f in lane_functions):
        return tuple(flags)
    rest = tuple(f for f in flags if not f.startswith("-O"))
    return (LARGE_OPT, *rest)
