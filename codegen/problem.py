"""The QPs the generator takes, by name: ``get_problem("mpc" | "test")``.

``"mpc"``: the MPC's QP (``catchme.codegen.mpc_source``, built from ``catchme.mpc.qp``);
``"test"``: a documented test QP of the same shape class (``sample_problem``),
only when asked for by name. A failing MPC build is an error naming its
cause (``ProblemError``), never a silent switch to the test QP.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from catchme.codegen.mpc_source import mpc_problem
from catchme.codegen.qpproblem import INF, QpProblem
from catchme.policy.frames import FRAME_PERIOD

__all__ = ["INF", "PROBLEMS", "ProblemError", "QpProblem", "get_problem", "sample_problem"]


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
    n_steps, dt, umax, rmax, amax = horizon, FRAME_PERIOD, 1.5, 3.5, 1.0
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


class ProblemError(RuntimeError):
    """The requested QP could not be built (the message names the cause)."""


PROBLEMS = ("mpc", "test")


def get_problem(name: str = "mpc") -> QpProblem:
    """The QP called ``name``: ``"mpc"`` (the MPC's, default) or ``"test"``.

    Raises
    ------
    ValueError
        ``name`` is not one of ``PROBLEMS``.
    ProblemError
        The MPC's QP failed to build; the message names the exception.
    """
    if name not in PROBLEMS:
        raise ValueError(f"unknown problem {name!r}; choose one of {', '.join(PROBLEMS)}")
    if name == "test":
        return sample_problem()
    try:
        return mpc_problem()
    except Exception as e:  # any failure of mpc/: re-raised with its cause, never a fallback
        raise ProblemError(f"cannot build the MPC's QP from mpc/ ({type(e).__name__}: {e}); "
                           "fix mpc/ or pass --problem test for the documented test QP") from e
