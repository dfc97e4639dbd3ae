"""How often the MPC step's solver ends NOT_CONVERGED on recorded frames
(codegen/convergence.py; docs/codegen.md, "NOT_CONVERGED on recorded frames")."""
import numpy as np
import pytest

from catchme.codegen import convergence
from catchme.codegen.emit import SolverSpec
from catchme.codegen.mpc_source import RHO


@pytest.fixture(scope="module")
def bench_set():
    """The bench's 300 recorded steps (seed 3, the first ten runs): the C step's
    parameter vectors and NOT_CONVERGED rate."""
    from catchme.eval.data import recordings as R
    if R.data_root() is None:
        pytest.skip("the recordings are needed")
    runs = [R.load_run(n) for n in R.list_runs()][:convergence.N_FIT_RUNS]
    return convergence.recorded_params(iter(runs), 300, seed=3)


def test_the_shipped_iterations_are_the_ones_measured():
    assert convergence.ITERS == SolverSpec.iters == 30


def test_the_cli_and_the_bench_default_to_the_shipped_count():
    import argparse
    import inspect
    from catchme.codegen import bench
    from catchme.eval.cli import codegen as cli
    ap = argparse.ArgumentParser()
    cli.register(ap.add_subparsers())
    assert ap.parse_args(["codegen"]).iters == SolverSpec.iters
    assert inspect.signature(bench.run).parameters["iters"].default == SolverSpec.iters


def test_the_model_converges_more_often_at_the_shipped_count(bench_set):
    """The float32 model on the C step's vectors: at the shipped count, below
    5 % of the steps and at least a point below its rate at 22 iterations
    (the count before the cheaper iteration)."""
    params, _ = bench_set
    rate = convergence.model_rates(params, RHO, convergence.ITERS)["not_converged"]
    at_22 = convergence.model_rates(params, RHO, 22)["not_converged"]
    assert rate < 0.05 and rate <= at_22 - 0.01, (rate, at_22)


def test_the_c_step_converges_on_most_bench_steps(bench_set):
    _, c_rate = bench_set
    assert c_rate < 0.05, c_rate


#: (index, the index it takes its value from) in the MPC's time-shifted warm
#: start (horizon 10: commands 0-29, slacks 30-31; rows: box 0-29, slacks
#: 30-31, budget steps 0, 1, 2 at 32, 40, 48, obstacle 56-87, view 88-97)
XMAP = [(0, 3), (2, 5), (3, 6), (26, 29), (27, 27), (29, 29), (30, 30), (31, 31)]
ROWMAP = [(0, 3), (26, 29), (27, 27), (29, 29), (30, 30), (31, 31), (32, 40), (39, 47), (40, 48), (47, 55),
          (48, 48), (55, 55), (56, 56), (87, 87), (88, 88), (97, 97)]


@pytest.mark.parametrize("which, i, src", [("x", *e) for e in XMAP] + [("rows", *e) for e in ROWMAP])
def test_shift_maps_take_the_next_stage(which, i, src):
    from catchme.codegen.mpc_source import shift_maps
    xmap, rowmap = shift_maps()
    assert (xmap if which == "x" else rowmap)[i] == src


def test_shifted_keeps_the_values_in_original_units():
    from catchme.codegen.admm import Admm
    from catchme.codegen.mpc_source import mpc_problem, shift_maps
    pr = mpc_problem()
    adm = Admm.setup(pr.P, pr.A, pr.rho_rows(*RHO), 22)
    xmap, rowmap = shift_maps()
    rng = np.random.default_rng(0)
    warm = tuple(rng.normal(size=k) for k in (pr.n, pr.m, pr.m))
    xs, zs, ys = adm.shifted(warm, xmap, rowmap)
    x, z, y = warm
    assert np.allclose(adm.D * xs, (adm.D * x)[xmap])
    assert np.allclose(zs / adm.E, (z / adm.E)[rowmap])
    assert np.allclose(adm.E * ys, (adm.E * y)[rowmap])


def test_the_shifted_warm_start_changes_little(bench_set):
    """The time-shift acts (other iterates) but moves the bench's NOT_CONVERGED
    rate by less than a point (measured: 1.7 against 2.0 %; on the six sets
    lower on two, higher on two, docs/codegen.md): the warm start's x enters
    only through sigma x (1e-6), and the obstacle and view rows, where a shift
    would matter, have no next step."""
    params, _ = bench_set
    plain = convergence.model_rates(params, RHO, convergence.ITERS)
    shifted = convergence.model_rates(params, RHO, convergence.ITERS, shift=True)
    assert shifted["err_p95"] != plain["err_p95"]
    assert abs(shifted["not_converged"] - plain["not_converged"]) < 0.01


def test_the_jump_bound_separates_recorded_steps_from_extreme_vectors(bench_set):
    from catchme.codegen.emit import JUMP_MAX
    mv = convergence.parameter_moves({"bench": bench_set}, n_extreme=60)
    assert mv["bench"] < JUMP_MAX < mv["extreme"], mv
