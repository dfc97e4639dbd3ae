"""Correct or flagged (issue 14, item 1), and no silent fallback (item 5).

After any sequence of calls, every valid call's x is within ``TOL`` of what
a cold solve of the same QP gives (its command error against a converged
OSQP is at most the cold solve's plus ``TOL``), or its status has a flag of
``CMQP_MAY_BE_WRONG``. The reproducers are the issue's findings: one call
with every q entry 1e5 in a recorded focus flight, a QP whose answer is
x = 0 right after a bad call, and extreme parameter vectors through
``cmqp_solve_params``.
"""
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from catchme.codegen.admm import osqp_reference
from catchme.codegen.emit import SolverSpec
from catchme.codegen.host import CSolver

INPUT_FIXED, CROSSED, NOT_CONVERGED, RESET, NOT_OPTIMAL, COLD = 1, 2, 4, 8, 16, 32
MAY_BE_WRONG = 31
# Within TOL (m/s, rad/s) of a cold solve's command error. Not 1e-2: without
# any bad call, warm starts alone put 14 of the 1553 recorded frames up to
# 0.039 above a cold solve (lag after a fast change; docs/codegen.md).
TOL = 0.05


@pytest.fixture(scope="module")
def mpc(tmp_path_factory):
    """The MPC's solver, a second copy that always starts cold, and a recorded
    focus flight (the shipped scenario: its walker circles the drone where its
    hover wanders)."""
    from catchme.codegen.mpc_source import mpc_problem
    from catchme.eval.studies.codegen_flights import record

    pr = mpc_problem()
    folder = tmp_path_factory.mktemp("cmqp_status")
    cs = CSolver(SolverSpec(pr), folder=folder)
    params = record((("focus", 0),))[0]
    ref = osqp_reference(pr.P, pr.A)
    q, l, u = pr.vectors(params)
    xs = np.array([ref(q[i], l[i], u[i])[0] for i in range(len(q))])
    return pr, cs, CSolver.load(folder), params, xs, ref


def cold_error(cold, q, l, u, xref, n_out):
    cold.reset()
    return np.abs(cold.solve(q, l, u)[0][:n_out] - xref[:n_out]).max()


def check(x, status, cold, qlu, xref, n_out):
    """The property: within TOL of a cold solve, or flagged. Returns the error."""
    err = np.abs(x[:n_out] - xref[:n_out]).max()
    assert status & MAY_BE_WRONG or err <= cold_error(cold, *qlu, xref, n_out) + TOL, \
        f"status {status}, error {err:.3g} vs cold {cold_error(cold, *qlu, xref, n_out):.3g}"
    return err


@pytest.mark.slow
def test_one_bad_q_call_does_not_poison_a_focus_flight(mpc):
    """The issue: every q entry 1e5 once made all following frames wrong (up to 2.32, status 0)."""
    pr, cs, cold, params, xs, _ = mpc
    q, l, u = pr.vectors(params)
    k = 40
    cs.reset()
    for i in range(k):
        cs.solve(q[i], l[i], u[i])
    _, st = cs.solve(np.full(pr.n, 1e5), l[k], u[k])
    assert st & INPUT_FIXED  # 1e5 is far outside q's range (|q| <= 241 over the parameter box)
    errs = [check(*cs.solve(q[i], l[i], u[i]), cold, (q[i], l[i], u[i]), xs[i], pr.n_out)
            for i in range(k + 1, len(q))]
    assert len(errs) > 300 and max(errs) < 0.15


BAD_CALLS = ("q+1e5", "q-1e5", "q nan", "l=u=1e5", "u -1e4", "crossed", "p corners", "p out of range")


