"""The MPC as a parametric QP, built symbolically with CasADi.

``min_z 1/2 z'Pz + q(p)'z  s.t.  l(p) <= A z <= u(p)`` with P and A constant:
the parameters p (what the drone knows at a frame, see ``PARAMS``) enter only
q, l and u, so OSQP's embedded 'vectors' mode and the C solver of issue 6 can
pose the same QP with fixed matrices. docs/mpc.md has the equations.

Decision ``z = (u_0, ..., u_{N-1}, s_obs, s_view)``: 3N commands and two slacks
(with ``constraints.layer_rows``, ``z = (u_0, ..., u_{N-1}, s_vel, s_obs, s_view)``:
the layer's rows have a slack of their own, so one the obstacle rows need does
not loosen them).
Rows, in order: command box (3N), slacks >= 0 (2), actuation budget (8 per
budget step), obstacle half-spaces (n_directions per obstacle step), view
(2 per view step), and with ``constraints.layer_rows`` the safety layer's
bounds on the first command (``velocity``: 32 rows ``n_j . u_0 - s_vel <=
vel_bound_j``, and ``s_vel >= 0`` among the slack rows, one per segment direction; the first yaw rate's box row then
takes ``+-yaw_lim``): what ``catchme.mpc.safety.qp_bounds`` computes from the
layer's own constraints, so the layer's output is the QP's.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from catchme.mpc.model import NU, PSI, PX, PY, R, VX, VY, prediction
from catchme.mpc.settings import MpcSettings
from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES

# Parameter vector layout: name -> length (in this order).
PARAMS = {
    "v": 2,          # body-frame velocity estimate (m/s)
    "r": 1,          # yaw-rate estimate (rad/s)
    "u_prev": 3,     # previous command (vx, vy, yaw rate)
    "poc": N_SEGMENTS,  # per-segment PoC cost weight in [0, 1] (0 for blind segments)
    "free": 16,      # per-direction free distance (m), finite
    "margin": 16,    # per-direction clearance (m)
    "closing": 16,   # per-direction closing speed of the moving object (m/s, >= 0)
    "view_on": 1,    # 1: view rows active (an object in focus), 0: rows at +-inf
    "ref0": 1,       # yaw reference now (rad): the object's bearing from its sensor centre
    "ref_rate": 1,   # yaw reference rate (rad/s): object's angular velocity / search rate
    "vel_bound": N_SEGMENTS,  # per segment direction, bound on the first command's speed toward it (m/s)
    "yaw_lim": 1,    # bound on the first command's |yaw rate| (rad/s)
}


def param_slices() -> dict[str, slice]:
    """Where each named parameter lives in the parameter vector."""
    out, i = {}, 0
    for name, n in PARAMS.items():
        out[name] = slice(i, i + n)
        i += n
    return out


N_PARAMS = sum(PARAMS.values())
#: The parameters only the safety layer's rows read (``constraints.layer_rows``), last in the vector.
LAYER_PARAMS = ("vel_bound", "yaw_lim")


def n_params(settings: MpcSettings) -> int:
    """The parameter vector's length for ``settings``: without the layer's
    rows it stops before their parameters (:data:`LAYER_PARAMS`), so the QP,
    its generated solver and the C packing are those of the 89 entries."""
    if settings.constraints.layer_rows:
        return N_PARAMS
    return N_PARAMS - sum(PARAMS[k] for k in LAYER_PARAMS)


def direction_angles(settings: MpcSettings) -> np.ndarray:
    """The fixed body-frame half-space normals' angles, one per group of segments."""
    nd = settings.model.n_directions
    return SEGMENT_ANGLES.reshape(nd, N_SEGMENTS // nd).mean(axis=1)


@dataclass(frozen=True)
class QpLayout:
    """Sizes and row offsets of the QP."""

    n: int
    m: int
    rows: dict  # block name -> slice of rows


def layout(settings: MpcSettings) -> QpLayout:
    m = settings.model
    rows_on = settings.constraints.layer_rows
    n = NU * m.horizon + 2 + int(rows_on)
    sizes = {"box": NU * m.horizon, "slack": 2 + int(rows_on), "budget": 8 * len(m.budget_steps),
             "obstacle": m.n_directions * len(m.obstacle_steps), "view": 2 * len(m.view_steps),
             "velocity": N_SEGMENTS if settings.constraints.layer_rows else 0}
    rows, i = {}, 0
    for k, v in sizes.items():
        rows[k] = slice(i, i + v)
        i += v
    return QpLayout(n, i, rows)


def build(settings: MpcSettings | None = None) -> ca.Function:
    """CasADi Function ``mpc_qp: p -> (P, q, A, l, u)``.

    P and A do not depend on p (``tests/test_mpc_qp.py`` checks it
    symbolically and numerically); P is the full symmetric Hessian.
    """
    settings = settings or MpcSettings()
    s, w = settings.model, settings.cost
    pred = prediction(settings)
    lay = layout(settings)
    nn, inf = s.horizon, settings.solver.inf_bound
    z = ca.SX.sym("z", lay.n)
    p = ca.SX.sym("p", n_params(settings))
    sl = param_slices()
    P = {k: p[v] for k, v in sl.items() if v.stop <= n_params(settings)}
    U = z[: NU * nn]
    s_obs, s_view = z[lay.n - 2], z[lay.n - 1]
    s_vel = z[NU * nn] if settings.constraints.layer_rows else None
    x0 = ca.vertcat(0, 0, P["v"][0], P["v"][1], 0, P["r"])

    def state(k):
        return ca.mtimes(ca.DM(pred.phi[k]), x0) + ca.mtimes(ca.DM(pred.gamma[k]), U)

    def u_at(k):
        return U[NU * k: NU * (k + 1)]

    ref = lambda k: P["ref0"] + P["ref_rate"] * k * s.dt  # noqa: E731
    xs = [state(k) for k in range(nn + 1)]

    # Cost.
    J = 0
    for k in range(1, nn):
        J += w.w_v * (xs[k][VX] ** 2 + xs[k][VY] ** 2) + w.w_psi * (xs[k][PSI] - ref(k)) ** 2
    e_n = ca.vertcat(xs[nn][PSI] - ref(nn), xs[nn][R] - P["ref_rate"])
    J += float(pred.p_v[0, 0]) * (xs[nn][VX] ** 2 + xs[nn][VY] ** 2)
    J += ca.mtimes([e_n.T, ca.DM(pred.p_yaw), e_n])
    prev = P["u_prev"]
    for k in range(nn):
        u = u_at(k)
        du = u - prev
        J += w.w_u * (u[0] ** 2 + u[1] ** 2) + w.w_r * (u[2] - P["ref_rate"]) ** 2
        J += w.w_du * (du[0] ** 2 + du[1] ** 2) + w.w_dr * du[2] ** 2
        prev = u
    # Linear PoC cost: displacement toward a segment costs its PoC.
    n_seg = np.stack([np.cos(SEGMENT_ANGLES), np.sin(SEGMENT_ANGLES)], axis=1)  # (32, 2)
    g_poc = ca.mtimes(ca.DM(n_seg.T), P["poc"])  # (2,)
    for k in range(1, nn + 1):
        J += w.w_poc / nn * (g_poc[0] * xs[k][PX] + g_poc[1] * xs[k][PY])
    J += w.w_slack_obs * s_obs + w.w_slack_obs2 * s_obs ** 2
    if s_vel is not None:  # the layer's rows: weighted as the obstacle slack
        J += w.w_slack_obs * s_vel + w.w_slack_obs2 * s_vel ** 2
    J += w.w_slack_view * s_view + w.w_slack_view2 * s_view ** 2

    # Constraints: rows g, lower and upper bounds lb, ub.
    g, lb, ub = [], [], []
    umax = [s.max_speed, s.max_speed, s.max_yaw_rate]
    rows_on = s_vel is not None
    for k in range(nn):
        for i in range(NU):
            g.append(U[NU * k + i])
            if rows_on and k == 0 and i == 2:  # the layer's yaw-rate bound at the speed it expects
                lb.append(-P["yaw_lim"][0]); ub.append(P["yaw_lim"][0])  # noqa: E702
            else:
                lb.append(-umax[i]); ub.append(umax[i])  # noqa: E702
    if s_vel is not None:
        g.append(s_vel); lb.append(0); ub.append(inf)  # noqa: E702
    g += [s_obs, s_view]; lb += [0, 0]; ub += [inf, inf]  # noqa: E702
    amax_dv = s.max_accel * s.tau_v  # |a| <= a_max  <=>  |u - v| <= a_max tau_v
    for k in s.budget_steps:
        u = u_at(k)
        for sx in (1, -1):
            for sy in (1, -1):
                for sr in (1, -1):
                    g.append(sx * (u[0] - xs[k][VX]) / amax_dv + sy * (u[1] - xs[k][VY]) / amax_dv
                             + sr * u[2] / s.max_yaw_rate)
                    lb.append(-inf); ub.append(1.0)  # noqa: E702
    ang = direction_angles(settings)
    for k in s.obstacle_steps:
        for j in range(s.n_directions):
            g.append(np.cos(ang[j]) * xs[k][PX] + np.sin(ang[j]) * xs[k][PY] - s_obs)
            lb.append(-inf)
            ub.append(P["free"][j] - P["margin"][j] - P["closing"][j] * k * s.dt)
    on = P["view_on"][0] > 0.5
    for k in s.view_steps:
        g.append(xs[k][PSI] + s_view)  # psi_k >= ref_k - h - s_view
        lb.append(ca.if_else(on, ref(k) - settings.constraints.half_view, -inf))
        ub.append(inf)
        g.append(xs[k][PSI] - s_view)  # psi_k <= ref_k + h + s_view
        lb.append(-inf)
        ub.append(ca.if_else(on, ref(k) + settings.constraints.half_view, inf))
    if rows_on:  # the layer's half-planes on the first command, softened by their own slack
        u0 = u_at(0)
        for j in range(N_SEGMENTS):
            g.append(np.cos(SEGMENT_ANGLES[j]) * u0[0] + np.sin(SEGMENT_ANGLES[j]) * u0[1] - s_vel)
            lb.append(-inf)
            ub.append(P["vel_bound"][j])
    g = ca.vertcat(*g)
    assert g.shape[0] == lay.m
    Hs = ca.hessian(J, z)[0]
    q = ca.substitute(ca.gradient(J, z), z, ca.DM.zeros(lay.n))
    A = ca.jacobian(g, z)
    g0 = ca.substitute(g, z, ca.DM.zeros(lay.n))
    lo = ca.vertcat(*lb) - g0
    up = ca.vertcat(*ub) - g0
    # Keep infinite rows at exactly +-inf_bound after the shift by g0.
    lo = ca.if_else(ca.vertcat(*lb) <= -inf, -inf, lo)
    up = ca.if_else(ca.vertcat(*ub) >= inf, inf, up)
    return ca.Function("mpc_qp", [p], [Hs, q, A, lo, up], ["p"], ["P", "q", "A", "l", "u"])
