"""CasADi SX Functions of the solver, generated to float C.

``cmqp_iter``: one ADMM iteration (``catchme.codegen.admm``) with the scaled constant
matrices folded in as literals (structural zeros vanish). ``cmqp_viol``: the
worst constraint violation of a scaled x in the units of the original rows.
``cmqp_pack``: the problem's ``p -> (q, l, u)``. The generated file is then
patched for float targets (see ``_patch``).
"""
from __future__ import annotations

import re
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.sparse as sp

from catchme.codegen import safety
from catchme.codegen.admm import Admm

GEN_NAME = "cmqp_gen"


def sparse_dm(M: np.ndarray, rel: float = 1e-9) -> ca.DM:
    """A CasADi DM of the entries of ``M`` above ``rel * max|M|``.

    Smaller ones are below float32 resolution in every product (and below
    float's range, for the KKT inverse's round-off entries).
    """
    M = np.where(np.abs(M) > rel * np.abs(M).max(), M, 0.0)
    S = sp.csc_matrix(M)
    S.eliminate_zeros()
    spy = ca.Sparsity(S.shape[0], S.shape[1], S.indptr.tolist(), S.indices.tolist())
    return ca.DM(spy, S.data.tolist())


def column_factors(sub: np.ndarray, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray] | None:
    """``sub = L R`` with each column of ``sub`` a multiple of one column of
    ``L``, so R has one nonzero per column (None when no column repeats a
    direction). L's columns: each direction's column of largest norm, scaled
    to a largest entry of 1; R: each column's multiple of it. Exact up to
    rounding (columns within ``tol`` relative of parallel share a direction)."""
    k, s = sub.shape
    dirs, coef, which = [], np.zeros(s), np.zeros(s, int)
    for c in np.argsort(-np.linalg.norm(sub, axis=0), kind="stable"):
        v = sub[:, c]
        for g, d in enumerate(dirs):
            a = float(d @ v)  # d has unit norm
            if np.abs(v - a * d).max() <= tol * np.abs(v).max():
                which[c], coef[c] = g, a
                break
        else:
            which[c], coef[c] = len(dirs), float(np.linalg.norm(v))
            dirs.append(v / coef[c])
    if len(dirs) == s:
        return None
    L = np.stack(dirs, axis=1)
    top = L[np.abs(L).argmax(axis=0), np.arange(L.shape[1])]
    L = L / top
    R = np.zeros((len(dirs), s))
    R[which, np.arange(s)] = coef * top[which]
    return L, R


def factor_rows(M: np.ndarray, rel: float = 1e-9) -> tuple[list, np.ndarray]:
    """Low-rank groups of the rows of ``M`` and the rest.

    Rows with the same nonzero columns form a group (k rows, s columns); it
    is ``L R`` when that costs fewer multiply-adds than the group itself:
    with columns along few directions (``column_factors``: the obstacle rows
    of a step are 16 directions of one predicted position, the x commands'
    columns all along the cosines, the y commands' along the sines, the
    slack's; the budget rows 8 sign patterns of 3 terms; a view step's two
    rows share the yaw and differ in the slack's sign), R has one nonzero
    per column: ``g k + s`` for g directions; else by SVD (rank r: ``r (k +
    s)``; its entries below ``rel`` of the largest dropped, the round-off of
    structural zeros). Returns ``[(rows, cols, L, R), ...]`` and the
    remaining rows of M (the factored ones zeroed). Products through it cost
    about a third of the multiply-adds.
    """
    M = np.where(np.abs(M) > rel * np.abs(M).max(), M, 0.0)
    groups: dict = {}
    for i, r in enumerate(M):
        groups.setdefault(tuple(np.flatnonzero(r)), []).append(i)
    out, rest = [], M.copy()
    for cols, rows in groups.items():
        if len(rows) < 2 or not cols:
            continue
        sub = M[np.ix_(rows, cols)]
        k, n = sub.shape
        best, cost = None, k * n
        cf = column_factors(sub)
        if cf is not None and cf[0].size + n < cost:
            best, cost = cf, cf[0].size + n
        U, sv, Vt = np.linalg.svd(sub, full_matrices=False)
        r = int((sv > 1e-9 * sv[0]).sum())
        if r * n + k * r < cost:
            L, R = U[:, :r] * sv[:r], Vt[:r]
            L, R = (np.where(np.abs(F) > rel * np.abs(F).max(), F, 0.0) for F in (L, R))
            best = L, R
        if best is not None:
            out.append((list(rows), list(cols), *best))
            rest[rows] = 0.0
    return out, rest