def bad_call(cs, pr, kind, rng, base):
    """One bad call of ``kind`` on the QP of parameters ``base``; returns its status."""
    q, l, u = (np.array(a, dtype=float) for a in pr.vectors(base))
    if kind == "q+1e5":
        q[:] = 1e5
    elif kind == "q-1e5":
        q[:] = -1e5
    elif kind == "q nan":
        q[rng.choice(q.size, 5, replace=False)] = np.nan
    elif kind == "l=u=1e5":
        l[:] = u[:] = 1e5
    elif kind == "u -1e4":
        u[:] = -1e4
    elif kind == "crossed":
        l, u = u + 1.0, l - 1.0
    elif kind == "p corners":  # in range, but an extreme (often infeasible) QP
        return cs.solve_params(np.where(rng.uniform(size=pr.n_p) < 0.5, pr.p_lo, pr.p_hi))[1]
    else:
        return cs.solve_params(base + rng.normal(0, 3, pr.n_p) * (pr.p_hi - pr.p_lo))[1]
    return cs.solve(q, l, u)[1]


@pytest.mark.parametrize("kind", BAD_CALLS)
def test_trivial_qp_after_one_bad_call(mpc, kind):
    """The issue: x = 0 answered (1.5, 1.5, 3.49) with status 0 after one bad call."""
    pr, cs, cold, params, _, ref = mpc
    _, l, u = pr.vectors(pr.p_nominal)
    q = np.zeros(pr.n)
    x0 = ref(q, l, u)[0]
    assert np.abs(x0).max() < 1e-6  # the trivial QP: its answer is x = 0
    cs.reset()
    for p in params[:10]:
        cs.solve_params(p)
    bad_call(cs, pr, kind, np.random.default_rng(1), params[10])
    x, st = cs.solve(q, l, u)
    check(x, st, cold, (q, l, u), x0, pr.n)
    assert st & MAY_BE_WRONG or np.abs(x).max() < TOL


@pytest.mark.parametrize("kind", ["corners", "out of range", "uniform"])
def test_extreme_parameters_then_a_recorded_frame(mpc, kind):
    """The issue: 147 of 300 such trials returned status 0 on the next frame (error up to 2.23)."""
    pr, cs, cold, params, xs, _ = mpc
    rng = np.random.default_rng(2)
    for _ in range(100):
        i = int(rng.integers(5, len(params)))
        cs.reset()
        for j in range(i - 5, i):
            cs.solve_params(params[j])
        if kind == "corners":
            p = np.where(rng.uniform(size=pr.n_p) < 0.5, pr.p_lo, pr.p_hi)
        elif kind == "uniform":
            p = rng.uniform(pr.p_lo, pr.p_hi)
        else:
            p = params[i] + rng.normal(0, 3, pr.n_p) * (pr.p_hi - pr.p_lo)
        _, st_bad = cs.solve_params(p)
        if kind == "out of range":
            assert st_bad & INPUT_FIXED
        x, st = cs.solve_params(params[i])
        check(x, st, cold, pr.vectors(params[i]), xs[i], pr.n_out)


def adversarial_sequence(pr, params, rng, n):
    """(kind or None, index) calls: recorded frames in order, 30 % replaced by bad calls."""
    return [(str(rng.choice(BAD_CALLS)) if rng.uniform() < 0.3 else None, i % len(params)) for i in range(n)]


def test_generated_adversarial_sequence(mpc):
    pr, cs, cold, params, xs, _ = mpc
    rng = np.random.default_rng(3)
    cs.reset()
    n_valid = n_flagged = 0
    for kind, i in adversarial_sequence(pr, params, rng, 300):
        if kind:
            bad_call(cs, pr, kind, rng, params[i])
            continue
        x, st = cs.solve_params(params[i])
        check(x, st, cold, pr.vectors(params[i]), xs[i], pr.n_out)
        n_valid += 1
        n_flagged += bool(st & MAY_BE_WRONG)
    assert n_valid > 150 and n_flagged < n_valid  # flags are not blanket


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(bad=st.lists(st.sampled_from(BAD_CALLS), min_size=1, max_size=4),
       start=st.integers(0, 400), n_valid=st.integers(1, 6), seed=st.integers(0, 2 ** 16))
