"""Split CasADi's generated straight-line C into pieces a C compiler digests quickly.

CasADi generates an SX function as one C function: its operations become a few million
statements ``a012345=(a000017*a000042);`` on local variables. gcc's time and memory grow
faster than linearly with the size of a function and of a translation unit: on the IPOPT
solver's functions for the mixing arm (about 7 million statements), unsplit at ``-O0`` the OOM
killer stopped gcc 12 at 22.6 GB, and cut into functions of 20,000 statements but still one
translation unit, at ``-O1`` it had reached 14.5 GB after 3.5 min when it was stopped.

:func:`split` rewrites every large function into a short driver that calls a sequence of
*parts*, each holding :data:`PART_STATEMENTS` consecutive statements, with the local variables
``aN`` turned into the elements ``v[N]`` of one work array the driver allocates. The parts go
into separate translation units of about :data:`UNIT_STATEMENTS` statements, which can be
compiled in parallel and in bounded memory. Every statement keeps its operands and its order,
so the arithmetic is unchanged: without ``-march=native`` (which lets the compiler fuse
``a*b + c``) the split code computes the same bits as the unsplit code and as CasADi's
virtual machine.

The rewrite relies on the form of CasADi's SX code (checked, not assumed): a function whose
body is declarations ``casadi_real a...;``, then statements, then ``return 0;``. A function of
another form is left as it is.
"""

from __future__ import annotations

import re

__all__ = ["PART_STATEMENTS", "UNIT_STATEMENTS", "split"]

#: statements per part (one C function of the split code)
PART_STATEMENTS = 2000
#: statements per translation unit (about 9 s of gcc at -O0 on this machine)
UNIT_STATEMENTS = 200_000

_HEAD = re.compile(r"^static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                   r"casadi_real\* w, int mem\) \{$")
_VAR = re.compile(r"\ba(\d+)\b")
_HELPER = re.compile(r"^casadi_real (casadi_\w+)\(")
_DECL = "  casadi_real a"


def _helpers(lines: list[str]) -> list[str]:
    """CasADi's scalar helpers (``casadi_sq``, ``casadi_fmax``...) as ``static inline`` copies."""
    out, i = [], 0
    while i < len(lines):
        if _HELPER.match(lines[i]):
            j = i
            while lines[j] != "}" and not lines[j].rstrip().endswith(";}"):
                j += 1
            out.append("static inline " + "\n".join(lines[i:j + 1]))
            i = j + 1
        else:
            i += 1
    return out


def _to_array(stmt: str) -> str:
    return _VAR.sub(lambda m: f"v[{int(m.group(1))}]", stmt)


def split(src: str, prefix: str, *, part: int | None = None, unit: int | None = None) -> tuple[str, list[str]]:
    """``(main, units)``: ``src`` with its large functions replaced by drivers, and the units
    that define their parts (``prefix`` names the parts' symbols, hidden from other libraries).

    A function of at most ``part`` statements is kept as CasADi wrote it. The units carry their
    own copies of the helpers, so each compiles on its own; link ``main`` and every unit
    together. ``part`` and ``unit`` default to :data:`PART_STATEMENTS` and :data:`UNIT_STATEMENTS`.
    """
    part = PART_STATEMENTS if part is None else int(part)
    unit = UNIT_STATEMENTS if unit is None else int(unit)
    lines = src.split("\n")
    first = next((k for k, line in enumerate(lines) if _HEAD.match(line)), len(lines))
    head = ["#include <math.h>", "#define casadi_real double", "#define casadi_int long long int",
            *_helpers(lines[:first])]
    main: list[str] = []
    protos: list[str] = []
    units: list[str] = []
    cur: list[str] = []
    cur_n = 0
    i, n = 0, len(lines)
    while i < n:
        m = _HEAD.match(lines[i])
        if not m:
            main.append(lines[i])
            i += 1
            continue
        j = lines.index("}", i + 1)
        body = lines[i + 1:j]
        decls = [s for s in body if s.startswith(_DECL)]
        stmts = [s for s in body if not s.startswith(_DECL)]
        if len(stmts) <= part + 1 or stmts[-1].strip() != "return 0;" or any("return" in s for s in stmts[:-1]):
            main.extend(lines[i:j + 1])
            i = j + 1
            continue
        stmts = stmts[:-1]
        n_var = 1 + max(int(v) for s in decls for v in _VAR.findall(s))
        calls = []
        for k in range(0, len(stmts), part):
            name = f"{prefix}_{m.group(1)}_{k // part}"
            sig = f"void {name}(const casadi_real** arg, casadi_real** res, casadi_real* restrict v)"
            protos.append(sig + ";")
            calls.append(f"  {name}(arg, res, v);")
            chunk = stmts[k:k + part]
            cur += ['__attribute__((visibility("hidden"))) ' + sig + " {", *map(_to_array, chunk), "}"]
            cur_n += len(chunk)
            if cur_n >= unit:
                units.append("\n".join(head + cur))
                cur, cur_n = [], 0
        main += [lines[i], f"  casadi_real* v = (casadi_real*) malloc({n_var} * sizeof(casadi_real));",
                 "  if (!v) return 1;", *calls, "  free(v);", "  return 0;", "}"]
        i = j + 1
    if cur:
        units.append("\n".join(head + cur))
    at = next((k for k, line in enumerate(main) if _HEAD.match(line)), len(main))
    return "\n".join(["#include <stdlib.h>", *main[:at], *protos, *main[at:]]), units
