"""The QPs the generator takes: ``min 1/2 x'Px + q'x  s.t.  l <= Ax <= u``.

P and A are constant; q, l and u come from a parameter vector p through a
CasADi Function ``pack: p -> (q, l, u)``, which is generated as C too. Two
sources: the MPC's QP (``mpc.qp.build``) when ``mpc/`` provides it, and a
documented test QP of the same shape class (see ``test_problem``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

INF = 1e30  # OSQP's infinity, finite in float32


@dataclass
class QpProblem:
    """A parametric QP with constant matrices.

    Attributes
    ----------
    name : str
        Short identifier (``"mpc"`` or ``"test"``).
    P, A : numpy.ndarray
        Dense copies of the constant Hessian (n, n) and constraint matrix (m, n).
    pack : casadi.Function
        ``p -> (q, l, u)``; SX, so it can be generated as C.
    p_lo, p_hi, p_nominal : numpy.ndarray
        Range each parameter is clamped to in C, and the value a NaN becomes.
    sample : callable
        ``sample(rng, k) -> (k, n_p)`` array of plausible parameter vectors.
    n_out : int
        Leading entries of x that form the command (all of x for a test QP).
    row_blocks : dict
        Block name -> slice of rows (for a per-row rho); empty: one block.
    rho : tuple or None
        ``(base, {block: multiplier})``, the per-row rho found offline
        (``admm.search_rho``); None: ``admm.tune_rho`` picks one scalar.
    """

    name: str
    P: np.ndarray
    A: np.ndarray
    pack: ca.Function
    p_lo: np.ndarray
    p_hi: np.ndarray
    p_nominal: np.ndarray
    sample: object = field(repr=False)
    n_out: int = 0
    row_blocks: dict = field(default_factory=dict)
    rho: tuple | None = None

    def rho_rows(self, base: float, mult: dict | None = None) -> np.ndarray:
        """Per-row rho: ``base`` times each block's multiplier (1 if absent)."""
        r = np.full(self.m, float(base))
        for name, k in (mult or {}).items():
            r[self.row_blocks[name]] *= k
        return r

    @property
    def n(self) -> int:
        return self.P.shape[0]

    @property
    def m(self) -> int:
        return self.A.shape[0]

    @property
    def n_p(self) -> int:
        return self.p_lo.size

    def vectors(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, l, u) for one parameter vector, or stacked (k, .) for k of them."""
        params = np.atleast_2d(params)
        out = self.pack.map(params.shape[0])(params.T)
        q, l, u = (np.ascontiguousarray(np.asarray(o).T) for o in out)
        return (q[0], l[0], u[0]) if params.shape[0] == 1 else (q, l, u)


def _first_order(tau: float, dt: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Condensed velocity and position maps of ``v' = (u - v)/tau``, ``p' = v``."""
    a = math.exp(-dt / tau)
    vel = np.zeros((n + 1, n))
    pos = np.zeros((n + 1, n))
    v0 = np.array([a ** k for k in range(n + 1)])
    p0 = np.concatenate([[0.0], np.cumsum(v0[:-1]) * dt])
    for k in range(1, n + 1):
        vel[k] = a * vel[k - 1]
        vel[k, k - 1] += 1 - a
        pos[k] = pos[k - 1] + dt * vel[k - 1]
    return np.stack([v0, p0]), np.stack([vel, pos])