def test_property_bad_calls_then_valid_ones(mpc, bad, start, n_valid, seed):
    pr, cs, cold, params, xs, _ = mpc
    rng = np.random.default_rng(seed)
    cs.reset()
    for j in range(max(0, start - 3), start):
        cs.solve_params(params[j])
    for kind in bad:
        bad_call(cs, pr, kind, rng, params[start])
    for i in range(start, min(start + n_valid, len(params))):
        x, st_ = cs.solve_params(params[i])
        check(x, st_, cold, pr.vectors(params[i]), xs[i], pr.n_out)


def test_recorded_flight_is_in_range_and_not_flagged_not_optimal(mpc):
    pr, cs, _, params, _, _ = mpc
    cs.reset()
    sts = np.array([cs.solve_params(p)[1] for p in params])
    assert not np.any(sts & (INPUT_FIXED | CROSSED | RESET | NOT_OPTIMAL))
    assert np.count_nonzero(sts & COLD) <= 0.1 * len(sts)  # after the few not-converged frames only


@pytest.mark.slow
@pytest.mark.parametrize("entry,value,flagged", [
    ("q", 1e5, True), ("q", -1e5, True), ("q", "hi", False), ("q", "lo", False),
    ("u obstacle", np.inf, True),   # obstacle rows are finite over the parameter box
    ("u view", np.inf, False),      # view rows are infinite when nothing is in view
    ("u view", -1e5, True),      # ranges are hulls: +1e5 there is as harmless as +inf
])
def test_input_ranges(mpc, entry, value, flagged):
    from catchme.codegen.safety import input_ranges
    pr, cs, *_ = mpc
    rng = input_ranges(pr)
    q, l, u = (np.array(a) for a in pr.vectors(pr.p_nominal))
    if entry == "q":
        q[0] = rng["q_hi"][0] if value == "hi" else rng["q_lo"][0] if value == "lo" else value
    else:
        u[pr.row_blocks[entry.split()[1]].start + 1] = value
    cs.reset()
    assert bool(cs.solve(q, l, u)[1] & INPUT_FIXED) == flagged


def test_dual_residual_bound_holds_and_is_the_cs(mpc):
    """The step bound is >= the exact dual residual, and the C reports the same bound."""
    from catchme.codegen.admm import Admm
    from catchme.codegen.safety import dual_residual, dual_residual_bound
    pr, cs, _, params, _, _ = mpc
    adm = Admm.setup(pr.P, pr.A, np.asarray(cs.meta["rho_rows"]), cs.meta["iters"])
    q, l, u = pr.vectors(params)
    warm = None
    cs.reset()
    for i in range(0, 200, 7):
        _, s0 = adm.run(q[i], l[i], u[i], warm=warm, iters=adm.iters - 1)
        _, warm = adm.run(q[i], l[i], u[i], warm=s0, iters=1)
        cs.reset()
        cs.solve(q[i], l[i], u[i])
        b = dual_residual_bound(adm, s0, warm) if i else None
        if b is not None:
            assert dual_residual(adm, q[i], warm) <= b * (1 + 1e-9) + 1e-9
        _, s0c = adm.run(q[i], l[i], u[i], iters=adm.iters - 1)
        _, s1c = adm.run(q[i], l[i], u[i], warm=s0c, iters=1)
        assert cs.last_dual_residual == pytest.approx(dual_residual_bound(adm, s0c, s1c), rel=0.05, abs=1e-2)


@pytest.mark.parametrize("status,ok", [(0, True), (COLD, True), (NOT_CONVERGED, True), (INPUT_FIXED, True),
                                       (NOT_OPTIMAL, False), (RESET, False), (NOT_OPTIMAL | COLD, False)])
