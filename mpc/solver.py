"""The Python solve: OSQP on the constant-matrix QP, warm-started, only q, l
and u updated per frame (the same data flow as OSQP's embedded 'vectors' mode)."""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from catchme.mpc.qp import build, layout, n_params
from catchme.mpc.settings import MpcSettings


@functools.lru_cache(maxsize=8)
def qp_function(settings: MpcSettings):
    """The CasADi QP Function and its constant P, A (numpy, dense), cached per settings."""
    f = build(settings)
    P, _, A, _, _ = f(np.zeros(n_params(settings)))
    return f, np.array(P), np.array(A)


def qp_vectors(settings: MpcSettings, p: np.ndarray):
    """(q, l, u) of the QP at parameters p."""
    f, _, _ = qp_function(settings)
    _, q, _, lo, up = f(p)
    return np.array(q).ravel(), np.array(lo).ravel(), np.array(up).ravel()


@dataclass
class SolveResult:
    """One solve: primal z, dual y, OSQP status text, iterations, wall time (s)."""

    z: np.ndarray
    y: np.ndarray
    status: str
    ok: bool
    iterations: int
    solve_time: float


class OsqpSolver:
    """OSQP set up once on the constant P and A.

    Fixed settings: polish off (the C solver has none either), warm start on,
    adaptive rho on (Python only), tolerances from ``MpcSettings.solver``.
    """

    def __init__(self, settings: MpcSettings | None = None):
        self.settings = settings or MpcSettings()
        s, o = self.settings, self.settings.solver
        _, P, A = qp_function(s)
        self.P, self.A = P, A
        self.layout = layout(s)
        q0, l0, u0 = qp_vectors(s, np.zeros(n_params(s)))
        self.prob = osqp.OSQP()
        self.prob.setup(sp.triu(sp.csc_matrix(P)).tocsc(), q0, sp.csc_matrix(A), l0, u0,
                        polishing=False, warm_starting=True, verbose=False, max_iter=o.osqp_max_iter,
                        eps_abs=o.osqp_eps_abs, eps_rel=o.osqp_eps_rel, rho=o.osqp_rho,
                        scaled_termination=False)

    def solve(self, p: np.ndarray) -> SolveResult:
        """Solve at parameters p; never raises (a failure is in ``ok``)."""
        t0 = time.perf_counter()
        try:
            q, lo, up = qp_vectors(self.settings, p)
            self.prob.update(q=q, l=lo, u=up)
            res = self.prob.solve(raise_error=False)
            status = str(res.info.status)
            z, y = np.asarray(res.x, float), np.asarray(res.y, float)
            ok = status == "solved" and z.size == self.layout.n and bool(np.all(np.isfinite(z)))
            it = int(res.info.iter)
        except Exception as e:  # noqa: BLE001 - any solver trouble means fallback
            status, ok, it = f"error: {type(e).__name__}", False, 0
            z, y = np.full(self.layout.n, np.nan), np.full(self.layout.m, np.nan)
        return SolveResult(z, y, status, ok, it, time.perf_counter() - t0)


def kkt_residuals(P, q, A, lo, up, z, y) -> tuple[float, float, float]:
    """Primal, dual and complementarity residuals (inf-norms) of (z, y).

    Primal: distance of Az from [l, u]. Dual: ``||Pz + q + A'y||``.
    Complementarity: y_i > 0 only at an active upper bound, y_i < 0 at a lower
    one, measured as ``max(y+ * (u - Az), y- * (Az - l))`` on finite bounds.
    """
    az = A @ z
    prim = float(np.max(np.maximum(az - up, 0) + np.maximum(lo - az, 0), initial=0.0))
    dual = float(np.max(np.abs(P @ z + q + A.T @ y), initial=0.0))
    yp, ym = np.maximum(y, 0), np.maximum(-y, 0)
    big = 1e20
    cu = np.where(up < big, yp * np.abs(up - az), yp * (yp > 1e-9) * big)
    cl = np.where(lo > -big, ym * np.abs(az - lo), ym * (ym > 1e-9) * big)
    comp = float(np.max(np.maximum(cu, cl), initial=0.0))
    return prim, dual, comp
