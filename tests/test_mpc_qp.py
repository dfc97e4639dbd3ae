"""The QP's shape, its constant matrices, and the solution's optimality."""
import casadi as ca
import numpy as np
import pytest

from catchme.mpc import MpcSettings, N_PARAMS, OsqpSolver, n_params, build, kkt_residuals, layout, pack, qp_function, qp_vectors
from catchme.mpc.qp import param_slices
from catchme.policy.avoidance import BLIND

S = MpcSettings()
SL = param_slices()


def random_params(rng, view=None):
    """A random but plausible parameter vector, through the packing."""
    sm = rng.uniform(0, 1, 32)
    sm[BLIND] = 1.0
    free = np.where(rng.uniform(size=32) < 0.3, np.inf, rng.uniform(0.2, 4.0, 32))
    free[BLIND] = np.nan
    tracked = rng.uniform(size=1)[0] < 0.6
    pos = rng.uniform(-2, 2, 2) if tracked else None
    vel = rng.uniform(-2.5, 2.5, 2) if tracked else None
    v = rng.uniform(-1.0, 1.0, 2)
    u_prev = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 1)])
    return pack(S, v, rng.uniform(-2, 2), u_prev, sm, BLIND, free, pos, vel,
                tracked if view is None else view, rng.uniform(-0.6, 0.6), rng.uniform(-4, 4))


def test_shape_and_sizes():
    lay = layout(S)
    assert lay.n == 3 * S.model.horizon + 2 == 32
    assert lay.m == 3 * S.model.horizon + 2 + 8 * 3 + 16 * 2 + 2 * 5 == 98
    on = layout(S.replace(constraints={"layer_rows": True}))
    assert on.m == 98 + 1 + 32 and on.n == 33  # + the layer's rows and their slack
    P, q, A, lo, up = build(S)(np.zeros(n_params(S)))
    assert n_params(S) == 89 and n_params(S.replace(constraints={"layer_rows": True})) == N_PARAMS == 122
    assert P.shape == (lay.n, lay.n) and A.shape == (lay.m, lay.n)
    assert q.shape == (lay.n, 1) and lo.shape == up.shape == (lay.m, 1)
    assert S.model.horizon >= 10


def test_matrices_do_not_depend_on_parameters():
    f = build(S)
    p = ca.SX.sym("p", n_params(S))
    P, q, A, lo, up = f(p)
    assert not ca.depends_on(P, p) and not ca.depends_on(A, p)
    assert ca.depends_on(q, p) and ca.depends_on(up, p)
    rng = np.random.default_rng(0)
    _, P0, A0 = qp_function(S)
    for _ in range(5):
        Pi, _, Ai, _, _ = f(random_params(rng))
        np.testing.assert_array_equal(np.array(Pi), P0)
        np.testing.assert_array_equal(np.array(Ai), A0)


