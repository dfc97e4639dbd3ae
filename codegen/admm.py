"""Offline part of the fixed-iteration ADMM, in double precision.

OSQP's iteration with one fixed rho (so the KKT inverse is a constant):
scaled data ``Ps = c D P D``, ``As = E A D``, ``qs = c D q``, ``ls = E l``,
``us = E u`` (Ruiz equilibration, as OSQP), then per iteration::

    xt = K^-1 (sigma x - qs + As'(rho z - y)),   K = Ps + sigma I + rho As'As
    zt = As xt
    x  = alpha xt + (1 - alpha) x
    zr = alpha zt + (1 - alpha) z
    zn = clamp(zr + y / rho, ls, us)
    y  = y + rho (zr - zn);   z = zn

and ``x_out = D x``. ``Admm.run`` is the same iteration in numpy (float64 or
float32) for checking the C and for tuning rho offline.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from codegen.problem import INF, QpProblem

INF_THRESH = 1e20  # |bound| at or beyond this is infinite


def ruiz(P: np.ndarray, A: np.ndarray, iters: int = 25) -> tuple[np.ndarray, np.ndarray, float]:
    """Ruiz equilibration of the KKT matrix and OSQP's cost scaling: (D, E, c)."""
    n, m = P.shape[0], A.shape[0]
    D, E = np.ones(n), np.ones(m)
    Ps, As = P.copy(), A.copy()
    for _ in range(iters):
        col = np.maximum(np.abs(Ps).max(axis=0), np.abs(As).max(axis=0))
        row = np.abs(As).max(axis=1)
        d = 1 / np.sqrt(np.clip(col, 1e-4, 1e4))
        e = 1 / np.sqrt(np.clip(row, 1e-4, 1e4))
        Ps, As = d[:, None] * Ps * d, e[:, None] * As * d
        D, E = D * d, E * e
    c = 1 / np.clip(np.abs(Ps).max(axis=0).mean(), 1e-4, 1e4)
    return D, E, float(c)


@dataclass
class Admm:
    """Constants of the solver for one QP.

    Attributes
    ----------
    Ps, As, Kinv : numpy.ndarray
        Scaled matrices and the inverse of the KKT reduced matrix (float64).
    D, E, c : numpy.ndarray, numpy.ndarray, float
        Ruiz scaling and cost scaling.
    rho, sigma, alpha : float
        ADMM step, proximal weight, relaxation.
    iters : int
        Default fixed iteration count.
    """

    Ps: np.ndarray
    As: np.ndarray
    Kinv: np.ndarray
    D: np.ndarray
    E: np.ndarray
    c: float
    rho: float
    sigma: float = 1e-6
    alpha: float = 1.6
    iters: int = 25

    @classmethod
    def setup(cls, P: np.ndarray, A: np.ndarray, rho: float, iters: int = 25,
              sigma: float = 1e-6, alpha: float = 1.6) -> "Admm":
        D, E, c = ruiz(P, A)
        Ps = c * D[:, None] * P * D
        As = E[:, None] * A * D
        K = Ps + sigma * np.eye(P.shape[0]) + rho * As.T @ As
        return cls(Ps, As, np.linalg.inv(K), D, E, c, rho, sigma, alpha, iters)

    def scale(self, q, l, u):
        """Scaled (q, l, u); infinite bounds stay at +-INF."""
        ls = np.where(l <= -INF_THRESH, -INF, self.E * l)
        us = np.where(u >= INF_THRESH, INF, self.E * u)
        return self.c * self.D * q, ls, us

    def run(self, q, l, u, iters=None, warm=None, dtype=np.float64):
        """Run the iteration; return (x, (x, z, y) scaled state for a warm start)."""
        t = lambda a: np.asarray(a, dtype=dtype)  # noqa: E731
        qs, ls, us = (t(v) for v in self.scale(q, l, u))
        Kinv, As = t(self.Kinv), t(self.As)
        rho, sig, al = dtype(self.rho), dtype(self.sigma), dtype(self.alpha)
        n, m = As.shape[1], As.shape[0]
        x, z, y = (t(w) for w in warm) if warm is not None else (t(np.zeros(n)), t(np.zeros(m)), t(np.zeros(m)))
        for _ in range(self.iters if iters is None else iters):
            xt = Kinv @ (sig * x - qs + As.T @ (rho * z - y))
            zt = As @ xt
            x = al * xt + (1 - al) * x
            zr = al * zt + (1 - al) * z
            zn = np.minimum(np.maximum(zr + y / rho, ls), us)
            y = y + rho * (zr - zn)
            z = zn
        xo = self.D * x
        for r, j, a in box_rows(self.As):  # as the C: clamp box-row variables
            lo, hi = sorted((ls[r] * self.D[j] / a, us[r] * self.D[j] / a))
            xo[j] = min(max(xo[j], lo), hi)
        return xo, (x, z, y)


def box_rows(A: np.ndarray) -> list:
    """Rows of A with one nonzero: (row, variable, coefficient)."""
    nz = A != 0
    rows = np.flatnonzero(nz.sum(axis=1) == 1)
    return [(int(r), int(np.flatnonzero(nz[r])[0]), float(A[r, np.flatnonzero(nz[r])[0]])) for r in rows]


def osqp_reference(P: np.ndarray, A: np.ndarray, eps: float = 1e-9):
    """A tightly converged OSQP (double) whose ``solve(q, l, u)`` returns (x, status)."""
    prob = osqp.OSQP()
    n, m = P.shape[0], A.shape[0]
    prob.setup(sp.csc_matrix(np.triu(P)), np.zeros(n), sp.csc_matrix(A), -np.full(m, INF), np.full(m, INF),
               eps_abs=eps, eps_rel=eps, max_iter=200000, polishing=False, verbose=False)

    def solve(q, l, u):
        # osqp 1.1.3 misreads non-contiguous arrays (strided views) silently.
        c = np.ascontiguousarray
        prob.update(q=c(q, dtype=float), l=c(l, dtype=float), u=c(u, dtype=float))
        r = prob.solve(raise_error=False)
        return np.asarray(r.x), r.info.status_val

    return solve


def tune_rho(problem: QpProblem, iters: int, n_samples: int = 60, seed: int = 0,
             grid=tuple(np.logspace(-2, 1.5, 15))) -> float:
    """rho minimising the worst error of warm-started runs at ``iters`` iterations.

    Instances are drawn as consecutive pairs (the second warm-started from the
    first), errors are measured against ``osqp_reference`` in units of x.
    """
    rng = np.random.default_rng(seed)
    params = problem.sample(rng, n_samples)
    q, l, u = problem.vectors(params)
    ref = osqp_reference(problem.P, problem.A)
    xs = np.array([ref(q[i], l[i], u[i])[0] for i in range(n_samples)])
    best, best_err = None, np.inf
    for rho in grid:
        adm = Admm.setup(problem.P, problem.A, float(rho), iters)
        err, warm = 0.0, None
        for i in range(n_samples):
            x, warm = adm.run(q[i], l[i], u[i], warm=warm, dtype=np.float32)
            err = max(err, float(np.abs(x - xs[i]).max()))
        if err < best_err:
            best, best_err = float(rho), err
    return best