def sample_problem(horizon: int = 10) -> QpProblem:
    """The documented test QP: 30 variables, 70 rows at horizon 10.

    A condensed MPC of the MPC's kind: inputs ``(ux, uy, ur)`` per step, first
    order velocity (tau 0.28 s) and yaw-rate (tau 0.17 s) responses, dt 1/15 s.
    Cost: speed, command and increment penalties, yaw tracking of ``ref``.
    Rows: command box (3N), an L1 actuation budget at steps 0 and 1 (16),
    8 obstacle half-spaces at steps N/2 and N (16), a yaw window at 4 steps (8).
    Parameters ``p = (v[2], r, u_prev[3], free[8], ref, win)``.
    """
    n_steps, dt, umax, rmax, amax = horizon, 1 / 15, 1.5, 3.5, 1.0
    (v0, p0), (vel, pos) = _first_order(0.28, dt, n_steps)
    (r0, y0), (rvel, ypos) = _first_order(0.17, dt, n_steps)
    nv = 3 * n_steps
    p = ca.SX.sym("p", 16)
    v, r, u_prev, free, ref, win = p[0:2], p[2], p[3:6], p[6:14], p[14], p[15]
    x = ca.SX.sym("x", nv)
    ux, uy, ur = x[0::3], x[1::3], x[2::3]
    vx = lambda k: v0[k] * v[0] + ca.dot(ca.DM(vel[k]), ux)  # noqa: E731
    vy = lambda k: v0[k] * v[1] + ca.dot(ca.DM(vel[k]), uy)  # noqa: E731
    px = lambda k: p0[k] * v[0] + ca.dot(ca.DM(pos[k]), ux)  # noqa: E731
    py = lambda k: p0[k] * v[1] + ca.dot(ca.DM(pos[k]), uy)  # noqa: E731
    yaw = lambda k: y0[k] * r + ca.dot(ca.DM(ypos[k]), ur)  # noqa: E731
    J, prev = 0, u_prev
    for k in range(n_steps):
        u_k = x[3 * k:3 * k + 3]
        J += 0.5 * (vx(k + 1) ** 2 + vy(k + 1) ** 2) + 40 * (yaw(k + 1) - ref) ** 2
        J += 0.2 * ca.sumsqr(u_k[:2]) + 0.02 * u_k[2] ** 2 + 3 * ca.sumsqr(u_k[:2] - prev[:2])
        J += 0.05 * (u_k[2] - prev[2]) ** 2 - 0.3 * (u_k[0] + 0.5 * u_k[1])
        prev = u_k
    g, lb, ub = [x], [-np.tile([umax, umax, rmax], n_steps)], [np.tile([umax, umax, rmax], n_steps)]
    for k in (0, 1):
        for s in [(a, b, c) for a in (1, -1) for b in (1, -1) for c in (1, -1)]:
            g.append(s[0] * (ux[k] - vx(k)) / amax + s[1] * (uy[k] - vy(k)) / amax + s[2] * ur[k] / rmax)
            lb.append([-INF]); ub.append([1.0])  # noqa: E702
    ang = (np.arange(8) + 0.5) * np.pi / 4
    for k in (n_steps // 2, n_steps):
        for j in range(8):
            g.append(np.cos(ang[j]) * px(k) + np.sin(ang[j]) * py(k))
            lb.append([-INF]); ub.append(ca.vertcat(free[j]))  # noqa: E702
    for k in (3, 5, 7, 9):
        g += [yaw(k), yaw(k)]
        lb += [ca.vertcat(ref - win), [-INF]]
        ub += [[INF], ca.vertcat(ref + win)]
    g = ca.vertcat(*g)
    lo, up = ca.vertcat(*[ca.DM(b) if not isinstance(b, ca.SX) else b for b in lb]), \
        ca.vertcat(*[ca.DM(b) if not isinstance(b, ca.SX) else b for b in ub])
    g0 = ca.substitute(g, x, ca.DM.zeros(nv))
    q = ca.substitute(ca.gradient(J, x), x, ca.DM.zeros(nv))
    lo = ca.if_else(lo <= -INF, -INF, lo - g0)
    up = ca.if_else(up >= INF, INF, up - g0)
    pack = ca.Function("pack", [p], [q, lo, up], ["p"], ["q", "l", "u"])
    P = np.array(ca.evalf(ca.hessian(J, x)[0]))
    A = np.array(ca.evalf(ca.jacobian(g, x)))
    lo_p = np.r_[[-1.0] * 2, -3.0, -umax, -umax, -rmax, [0.0] * 8, -3.0, 0.0]
    hi_p = np.r_[[1.0] * 2, 3.0, umax, umax, rmax, [10.0] * 8, 3.0, 3.0]
    nominal = np.r_[[0.0] * 6, [4.0] * 8, 0.0, 1.0]

    def sample(rng: np.random.Generator, k: int) -> np.ndarray:
        out = np.empty((k, 16))
        out[:, 0:2] = rng.uniform(-0.3, 0.3, (k, 2))
        out[:, 2] = rng.uniform(-2, 2, k)
        out[:, 3:6] = rng.uniform(-1, 1, (k, 3)) * [umax, umax, rmax]
        # Free distances beyond the zero-input drift keep x = 0 feasible.
        drift = np.abs(out[:, 0:2]).sum(axis=1, keepdims=True) * p0[-1]
        out[:, 6:14] = drift + rng.exponential(0.4, (k, 8))
        out[:, 14] = rng.uniform(-0.5, 0.5, k)
        # The window must contain the zero-input yaw (y0[k] * r) at its steps.
        yaw0 = np.abs(out[:, 2:3] * y0[[3, 5, 7, 9]] - out[:, 14:15]).max(axis=1)
        out[:, 15] = yaw0 + rng.exponential(0.2, k)
        return out

    return QpProblem("test", P, A, pack, lo_p, hi_p, nominal, sample, nv)


def mpc_available() -> bool:
    """True when ``mpc.qp`` exposes the MPC's QP (``build``, ``PARAMS``)."""
    try:
        from mpc import qp  # noqa: F401
        return hasattr(qp, "build") and hasattr(qp, "PARAMS")
    except Exception:  # the MPC is being written: any import error means "not yet"
        return False


def get_problem(name: str = "auto") -> QpProblem:
    """``"mpc"``, ``"test"`` or ``"auto"`` (the MPC's QP when available)."""
    if name == "auto":
        name = "mpc" if mpc_available() else "test"
    if name == "test":
        return sample_problem()
    from codegen.mpc_source import mpc_problem
    return mpc_problem()
