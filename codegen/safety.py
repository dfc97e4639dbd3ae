"""What the C needs to say "correct or flagged": input ranges, warm-start
limits and the dual-residual bound's coefficients, all computed offline.

- **Input ranges** (``cmqp_q_lo`` ... ``cmqp_u_hi``): the range of every
  entry of q, l and u over the problem's documented parameter box
  ``[p_lo, p_hi]`` (``QpProblem``). ``pack`` is piecewise affine in p (affine
  pieces joined by ``if_else``, e.g. the MPC's view rows); every sampled
  point's affine piece is extended over the whole box (value +- |J| times
  the half-width), so the hull covers every piece a sample hits. A side
  that can be infinite gets +-INF. The C clamps (and flags) anything else.
- **Warm-start limits** (``cmqp_ws_max``): per entry of the scaled state
  (x, z, w = y / rho), ``WS_FACTOR`` times the largest magnitude of the converged
  solutions of sampled QPs, plus ``WS_FLOOR`` of its kind's largest. A warm
  start beyond them (or not finite) is discarded: the call starts cold.
- **Dual residual bound** (``cmqp_rd_*``): with ``dx, dz, dy`` the last
  iteration's changes, the iteration's own algebra gives exactly
  ``Ps x + qs + As'y = (-sigma dx + As'w + (alpha-1) Ps dx) / alpha`` with
  ``w = rho (z_prev - z) + (alpha-1) dy``, so
  ``|P x + q + A'y|_j <= (sigma |dx_j| + asum_j max|w| + (alpha-1) psum_j max|dx|) / (alpha c D_j)``
  (``asum``, ``psum``: absolute column sums of As and Ps): one pass over the
  state, no matrix product.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

from catchme.codegen.qpproblem import INF, QpProblem

INF_THRESH = 1e20   # |bound| at or beyond this is infinite (as the C's)
RANGE_MARGIN = 1e-3  # relative widening of the input ranges (rounding of a float pack)
WS_FACTOR = 10.0    # warm-start limit: this times the sampled solutions' largest |entry| ...
WS_FLOOR = 0.1      # ... plus this fraction of the largest of its kind (x, z or y)
DUAL_TOL = 1e3      # default CMQP_DUAL_TOL (units of the cost's gradient): 3x the recorded flights' worst


def _box_samples(pr: QpProblem, n: int, seed: int) -> np.ndarray:
    """Nominal, the sampler's and uniform draws over the parameter box."""
    rng = np.random.default_rng(seed)
    uni = rng.uniform(pr.p_lo, pr.p_hi, (n, pr.n_p))
    return np.vstack([pr.p_nominal, pr.p_lo, pr.p_hi, pr.sample(rng, n), uni])


def input_ranges(pr: QpProblem, n: int = 200, seed: int = 0) -> dict:
    """Per-entry ranges of q, l and u over the parameter box: ``{"q_lo": ..., "u_hi": ...}``.

    Entries that can be infinite get -INF / +INF on that side.
    """
    p = ca.SX.sym("p", pr.n_p)
    out = ca.vertcat(*pr.pack(p))
    f = ca.Function("f", [p], [out, ca.jacobian(out, p)])
    ps = _box_samples(pr, n, seed)
    c, h = (pr.p_hi + pr.p_lo) / 2, (pr.p_hi - pr.p_lo) / 2
    lo = np.full(out.shape[0], np.inf)
    hi = -lo
    for p0 in ps:
        v, J = (np.asarray(a) for a in f(p0))
        v = v.ravel()
        mid, rad = v + J @ (c - p0), np.abs(J) @ h
        fin = np.abs(v) < INF_THRESH
        lo = np.minimum(lo, np.where(fin, mid - rad, np.where(v < 0, -INF, np.inf)))
        hi = np.maximum(hi, np.where(fin, mid + rad, np.where(v > 0, INF, -np.inf)))
    lo = np.where(np.isposinf(lo), INF, lo)  # no sample below: a side that is never finite
    hi = np.where(np.isneginf(hi), -INF, hi)
    fin_lo, fin_hi = np.abs(lo) < INF_THRESH, np.abs(hi) < INF_THRESH
    lo = np.where(fin_lo, lo - RANGE_MARGIN * (1 + np.abs(lo)), lo)
    hi = np.where(fin_hi, hi + RANGE_MARGIN * (1 + np.abs(hi)), hi)
    k = np.cumsum([0, pr.n, pr.m])
    names = ("q", "l", "u")
    return {**{f"{nm}_lo": lo[k[i]:k[i] + (pr.n if i == 0 else pr.m)] for i, nm in enumerate(names)},
            **{f"{nm}_hi": hi[k[i]:k[i] + (pr.n if i == 0 else pr.m)] for i, nm in enumerate(names)}}


