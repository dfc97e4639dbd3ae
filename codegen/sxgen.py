"""CasADi SX Functions of the solver, generated to float C.

``cmqp_iter``: one ADMM iteration (``codegen.admm``) with the scaled constant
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

from codegen.admm import Admm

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


def factor_rows(M: np.ndarray, rel: float = 1e-9) -> tuple[list, np.ndarray]:
    """Low-rank groups of the rows of ``M`` and the rest.

    Rows with the same nonzero columns form a group; a group of rank r (k rows,
    s columns) is ``L R`` (SVD, L k x r, R r x s) when ``r s + k r < k s``:
    the obstacle rows of a step are 16 directions of one predicted position
    (rank 3 with the slack), the budget rows 8 sign patterns of 3 terms.
    Returns ``[(rows, cols, L, R), ...]`` and the remaining rows of M (the
    factored ones zeroed). Products through it cost about half the multiply-adds.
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
        U, sv, Vt = np.linalg.svd(sub, full_matrices=False)
        r = int((sv > 1e-9 * sv[0]).sum())
        k, n = sub.shape
        if r * n + k * r < k * n:
            L, R = U[:, :r] * sv[:r], Vt[:r]
            out.append((list(rows), list(cols), L, R))
            rest[rows] = 0.0
    return out, rest


def matvec(M: np.ndarray, v, transpose: bool = False):
    """``M v`` (or ``M' v``) as SX through the factored row groups of M."""
    groups, rest = factor_rows(M)
    out = ca.mtimes(sparse_dm(rest.T if transpose else rest), v)
    for rows, cols, L, R in groups:
        if transpose:  # M' v += R' (L' v[rows]) on cols
            w = ca.mtimes(ca.DM(R.T), ca.mtimes(ca.DM(L.T), v[rows]))
            for j, c in enumerate(cols):
                out[c] += w[j]
        else:
            w = ca.mtimes(ca.DM(L), ca.mtimes(ca.DM(R), v[cols]))
            for j, r in enumerate(rows):
                out[r] += w[j]
    return out


def iteration(adm: Admm) -> ca.Function:
    """``cmqp_iter: (x, z, y, qs, ls, us) -> (x, z, y)``, scaled variables."""
    m, n = adm.As.shape
    x, qs = ca.SX.sym("x", n), ca.SX.sym("qs", n)
    z, y, ls, us = (ca.SX.sym(s, m) for s in ("z", "y", "ls", "us"))
    Kinv = sparse_dm(adm.Kinv)
    rho = float(adm.rho[0]) if adm.rho_scalar else ca.DM(adm.rho)
    rinv = 1 / rho if adm.rho_scalar else ca.DM(1 / adm.rho)
    al = adm.alpha
    rhs = adm.sigma * x - qs + matvec(adm.As, rho * z - y, transpose=True)
    xt = ca.mtimes(Kinv, rhs)
    zt = matvec(adm.As, xt)
    xn = al * xt + (1 - al) * x
    zr = al * zt + (1 - al) * z
    zn = ca.fmin(ca.fmax(zr + y * rinv, ls), us)
    yn = y + rho * (zr - zn)
    return ca.Function("cmqp_iter", [x, z, y, qs, ls, us], [xn, zn, yn],
                       ["x", "z", "y", "qs", "ls", "us"], ["xn", "zn", "yn"])


def violation(adm: Admm) -> ca.Function:
    """``cmqp_viol: (xs, ls, us) -> max_i max(l_i - a_i'x, a_i'x - u_i, 0)``."""
    m, n = adm.As.shape
    xs, ls, us = ca.SX.sym("xs", n), ca.SX.sym("ls", m), ca.SX.sym("us", m)
    ax = ca.mtimes(sparse_dm(adm.As), xs)
    e_inv = ca.DM(1 / adm.E)
    v = ca.fmax(ca.fmax(ls - ax, ax - us), 0) * e_inv
    out = v[0]
    for i in range(1, m):
        out = ca.fmax(out, v[i])
    return ca.Function("cmqp_viol", [xs, ls, us], [out], ["xs", "ls", "us"], ["viol"])


def _patch(src: str) -> str:
    """Make CasADi's C float-only and lean.

    ``fmax``/``fmin`` are double functions (software double on the M4F): use
    compare-and-select. Inputs and outputs are never NULL here, so the
    per-element NULL tests go. CasADi's unused-argument and sparsity helpers
    would fail ``-Werror``; mark them.
    """
    src = src.replace("return fmax(x, y);", "return x>y ? x : y;")
    src = src.replace("return fmin(x, y);", "return x<y ? x : y;")
    src = re.sub(r"arg\[(\d+)\]\? (arg\[\d+\]\[\d+\]) : 0", r"\2", src)
    src = re.sub(r"if \(res\[(\d+)\]!=0\) ", "", src)
    src = '#pragma GCC diagnostic ignored "-Wunused-parameter"\n' + src
    src = src.replace("casadi_real casadi_fmax(", "static casadi_real casadi_fmax(")
    src = src.replace("casadi_real casadi_fmin(", "static casadi_real casadi_fmin(")
    return src


def generate(adm: Admm, pack: ca.Function, folder: Path) -> dict:
    """Write ``cmqp_gen.c``/``.h`` into ``folder``; return work sizes."""
    funcs = [iteration(adm), violation(adm), pack.expand() if not pack.is_a("SXFunction") else pack]
    funcs[2] = ca.Function("cmqp_pack", [funcs[2].sx_in(0)], funcs[2].call([funcs[2].sx_in(0)]),
                           ["p"], ["q", "l", "u"])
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
    c = folder / f"{GEN_NAME}.c"
    c.write_text(_patch(c.read_text()))
    return {"sz_arg": max(f.sz_arg() for f in funcs), "sz_res": max(f.sz_res() for f in funcs),
            "sz_iw": max(f.sz_iw() for f in funcs), "sz_w": max(f.sz_w() for f in funcs)}
