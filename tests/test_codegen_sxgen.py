"""The generated iteration's algebra (codegen/sxgen.py): factored products
and the clamps of always-infinite bounds it leaves out."""
import casadi as ca
import numpy as np
import pytest

from catchme.codegen import safety, sxgen
from catchme.codegen.admm import Admm
from catchme.codegen.mpc_source import mpc_problem
from catchme.codegen.problem import sample_problem

ANG = np.linspace(0, 2 * np.pi, 16, endpoint=False)
PX, PY = np.array([0.3, 0.2, 0.1]), np.array([0.5, 0.4, 0.2])
SIGNS = np.array([[sx, sy, sr] for sx in (1, -1) for sy in (1, -1) for sr in (1, -1)], float)


def _obstacle():  # 16 directions of one predicted position (3 x, 3 y commands) minus the slack
    return np.hstack([np.cos(ANG)[:, None] * PX, np.sin(ANG)[:, None] * PY, -np.ones((16, 1))])


@pytest.mark.parametrize("name, sub, directions", [
    ("obstacle rows: x columns along the cosines, y along the sines, the slack", _obstacle(), 3),
    ("budget rows: 8 sign patterns of (vx, vy, r) terms", np.hstack([SIGNS[:, :1] * PX, SIGNS[:, 1:2] * PY,
                                                                       SIGNS[:, 2:]]), 3),
    ("a view step: the same yaw, the slack with both signs", np.array([[0.1, 0.2, 1.0], [0.1, 0.2, -1.0]]), 2),
    ("two parallel columns", np.array([[1.0, -2.0], [2.0, -4.0], [3.0, -6.0]]), 1),
    ("no column repeats a direction", np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 0.0]]), None),
])
def test_column_factors(name, sub, directions):
    cf = sxgen.column_factors(sub)
    if directions is None:
        assert cf is None, name
        return
    L, R = cf
    assert L.shape == (sub.shape[0], directions), name
    assert np.abs(L @ R - sub).max() <= 1e-12 * np.abs(sub).max(), name
    assert ((R != 0).sum(axis=0) == 1).all(), name  # one multiply per column
    assert np.allclose(np.abs(L).max(axis=0), 1.0), name


@pytest.fixture(scope="module", params=["mpc", "test"])
def qp(request):
    pr = mpc_problem() if request.param == "mpc" else sample_problem()
    adm = Admm.setup(pr.P, pr.A, pr.rho_rows(*pr.rho) if pr.rho else 0.1, 22)
    return request.param, pr, adm


def _macs(M):
    groups, rest = sxgen.factor_rows(M)
    return int((rest != 0).sum() + sum((L != 0).sum() + (R != 0).sum() for _, _, L, R in groups))


#: multiply-adds of one product with the scaled A: the rows as they are, and
#: through the factored groups (the SVD's factors alone, round-off included, gave 402 for the MPC)
MACS = {"mpc": (734, 298), "test": (None, 169)}


def test_factored_products_are_exact_and_cheaper(qp):
    name, pr, adm = qp
    As = adm.As
    dense, factored = MACS[name]
    if dense is not None:
        assert (As != 0).sum() == dense
    assert _macs(As) <= factored
    for _, _, L, R in sxgen.factor_rows(As)[0]:  # no round-off of a structural zero left to multiply
        for F in (L, R):
            nz = np.abs(F[F != 0])
            assert nz.min() > 1e-9 * nz.max()
    rng = np.random.default_rng(0)
    v, w = rng.normal(size=As.shape[1]), rng.normal(size=As.shape[0])
    xs, ys = ca.SX.sym("x", As.shape[1]), ca.SX.sym("y", As.shape[0])
    f = ca.Function("f", [xs, ys], [sxgen.matvec(As, xs), sxgen.matvec(As, ys, transpose=True)])
    a, b = (np.asarray(o).ravel() for o in f(v, w))
    assert np.abs(a - As @ v).max() < 1e-12 and np.abs(b - As.T @ w).max() < 1e-12


#: rows whose lower / upper bound is always infinite, per QP (mpc: budget and
#: obstacle rows and every other view row below, the slacks and the other view rows above)
SIDES = {"mpc": (list(range(32, 88)) + [89, 91, 93, 95, 97], [30, 31, 88, 90, 92, 94, 96]),
         "test": (36, 4)}


def test_infinite_sides(qp):
    name, pr, adm = qp
    lo_inf, hi_inf = sxgen.infinite_sides(safety.input_ranges(pr))
    want_lo, want_hi = SIDES[name]
    if isinstance(want_lo, int):
        assert (lo_inf.sum(), hi_inf.sum()) == (want_lo, want_hi)
    else:
        assert list(np.flatnonzero(lo_inf)) == want_lo and list(np.flatnonzero(hi_inf)) == want_hi
    assert not (lo_inf & hi_inf).any()
    # every sampled QP has exactly those sides infinite
    _, l, u = pr.vectors(pr.sample(np.random.default_rng(1), 50))
    assert (l[:, lo_inf] <= -1e20).all() and (u[:, hi_inf] >= 1e20).all()
    # the z-update clamps only the other sides: one fmax/fmin less per infinite side
    ops = 0
    for f in sxgen.iteration(adm, (lo_inf, hi_inf)):
        ops += sum(f.instruction_id(i) in (ca.OP_FMAX, ca.OP_FMIN) for i in range(f.n_instructions()))
    assert ops == 2 * pr.m - lo_inf.sum() - hi_inf.sum()


@pytest.mark.parametrize("lo_inf, hi_inf", [(None, None), ([1, 0, 0, 0], [0, 0, 1, 0]), ([1, 1, 0, 0], [0, 0, 1, 1])])
def test_clamp_equals_the_full_clamp_where_a_side_is_infinite(lo_inf, hi_inf):
    lo_m = None if lo_inf is None else np.array(lo_inf, bool)
    hi_m = None if hi_inf is None else np.array(hi_inf, bool)
    lo = np.where(lo_m if lo_m is not None else False, -1e30, [-1.0, -0.5, 0.0, -2.0])
    hi = np.where(hi_m if hi_m is not None else False, 1e30, [1.0, 0.5, 2.0, 0.0])
    v, a, b = ca.SX.sym("v", 4), ca.SX.sym("l", 4), ca.SX.sym("u", 4)
    f = ca.Function("f", [v, a, b], [sxgen.clamp(v, a, b, lo_m, hi_m)])
    for x in np.random.default_rng(2).normal(scale=3.0, size=(20, 4)):
        assert np.array_equal(np.asarray(f(x, lo, hi)).ravel(), np.minimum(np.maximum(x, lo), hi))