def _solutions(pr: QpProblem, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Converged (x, y) of the solvable QPs among ``ps`` (OSQP, double)."""
    q, l, u = pr.vectors(ps)
    prob = osqp.OSQP()
    prob.setup(sp.csc_matrix(np.triu(pr.P)), np.zeros(pr.n), sp.csc_matrix(pr.A), -np.full(pr.m, INF),
               np.full(pr.m, INF), eps_abs=1e-7, eps_rel=1e-7, max_iter=20000, polishing=False, verbose=False)
    xs, ys = [], []
    for i in range(len(ps)):
        cc = np.ascontiguousarray  # osqp 1.1.3 misreads strided arrays
        prob.update(q=cc(q[i], dtype=float), l=cc(l[i], dtype=float), u=cc(u[i], dtype=float))
        r = prob.solve(raise_error=False)
        if r.info.status_val == 1:
            xs.append(r.x)
            ys.append(r.y)
    return np.array(xs), np.array(ys)


def warm_limits(adm, pr: QpProblem, n: int = 200, seed: int = 0) -> np.ndarray:
    """``cmqp_ws_max``: the largest plausible |entry| of the scaled (x, z, w),
    w = y / rho (the C's scaled dual)."""
    xs, ys = _solutions(pr, _box_samples(pr, n, seed))
    sx = np.abs(xs / adm.D).max(axis=0)
    sz = np.abs(xs @ pr.A.T * adm.E).max(axis=0)
    sy = np.abs(adm.c * ys / adm.E).max(axis=0) / adm.rho
    return np.concatenate([WS_FACTOR * v + WS_FLOOR * v.max() for v in (sx, sz, sy)])


def residual_coefficients(adm) -> dict:
    """``cmqp_rd_a`` (abs column sums of As), ``cmqp_rd_p`` (of Ps), ``cmqp_rd_g`` (1/(alpha c D))."""
    return {"cmqp_rd_a": np.abs(adm.As).sum(axis=0), "cmqp_rd_p": np.abs(adm.Ps).sum(axis=0),
            "cmqp_rd_g": 1 / (adm.alpha * adm.c * adm.D)}


def c_data(adm, pr: QpProblem, dual_tol: float = DUAL_TOL) -> tuple[list, dict]:
    """(``#define`` lines, {array name: values}) for ``cmqp_data.h``/``.c``."""
    rng = input_ranges(pr)
    arrays = {f"cmqp_{k}": v for k, v in rng.items()}
    arrays["cmqp_ws_max"] = warm_limits(adm, pr)
    arrays.update(residual_coefficients(adm))
    defines = [f"#define CMQP_DUAL_TOL {dual_tol:.9e}f", f"#define CMQP_ALPHA {adm.alpha:.9e}f",
               f"#define CMQP_SIGMA {adm.sigma:.9e}f"]
    return defines, arrays


def dual_residual_bound(adm, s0, s1) -> float:
    """The C's ``cmqp_last_dual_residual`` for the step ``s0 -> s1`` (each the scaled (x, z, y))."""
    (x0, z0, y0), (x1, z1, y1) = s0, s1
    co = residual_coefficients(adm)
    w = np.abs(adm.rho * (z0 - z1) + (adm.alpha - 1) * (y1 - y0)).max()
    dx = np.abs(x1 - x0)
    return float((co["cmqp_rd_g"] * (adm.sigma * dx + co["cmqp_rd_a"] * w
                                     + (adm.alpha - 1) * co["cmqp_rd_p"] * dx.max())).max())


def dual_residual(adm, q, s) -> float:
    """The exact ``max |P x + q + A'y|`` at the scaled state ``s`` (original units)."""
    x, _, y = s
    return float(np.abs((adm.Ps @ x + adm.c * adm.D * q + adm.As.T @ y) / (adm.c * adm.D)).max())