def test_hessian_is_positive_definite():
    _, P, _ = qp_function(S)
    np.testing.assert_allclose(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 1e-6


def _check(sol, p):
    r = sol.solve(p)
    assert r.ok, r.status
    q, lo, up = qp_vectors(S, p)
    prim, dual, comp = kkt_residuals(sol.P, q, sol.A, lo, up, r.z, r.y)
    scale = max(1.0, np.abs(q).max(), np.abs(sol.P @ r.z).max())
    assert prim < 1e-4, prim
    assert dual < 1e-4 * scale, (dual, scale)
    assert comp < 1e-3 * scale, comp
    return r


def test_random_instances_satisfy_hard_constraints_and_kkt():
    rng = np.random.default_rng(1)
    sol = OsqpSolver(S)
    lay = layout(S)
    for _ in range(60):
        p = random_params(rng)
        r = _check(sol, p)
        z = r.z
        u = z[:3 * S.model.horizon].reshape(-1, 3)
        tol = 1e-4
        assert np.all(np.abs(u[:, :2]) <= S.model.max_speed + tol)
        assert np.all(np.abs(u[:, 2]) <= S.model.max_yaw_rate + tol)
        assert z[-2] >= -tol and z[-1] >= -tol
        q, lo, up = qp_vectors(S, p)
        az = sol.A @ z
        b = lay.rows["budget"]
        assert np.all(az[b] <= up[b] + tol)
        o = lay.rows["obstacle"]
        assert np.all(az[o] <= up[o] + tol)  # with the slack (zero when feasible)


def test_synthetic_feasible_instance_has_zero_slack_and_escapes():
    """A person 1.2 m in front walking at the drone: back off, no slack needed."""
    sm = np.zeros(32)
    sm[BLIND] = 1.0
    sm[[30, 31, 0, 1]] = 0.8
    free = np.full(32, np.inf)
    free[BLIND] = np.nan
    free[[31, 0]] = 1.2
    sol = OsqpSolver(S)
    p = pack(S, [0, 0], 0.0, [0, 0, 0], sm, BLIND, free, [1.2, 0.0], [-1.0, 0.0], True, 0.0, 0.0)
    r = _check(sol, p)
    assert r.z[-2] < 1e-5 and r.z[-1] < 1e-5
    assert r.z[0] < -0.6 and abs(r.z[1]) < 0.1  # backs away, straight


def test_view_rows_follow_the_object():
    """Object drifting left at 2 rad/s: the plan yaws left, within the view."""
    sm = np.zeros(32)
    sm[BLIND] = 1.0
    free = np.full(32, np.inf)
    free[BLIND] = np.nan
    sol = OsqpSolver(S)
    p = pack(S, [0, 0], 0.0, [0, 0, 0], sm, BLIND, free, [1.5, 0.3], [0.0, 3.0], True, 0.2, 2.0)
    r = _check(sol, p)
    assert r.z[2] > 1.0


@pytest.mark.parametrize("seed", [2, 3])
def test_warm_start_gives_same_answer_as_cold(seed):
    rng = np.random.default_rng(seed)
    ps = [random_params(rng) for _ in range(5)]
    warm = OsqpSolver(S)
    for p in ps:
        zw = warm.solve(p).z
        zc = OsqpSolver(S).solve(p).z
        np.testing.assert_allclose(zw[:3], zc[:3], atol=1e-2)  # OSQP tolerance, not exact


def test_layer_rows_take_their_bounds_from_the_parameters():
    """With constraints.layer_rows, row j of the velocity block is n_j . u_0 - s_obs <= vel_bound_j
    and u_0's yaw-rate box row is +-yaw_lim; without, neither exists (the yaw row's box is +-max)."""
    from catchme.mpc.qp import param_slices
    from catchme.policy.avoidance import SEGMENT_ANGLES
    on = S.replace(constraints={"layer_rows": True})
    lay, sl = layout(on), param_slices()
    p = np.zeros(N_PARAMS)
    p[sl["vel_bound"]] = np.linspace(0.1, 3.0, 32)
    p[sl["yaw_lim"]] = 1.25
    _, _, A, lo, up = (np.array(v) for v in build(on)(p))
    rows = lay.rows["velocity"]
    assert np.allclose(up[rows].ravel(), p[sl["vel_bound"]])
    assert np.allclose(A[rows, 0], np.cos(SEGMENT_ANGLES)) and np.allclose(A[rows, 1], np.sin(SEGMENT_ANGLES))
    s_vel = 3 * on.model.horizon
    assert np.allclose(A[rows, s_vel], -1.0) and np.allclose(A[rows, 3:s_vel], 0.0)
    assert np.allclose(A[rows, s_vel + 1:], 0.0)  # not the obstacle slack: its own
    assert up[2, 0] == pytest.approx(1.25) and lo[2, 0] == pytest.approx(-1.25)
    _, _, _, lo0, up0 = (np.array(v) for v in build(S)(p[:n_params(S)]))
    assert up0[2, 0] == pytest.approx(S.model.max_yaw_rate)
