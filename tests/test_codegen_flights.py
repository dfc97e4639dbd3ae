"""The generated C solver on QP instances recorded from simulated flights
(:mod:`catchme.eval.studies.codegen_flights`), and flying in the simulator
(``MpcPolicy(solver=CSolverAdapter(settings))``)."""
from pathlib import Path

import numpy as np
import pytest

from catchme.codegen.policy_solver import CSolverAdapter
from catchme.eval.sim import run_episode, scenario
from catchme.eval.studies.codegen_flights import SCENARIOS, _variant, record
from catchme.mpc.policy import MpcPolicy
from catchme.mpc.settings import MpcSettings
from catchme.policy.frames import FRAME_PERIOD
# C at EQUIV_ITERS vs the policy's OSQP (eps 1e-5), |du| over the commands (m/s, rad/s):
# 99 % within TOL_CMD; all within TOL_CMD_MAX (frames with an active view slack
# converge slowly: one needs about 3000 iterations, see docs/codegen.md).
TOL_CMD, TOL_CMD_MAX = 1e-2, 1.0
EQUIV_ITERS = 1000   # 400 sufficed before w_dr 2.0 (p99 3.7e-2 with it; 1000: 3.6e-3)
TOL_ITER = 1e-3      # C (float32) vs the numpy iteration (float64) as flown, max over the commands


@pytest.fixture(scope="module")
def flights():
    return record()


@pytest.fixture(scope="module")
def csolver(tmp_path_factory):
    return CSolverAdapter(MpcSettings(), cache_dir=tmp_path_factory.mktemp("cmqp_cache"))


def _sequence(solver, params, episode, osqp=None):
    """Commands solved in order, warm-started within an episode (cold at each start)."""
    out, ref = [], []
    for i, p in enumerate(params):
        if i == 0 or episode[i] != episode[i - 1]:
            solver.reset()
        out.append(solver.solve(p).z[:3])
        if osqp is not None:
            ref.append(osqp.solve(p).z[:3])
    return np.array(out), np.array(ref)


@pytest.mark.slow
def test_recorded_enough_instances(flights):
    params, episode, _ = flights
    assert len(params) >= 1000 and params.shape[1] == 89
    assert np.all(np.isfinite(params))


@pytest.mark.slow
def test_c_agrees_with_osqp_on_recorded_instances(flights, csolver):
    """The C (float32, warm-started in flight order) vs the policy's OSQP solve."""
    from catchme.mpc.solver import OsqpSolver
    params, episode, _ = flights
    csolver.set_iters(EQUIV_ITERS)
    try:
        xc, xo = _sequence(csolver, params, episode, OsqpSolver(MpcSettings()))
    finally:
        csolver.set_iters(int(csolver.c.meta["iters"]))
    err = np.abs(xc - xo).max(axis=1)
    msg = f"worst {err.max():.2e} at {int(err.argmax())}, p99 {np.percentile(err, 99):.2e}"
    assert np.percentile(err, 99) < TOL_CMD and err.max() < TOL_CMD_MAX, msg


@pytest.mark.slow
def test_c_is_the_iteration_as_flown(flights, csolver):
    """At the flown iteration count, the C equals the numpy float64 ADMM
    (started cold where the C did: a new flight, or its CMQP_COLD_START 32)."""
    from catchme.codegen.admm import Admm
    from catchme.codegen.mpc_source import mpc_problem
    params, episode, _ = flights
    pr = mpc_problem(MpcSettings())
    adm = Admm.setup(pr.P, pr.A, np.asarray(csolver.c.meta["rho_rows"]), csolver.iters)
    q, l, u = pr.vectors(params)
    xc, cold = [], []
    for i, p in enumerate(params):
        if i == 0 or episode[i] != episode[i - 1]:
            csolver.reset()
        x, st = csolver.c.solve_params(p)
        xc.append(x[:3])
        cold.append(bool(st & 32))
    warm, worst = None, 0.0
    for i in range(len(params)):
        warm = None if i == 0 or episode[i] != episode[i - 1] or cold[i] else warm
        x, warm = adm.run(q[i], l[i], u[i], warm=warm)
        worst = max(worst, float(np.abs(x[:3] - xc[i]).max()))
    assert worst < TOL_ITER


def test_policy_flies_the_c_solver(csolver):
    pol = MpcPolicy(solver=csolver)
    for k in range(5):
        cmd = pol.step(np.full((4, 8, 8), 1.5), 0.0, k * FRAME_PERIOD)
        assert all(np.isfinite(cmd.as_array()))
    d = pol.diagnostics()
    assert d["fallbacks"] == 0 and d["solve_iterations"] == csolver.iters
    assert d["solve_status"] in ("solved", "not converged")


@pytest.mark.slow
def test_c_solver_build_is_cached(monkeypatch, tmp_path):
    monkeypatch.setenv("CATCHME_CODEGEN_CACHE", str(tmp_path))
    first = CSolverAdapter(MpcSettings())
    assert Path(first.folder).parent == tmp_path
    assert CSolverAdapter(MpcSettings()).folder == first.folder  # cached build
    assert isinstance(MpcPolicy(variant="avoid", solver=first).solver, CSolverAdapter)


@pytest.mark.slow
@pytest.mark.parametrize("name,seed", [("avoid-wall", 2), ("avoid-stop", 3), ("focus", 1)])
def test_closed_loop_outcome_agrees(name, seed, csolver):
    sc = scenario.load(str(SCENARIOS / f"{name}.toml"))
    runs = {}
    for key, solver in (("osqp", "osqp"), ("c", csolver)):
        if key == "c":
            csolver.reset()
        pol = MpcPolicy(variant=_variant(sc), solver=solver)
        runs[key] = (run_episode(sc, pol, seed, log_frames=False), pol.fallbacks)
    (to, fo), (tc, fc) = runs["osqp"], runs["c"]
    assert tc.outcome == to.outcome
    assert fc == 0
    assert len(tc.commands) == len(to.commands)