def matvec(M: np.ndarray, v, transpose: bool = False):
    """``M v`` (or ``M' v``) as SX through the factored row groups of M."""
    groups, rest = factor_rows(M)
    out = ca.mtimes(sparse_dm(rest.T if transpose else rest), v)
    for rows, cols, L, R in groups:
        if transpose:  # M' v += R' (L' v[rows]) on cols
            w = ca.mtimes(sparse_dm(R.T), ca.mtimes(sparse_dm(L.T), v[rows]))
            for j, c in enumerate(cols):
                out[c] += w[j]
        else:
            w = ca.mtimes(sparse_dm(L), ca.mtimes(sparse_dm(R), v[cols]))
            for j, r in enumerate(rows):
                out[r] += w[j]
    return out


KKT_ROWS = 32   # rows of K^-1 per generated function (see ``iteration``): all of them, one call
UPD_ROWS = 10  # at most this many rows of As per update function, whole row groups


def row_chunks(M: np.ndarray, size: int = UPD_ROWS) -> list:
    """Contiguous row ranges ``[(r0, r1), ...]`` of at most ``size`` rows
    that split no row group of ``factor_rows`` (a group larger than ``size``
    gets its own range; groups not contiguous are not split either)."""
    spans = [(min(r), max(r) + 1) for r, *_ in factor_rows(M)[0]]
    out, r0, m = [], 0, M.shape[0]
    while r0 < m:
        r1 = min(r0 + size, m)
        for a, b in spans:
            if a < r1 < b:
                r1 = a if a > r0 else b
        out.append((r0, r1))
        r0 = r1
    return out


def clamp(v, lo, hi, lo_inf=None, hi_inf=None):
    """``min(max(v, lo), hi)`` per entry, without the side ``lo_inf`` /
    ``hi_inf`` (boolean masks, or None) says is always infinite: the C's
    sanitised bound there is always -+CMQP_INF, and a finite v is within it."""
    out = []
    for i in range(v.shape[0]):
        e = v[i] if lo_inf is not None and lo_inf[i] else ca.fmax(v[i], lo[i])
        out.append(e if hi_inf is not None and hi_inf[i] else ca.fmin(e, hi[i]))
    return ca.vertcat(*out)


def infinite_sides(ranges: dict) -> tuple[np.ndarray, np.ndarray]:
    """Rows whose lower (upper) bound is -inf (+inf) over the whole parameter
    box, from ``safety.input_ranges``: the C's sanitising makes them
    -CMQP_INF (+CMQP_INF) whatever the input (the range is that one value)."""
    return np.asarray(ranges["l_hi"]) <= -safety.INF_THRESH, np.asarray(ranges["u_lo"]) >= safety.INF_THRESH


def iteration(adm: Admm, inf_sides=None) -> list:
    """One ADMM iteration as SX stages, scaled variables, the dual scaled
    per row (w = y / rho) and alpha folded into the constants.

    ``cmqp_iter_rhs: (x, z, w, qs) -> sigma x - qs + (R As)'(z - w)``,
    ``cmqp_iter_kkt<k>: rhs -> rows of alpha K^-1 rhs`` (``KKT_ROWS`` at a
    time: the relaxed xt, alpha xt),
    ``cmqp_iter_x: (alpha xt, x) -> alpha xt + (1 - alpha) x`` and
    ``cmqp_iter_upd<k>: (alpha xt, z, w, ls, us) -> (z+, w+)`` on a range of
    rows (``row_chunks``): ``zr = As (alpha xt) + (1 - alpha) z``, ``z+ =
    clamp(zr + w)``, ``w+ = w + zr - z+``. The iterates of ``admm.Admm.run``
    (``y = R w``) up to rounding, with fewer products: R and alpha are in the literals of R As,
    alpha K^-1 and As. ``cmqp_iter`` (``iter_c``) calls them in turn with rhs
    and alpha xt in the work array. One straight-line function of everything keeps
    the shared inputs and constants live across all of it: a 1.2 KB spill
    frame at -Os. Blocks re-read their inputs; their frames are small and do
    not nest. ``inf_sides``: (lower, upper) masks of the rows' bounds that are
    always infinite (``infinite_sides``): the z-update skips their clamp.
    """
    m, n = adm.As.shape
    lo_inf, hi_inf = inf_sides if inf_sides is not None else (np.zeros(m, bool), np.zeros(m, bool))
    x, qs, rhs_in, xt = (ca.SX.sym(s, n) for s in ("x", "qs", "rhs", "xt"))
    z, w = ca.SX.sym("z", m), ca.SX.sym("w", m)
    rho = np.broadcast_to(np.asarray(adm.rho, dtype=float), (m,))
    al = adm.alpha
    rhs = adm.sigma * x - qs + matvec(rho[:, None] * adm.As, z - w, transpose=True)
    Kinv = sparse_dm(al * adm.Kinv)
    funcs = [ca.Function("cmqp_iter_rhs", [x, z, w, qs], [rhs])]
    funcs += [ca.Function(f"cmqp_iter_kkt{k}", [rhs_in], [ca.mtimes(Kinv[i:min(i + KKT_ROWS, n), :], rhs_in)])
              for k, i in enumerate(range(0, n, KKT_ROWS))]
    funcs.append(ca.Function("cmqp_iter_x", [xt, x], [xt + (1 - al) * x]))
    for k, (r0, r1) in enumerate(row_chunks(adm.As)):
        zk, wk, lk, uk = (ca.SX.sym(s, r1 - r0) for s in ("z", "w", "ls", "us"))
        zr = matvec(adm.As[r0:r1], xt) + (1 - al) * zk
        zn = clamp(zr + wk, lk, uk, lo_inf[r0:r1], hi_inf[r0:r1])
        funcs.append(ca.Function(f"cmqp_iter_upd{k}", [xt, zk, wk, lk, uk], [zn, wk + (zr - zn)]))
    return funcs


