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
    assert convergence.ITERS == SolverSpec.iters == 26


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

