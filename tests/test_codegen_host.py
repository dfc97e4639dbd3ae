"""The generated C solver on the host (gcc shared library + ctypes)."""
import numpy as np
import pytest

from catchme.codegen.admm import osqp_reference
from catchme.codegen.emit import SolverSpec
from catchme.codegen.host import CSolver
from catchme.codegen.problem import sample_problem
from catchme.codegen.safety import input_ranges

TOL_REF = 1e-4   # C float32 vs the same iteration in numpy float64
TOL_OSQP = 1e-3  # C at 200 iterations vs OSQP converged to 1e-9, max over x


@pytest.fixture(scope="module")
def setup():
    pr = sample_problem()
    spec = SolverSpec(pr, iters=25)
    adm = spec.admm()
    return pr, adm, CSolver(spec, adm=adm)


@pytest.mark.slow
def test_shape_like_the_mpc(setup):
    pr, _, cs = setup
    assert (pr.n, pr.m, pr.n_p) == (30, 70, 16)
    assert cs.meta["iters"] == 25


def test_matches_the_python_iteration(setup):
    pr, adm, cs = setup
    q, l, u = pr.vectors(pr.sample(np.random.default_rng(3), 200))
    cs.set_iters(25)
    cs.reset()
    warm = None
    for i in range(200):
        x, st = cs.solve(q[i], l[i], u[i])
        if st & 32:  # the C discarded its warm start (after a flagged call): so does the model
            warm = None
        xp, warm = adm.run(q[i], l[i], u[i], warm=warm)
        assert np.abs(x - xp).max() < TOL_REF


@pytest.mark.slow
def test_agrees_with_osqp_on_1000_instances(setup):
    pr, _, cs = setup
    params = pr.sample(np.random.default_rng(4), 1000)
    q, l, u = pr.vectors(params)
    ref = osqp_reference(pr.P, pr.A)
    cs.set_iters(200)
    errs = []
    for i in range(1000):
        xo, st_o = ref(q[i], l[i], u[i])
        assert st_o == 1
        x, st = (cs.solve_params(params[i]) if i % 2 else cs.solve(q[i], l[i], u[i]))
        # unrelated instances: cmqp_solve_params may start cold on the jump
        # from the last parameter vector (32, information only); no other flag
        assert st in (0, 32)
        errs.append(np.abs(x - xo).max())
    cs.set_iters(25)
    assert max(errs) < TOL_OSQP, f"worst {max(errs):.2e}"


def test_warm_start_helps(setup):
    pr, _, cs = setup
    q, l, u = pr.vectors(pr.sample(np.random.default_rng(5), 1))
    xo, _ = osqp_reference(pr.P, pr.A)(q, l, u)
    cs.set_iters(10)
    cs.reset()
    cold = np.abs(cs.solve(q, l, u)[0] - xo).max()
    for _ in range(5):
        warm = np.abs(cs.solve(q, l, u)[0] - xo).max()
    cs.set_iters(25)
    assert warm < cold / 10


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e12, -1e12])
def test_bad_inputs_give_finite_bounded_x_and_a_status(setup, bad):
    pr, _, cs = setup
    q, l, u = pr.vectors(pr.sample(np.random.default_rng(6), 1))
    rng = np.random.default_rng(7)
    box = np.abs(pr.A[: pr.n]).sum(axis=1)  # the first n rows are the command box
    hi = u[: pr.n] / box
    ranges = input_ranges(pr)
    for target in ("q", "l", "u", "all"):
        qq, ll, uu = q.copy(), l.copy(), u.copy()
        legit = True
        for name, v in (("q", qq), ("l", ll), ("u", uu)):
            if target in (name, "all"):
                k = rng.choice(v.size, 5, replace=False)
                v[k] = bad
                side = ranges[f"{name}_hi"] if bad > 0 else ranges[f"{name}_lo"]
                legit &= name != "q" and bool(np.all(np.abs(side[k]) >= 1e30)) and (bad > 0) == (name == "u")
        x, st = cs.solve(qq, ll, uu)
        assert np.all(np.isfinite(x))
        assert np.all(np.abs(x) <= hi * (1 + 1e-6)), "outside the command box"
        # An infinite bound is legal only where its documented range is infinite.
        assert (st & ~(4 | 32) == 0) if legit else st & 1
    p = pr.sample(rng, 1)[0]
    p[[0, 3, 8]] = bad
    x, st = cs.solve_params(p)
    assert np.all(np.isfinite(x)) and np.all(np.abs(x) <= hi * (1 + 1e-6)) and st & 1
    cs.reset()
    assert cs.solve(q, l, u)[1] in (0, 4)  # recovers