def test_adapter_falls_back_on_the_failure_flags(status, ok):
    from catchme.codegen.policy_solver import CSolverAdapter

    class Fake:
        def solve_params(self, p):
            return np.zeros(32), status

    from catchme.mpc.qp import layout
    from catchme.mpc.settings import MpcSettings
    ad = object.__new__(CSolverAdapter)
    ad.c, ad.iters, ad.layout = Fake(), 20, layout(MpcSettings())
    res = ad.solve(np.zeros(89))
    assert res.ok is ok
    assert res.status == "solved" if status == 0 else "solved" not in res.status


# Item 5: no silent fallback to the test QP.

def test_unknown_problem_is_an_error():
    from catchme.codegen.problem import get_problem
    with pytest.raises(ValueError, match="unknown problem 'auto'; choose one of mpc, test"):
        get_problem("auto")


def test_failing_mpc_build_names_its_cause(monkeypatch, capsys):
    import catchme.codegen.problem as problem
    from catchme.eval.cli import main

    def broken():
        raise ImportError("no module named catchme.mpc.qp")

    monkeypatch.setattr(problem, "mpc_problem", broken)
    with pytest.raises(problem.ProblemError, match="cannot build the MPC's QP.*ImportError: no module named catchme.mpc.qp"):
        problem.get_problem("mpc")
    assert main(["codegen", "--out", "unused-folder"]) == 1
    err = capsys.readouterr().err
    assert "ImportError: no module named catchme.mpc.qp" in err and "Traceback" not in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("argv", [["codegen", "--problem", "auto", "--out", "x"], ["codegen", "--iters", "-5", "--out", "x"]])
def test_cli_rejects_bad_arguments(argv):
    from catchme.eval.cli import main
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2


def test_no_import_cycle():
    """catchme.codegen.mpc_source and catchme.codegen.qpproblem load without catchme.codegen.problem."""
    code = ("import sys, catchme.codegen.mpc_source, catchme.codegen.qpproblem; "
            "assert 'catchme.codegen.problem' not in sys.modules, 'mpc_source imports problem'")
    subprocess.run([sys.executable, "-c", code], check=True)


def _moved(pr, p, f):
    """``p`` moved by ``f`` of every parameter's range width, each toward its farther bound."""
    w = pr.p_hi - pr.p_lo
    up = (pr.p_hi - p) >= (p - pr.p_lo)
    return np.where(w > 0, np.where(up, p + f * w, p - f * w), p)


def test_the_jump_bound_is_the_headers():
    from pathlib import Path

    from catchme.codegen.emit import C_DIR, JUMP_MAX
    assert f"#define CMQP_JUMP_MAX {JUMP_MAX}f" in Path(C_DIR / "cmqp.h").read_text()


def test_recorded_steps_move_less_than_the_jump_bound(mpc):
    """Consecutive recorded parameter vectors never trip the cold start
    (docs/codegen.md: at most 0.131 on the six recorded frame sets)."""
    from catchme.codegen.emit import JUMP_MAX, parameter_jump
    pr, _, _, params, _, _ = mpc
    moves = [parameter_jump(pr, params[i - 1], params[i]) for i in range(1, len(params))]
    assert max(moves) < JUMP_MAX, max(moves)


@pytest.mark.parametrize("f, cold", [(0.0, False), (0.15, False), (0.19, False), (0.21, True), (0.4, True)])
def test_a_parameter_vector_far_from_the_last_starts_cold(mpc, f, cold):
    """cmqp_solve_params starts cold (32) when the mean move from the last
    call's parameter vector, in range widths, is above CMQP_JUMP_MAX (0.2),
    after a converged call (status 0: no other rule restarts)."""
    from catchme.codegen.emit import parameter_jump
    pr, cs, _, params, _, _ = mpc
    for i in range(100, len(params)):
        cs.reset()
        cs.solve_params(params[i - 1])
        _, st0 = cs.solve_params(params[i])
        if st0 == 0:
            break
    p = _moved(pr, params[i], f)
    assert abs(parameter_jump(pr, params[i], p) - f) < 1e-9 * (1 + f) or f == 0.0
    _, st = cs.solve_params(p)
    assert bool(st & COLD) == cold, st