def iter_c(adm: Admm) -> str:
    """``cmqp_iter(arg = {x, z, w, qs, ls, us}, res = {x+, z+, w+}, iw, w)``:
    the stages of ``iteration`` in turn; ``w`` holds rhs and alpha xt (2 n floats),
    then the stages' own work."""
    n = adm.As.shape[1]
    wk = f"iw, w + {2 * n}, mem)) return 1;\n"
    kkt = "".join(f"  r[0] = w + {n + i};\n  if (cmqp_iter_kkt{k}(a, r, {wk}"
                  for k, i in enumerate(range(0, n, KKT_ROWS)))
    upd = "".join(f"  a[1] = arg[1] + {r0}; a[2] = arg[2] + {r0}; a[3] = arg[4] + {r0}; a[4] = arg[5] + {r0};\n"
                  f"  r[0] = res[1] + {r0}; r[1] = res[2] + {r0};\n  if (cmqp_iter_upd{k}(a, r, {wk}"
                  for k, (r0, _) in enumerate(row_chunks(adm.As)))
    return f"""
/* One ADMM iteration (catchme codegen): the stages in turn. */
int cmqp_iter(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real *a[5];
  casadi_real *r[2];
  a[0] = arg[0]; a[1] = arg[1]; a[2] = arg[2]; a[3] = arg[3]; r[0] = w;
  if (cmqp_iter_rhs(a, r, {wk}  a[0] = w;
{kkt}  a[0] = w + {n}; a[1] = arg[0]; r[0] = res[0];
  if (cmqp_iter_x(a, r, {wk}{upd}  return 0;
}}
"""


ITER_H = "int cmqp_iter(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);\n"


def violation(adm: Admm, inf_sides=None) -> ca.Function:
    """``cmqp_viol: (xs, ls, us) -> max_i max(l_i - a_i'x, a_i'x - u_i, 0)``
    (a side ``inf_sides`` says is always infinite left out)."""
    m, n = adm.As.shape
    lo_inf, hi_inf = inf_sides if inf_sides is not None else (np.zeros(m, bool), np.zeros(m, bool))
    xs, ls, us = ca.SX.sym("xs", n), ca.SX.sym("ls", m), ca.SX.sym("us", m)
    ax = matvec(adm.As, xs)
    e_inv = ca.DM(1 / adm.E)
    sides = []
    for i in range(m):
        d = [t for t, inf in ((ls[i] - ax[i], lo_inf[i]), (ax[i] - us[i], hi_inf[i])) if not inf]
        sides.append(ca.fmax(ca.fmax(d[0], d[1]), 0) if len(d) == 2 else ca.fmax(d[0], 0) if d else ca.SX(0))
    v = ca.vertcat(*sides) * e_inv
    out = v[0]
    for i in range(1, m):
        out = ca.fmax(out, v[i])
    return ca.Function("cmqp_viol", [xs, ls, us], [out], ["xs", "ls", "us"], ["viol"])


def _patch(src: str) -> str:
    """Make CasADi's C float-only and lean.

    ``fmax``/``fmin`` are double functions (software double on the M4F): use
    compare-and-select. Inputs and outputs are never NULL here, so the
    per-element NULL tests go. CasADi's unused-argument and sparsity helpers
    would fail ``-Werror``; mark them. Floating literals get an ``f``
    (``2.*a55`` would be double arithmetic under the firmware's flags) and the
    file includes its own header (prototypes for ``-Wmissing-prototypes``).
    """
    src = src.replace("return fmax(x, y);", "return x>y ? x : y;")
    src = src.replace("return fmin(x, y);", "return x<y ? x : y;")
    src = re.sub(r"arg\[(\d+)\]\? (arg\[\d+\]\[\d+\]) : 0", r"\2", src)
    src = re.sub(r"if \(res\[(\d+)\]!=0\) ", "", src)
    src = '#pragma GCC diagnostic ignored "-Wunused-parameter"\n' + src
    src = src.replace("casadi_real casadi_fmax(", "static casadi_real casadi_fmax(")
    src = src.replace("casadi_real casadi_fmin(", "static casadi_real casadi_fmin(")
    src = _FLOAT_LITERAL.sub(r"\1f", src)
    src = _FUNC.sub(lambda m: m.group(1) + _hoist(m.group(2)), src)
    # its own header first: the prototypes -Wmissing-prototypes (the firmware's W=1) asks for
    return src.replace("#include <math.h>", f'#include <math.h>\n#include "{GEN_NAME}.h"', 1)


