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

from catchme.codegen.problem import INF, QpProblem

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
    rho : numpy.ndarray
        ADMM step per row (m,), constant: K stays constant.
    sigma, alpha : float
        Proximal weight, relaxation.
    iters : int
        Default fixed iteration count (the bound).
    tol, check_every : float, int
        Early termination as the C's (``cmqp_set_tol``): every ``check_every``
        iterations, stop when ``|dy|/rho`` and ``rho |dz|`` are at most ``tol``
        on every row; 0 disables it.
    """

    Ps: np.ndarray
    As: np.ndarray
    Kinv: np.ndarray
    D: np.ndarray
    E: np.ndarray
    c: float
    rho: np.ndarray
    sigma: float = 1e-6
    alpha: float = 1.7  # 1.6 until issue 14: 1.7 with the MPC's rho x 0.7 beats OSQP's float code (docs/codegen.md)
    iters: int = 25
    tol: float = 0.0
    check_every: int = 5

    @classmethod
    def setup(cls, P: np.ndarray, A: np.ndarray, rho, iters: int = 25,
              sigma: float = 1e-6, alpha: float = 1.7) -> "Admm":
        """Scale, form K with rho (a scalar or one per row) and invert it."""
        D, E, c = ruiz(P, A)
        Ps = c * D[:, None] * P * D
        As = E[:, None] * A * D
        rho = np.broadcast_to(np.asarray(rho, dtype=float), (A.shape[0],)).copy()
        K = Ps + sigma * np.eye(P.shape[0]) + As.T @ (rho[:, None] * As)
        return cls(Ps, As, np.linalg.inv(K), D, E, c, rho, sigma, alpha, iters)

    @property
    def rho_scalar(self) -> bool:
        return bool(np.all(self.rho == self.rho[0]))

    def scale(self, q, l, u):
        """Scaled (q, l, u); infinite bounds stay at +-INF."""
        ls = np.where(l <= -INF_THRESH, -INF, self.E * l)
        us = np.where(u >= INF_THRESH, INF, self.E * u)
        return self.c * self.D * q, ls, us

    def shifted(self, warm, xmap: np.ndarray, rowmap: np.ndarray):
        """A warm start (x, z, y), scaled, with entry i of x taken from entry
        ``xmap[i]`` and entry i of z and y from row ``rowmap[i]``, in the
        original units (x = D xs, z = zs / E, y = E ys / c), so a variable or
        row keeps its value when its scaling differs from the one it takes it from."""
        x, z, y = (np.asarray(w) for w in warm)
        t = x.dtype
        xs = x[xmap] * (self.D[xmap] / self.D)
        zs = z[rowmap] * (self.E / self.E[rowmap])
        ys = y[rowmap] * (self.E[rowmap] / self.E)
        return xs.astype(t), zs.astype(t), ys.astype(t)

    def run(self, q, l, u, iters=None, warm=None, dtype=np.float64, tol=None):
        """Run the iteration; return (x, (x, z, y) scaled state for a warm start).

        ``self.last_iters`` is the number of iterations run.
        """
        tol = self.tol if tol is None else tol
        t = lambda a: np.asarray(a, dtype=dtype)  # noqa: E731
        qs, ls, us = (t(v) for v in self.scale(q, l, u))
        Kinv, As = t(self.Kinv), t(self.As)
        rho, sig, al = t(self.rho), dtype(self.sigma), dtype(self.alpha)
        rinv = t(1 / self.rho)
        n, m = As.shape[1], As.shape[0]
        x, z, y = (t(w) for w in warm) if warm is not None else (t(np.zeros(n)), t(np.zeros(m)), t(np.zeros(m)))
        n_it = self.iters if iters is None else iters
        self.last_iters = n_it
        for k in range(n_it):
            z0, y0 = z, y
            xt = Kinv @ (sig * x - qs + As.T @ (rho * z - y))
            zt = As @ xt
            x = al * xt + (1 - al) * x
            zr = al * zt + (1 - al) * z
            zn = np.minimum(np.maximum(zr + y * rinv, ls), us)
            y = y + rho * (zr - zn)
            z = zn
            if tol > 0 and (k + 1) % self.check_every == 0 and k + 1 < n_it \
                    and np.all(np.abs(z - z0) * rho <= tol) and np.all(np.abs(y - y0) * rinv <= tol):
                self.last_iters = k + 1
                break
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


def sequence_errors(adm: Admm, q, l, u, episode, ref, n_out: int, iters: int | None = None) -> np.ndarray:
    """Command error per instance, solved in order in float32, warm-started
    within an episode (cold at each episode's start), against ``ref`` (k, n)."""
    err, warm = np.empty(len(q)), None
    for i in range(len(q)):
        if i == 0 or episode[i] != episode[i - 1]:
            warm = None
        x, warm = adm.run(q[i], l[i], u[i], iters=iters, warm=warm, dtype=np.float32)
        err[i] = np.abs(x[:n_out] - ref[i, :n_out]).max()
    return err


def search_rho(problem: QpProblem, params: np.ndarray, episode: np.ndarray, iters: int,
               base: float = 0.1, rounds: int = 2, grid=tuple(np.logspace(-2, 2, 9)), log=None,
               n_random: int = 0, start: dict | None = None):
    """Per-row rho by coordinate search on recorded sequences of instances.

    Each block of ``problem.row_blocks`` gets a multiplier of ``base`` from
    ``grid``, one block at a time, then ``base`` itself, for ``rounds``
    rounds; the objective is ``p99 + 0.2 max`` of the command error of
    ``sequence_errors`` at ``iters`` against a converged OSQP, plus the same
    on ``n_random`` instances of ``problem.sample`` solved in a chain (so a
    rho tuned on flights does not fail elsewhere). ``start``: initial
    multipliers.

    Returns
    -------
    (base, mult) : (float, dict)
        As ``QpProblem.rho``.
    """
    solve = osqp_reference(problem.P, problem.A)
    sets = [(params, episode)]
    if n_random:
        sets.append((problem.sample(np.random.default_rng(0), n_random), np.zeros(n_random, int)))
    data = []
    for ps, ep in sets:
        q, l, u = problem.vectors(ps)
        data.append((q, l, u, ep, np.array([solve(q[i], l[i], u[i])[0] for i in range(len(ps))])))
    mult = {**dict.fromkeys(problem.row_blocks, 1.0), **(start or {})}

    def score(b, m):
        adm = Admm.setup(problem.P, problem.A, problem.rho_rows(b, m), iters)
        tot = 0.0
        for q, l, u, ep, ref in data:
            e = sequence_errors(adm, q, l, u, ep, ref, problem.n_out)
            tot += float(np.percentile(e, 99) + 0.2 * e.max())
        return tot

    best = score(base, mult)
    for _ in range(rounds):
        for name in list(mult):
            for g in grid:
                trial = {**mult, name: float(g)}
                v = score(base, trial)
                if v < best:
                    best, mult = v, trial
                    if log:
                        log(f"{name} x{g:.3g}: {v:.4g}")
        for b in np.logspace(-2, 1, 7):
            v = score(float(b), mult)
            if v < best:
                best, base = v, float(b)
                if log:
                    log(f"base {b:.3g}: {v:.4g}")
    return base, mult