# A floating literal (digits with a point and/or an exponent) not part of a
# name, a longer number or a version string: suffixed ``f``, so the C needs no
# -fsingle-precision-constant (the firmware does not use it).
_FLOAT_LITERAL = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][-+]?\d+)?|\d+[eE][-+]?\d+)(?![\w.])")


_FUNC = re.compile(r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, [^)]*\) \{\n)(.*?\n)(?=\})",
                   re.S)


def _hoist(body: str) -> str:
    """Read each ``arg[i]``/``res[i]`` pointer once, into a local.

    Under the firmware's -fno-strict-aliasing every float store may change
    the pointer arrays, so ``arg[1][32]`` reloads ``arg[1]`` after each store
    (about 6 % more instructions and more flash); locals whose address is never
    taken cannot be changed by a store.
    """
    decl = []
    for kind, const in (("arg", "const "), ("res", "")):
        for i in sorted({int(k) for k in re.findall(rf"\b{kind}\[(\d+)\]\[", body)}):
            decl.append(f"  {const}casadi_real *{kind}_{i} = {kind}[{i}];\n")
        body = re.sub(rf"\b{kind}\[(\d+)\]\[", rf"{kind}_\1[", body)
    return "".join(decl) + body


def work_sizes(header: str) -> dict:
    """The work sizes the generated C really uses, from its header's
    ``<fn>_SZ_ARG/RES/IW/W`` macros (max over the functions).

    Not ``Function.sz_w()``: SX code generation keeps the work in locals, so
    the generated functions use no ``w`` (the MPC's: 0 instead of 549 floats,
    2.2 KB of dead static RAM).
    """
    out = {}
    for key in ("ARG", "RES", "IW", "W"):
        vals = [int(v) for v in re.findall(rf"#define \w+_SZ_{key} (\d+)", header)]
        if not vals:
            raise ValueError(f"no _SZ_{key} macros in the generated header")
        out[f"sz_{key.lower()}"] = max(vals)
    return out


def generate(adm: Admm, pack: ca.Function, folder: Path, inf_sides=None) -> dict:
    """Write ``cmqp_gen.c``/``.h`` into ``folder``; return the work sizes
    the C really uses (``cmqp_iter`` plus the generated functions').
    ``inf_sides``: as ``iteration`` takes it."""
    pack = pack.expand() if not pack.is_a("SXFunction") else pack
    pack = ca.Function("cmqp_pack", [pack.sx_in(0)], pack.call([pack.sx_in(0)]), ["p"], ["q", "l", "u"])
    funcs = [*iteration(adm, inf_sides), violation(adm, inf_sides), pack]
    cg = ca.CodeGenerator(GEN_NAME, {"casadi_real": "float", "casadi_int": "int", "with_header": True})
    for f in funcs:
        cg.add(f)
    cwd = Path.cwd()
    folder.mkdir(parents=True, exist_ok=True)
    try:  # CodeGenerator writes into the working directory
        import os
        os.chdir(folder)
        cg.generate()
    finally:
        os.chdir(cwd)
    c, h = folder / f"{GEN_NAME}.c", folder / f"{GEN_NAME}.h"
    n = adm.As.shape[1]
    end = "#ifdef __cplusplus\n} /* extern \"C\" */\n#endif"
    src = _patch(c.read_text())
    c.write_text(src.replace(end, iter_c(adm) + "\n" + end) if end in src else _fail(c))
    hdr = h.read_text()
    sizes = work_sizes(hdr)
    h.write_text(hdr.replace(end, ITER_H + end) if end in hdr else _fail(h))
    sizes["sz_w"] += 2 * n
    sizes["sz_arg"], sizes["sz_res"] = max(sizes["sz_arg"], 6), max(sizes["sz_res"], 3)  # cmqp_iter's
    return sizes


def _fail(path: Path):
    raise RuntimeError(f"{path}: CasADi's generated C changed shape (no extern \"C\" end); "
                       "update codegen/sxgen.py for this CasADi version")
