"""Issue 13, item 2: every solver failure, of every kind (OSQP not solved, a
raising solver, garbage, NaN, the embedded C's failure status), falls back, is
counted, and reaches the episode record and the harness rows; the command's
speed bound is a norm and its yaw-rate bound holds, fallback included."""
import math

import numpy as np
import pytest

from catchme.eval.harness import SweepSettings, run_sweep
from catchme.eval.harness.policies import POLICIES, PolicyEntry, register_policy
from catchme.eval.harness.protocols import PROTOCOLS
from catchme.eval.harness.simhook import fallbacks
from catchme.eval.sim import run_episode
from catchme.eval.harness.simhook import scenario_for
from catchme.mpc import MpcPolicy, MpcSettings
from catchme.eval.studies.scenes import approach_scene


class Raising:
    def solve(self, params):
        raise RuntimeError("plug-in solver broke")


class Garbage:
    def solve(self, params):
        return "not a SolveResult"


class NanSolver:
    """Claims success and returns NaN."""

    def solve(self, params):
        from catchme.mpc.solver import SolveResult
        return SolveResult(np.full(32, np.nan), np.zeros(98), "solved", True, 1, 0.0)


class Fixed:
    """Always returns the command ``u`` (a plug-in solver over its bounds)."""

    def __init__(self, u):
        self.u = u

    def solve(self, params):
        from catchme.mpc.solver import SolveResult
        return SolveResult(np.r_[self.u, np.zeros(29)], np.zeros(98), "solved", True, 1, 0.0)


def c_failing():
    """The embedded C solver's adapter over a C that reports CMQP_NOT_OPTIMAL."""
    from catchme.codegen.policy_solver import NOT_OPTIMAL, CSolverAdapter
    from catchme.mpc.qp import layout

    class FakeC:
        def solve_params(self, p):
            return np.full(32, 0.3), NOT_OPTIMAL

    ad = object.__new__(CSolverAdapter)
    ad.c, ad.iters, ad.layout = FakeC(), 22, layout(MpcSettings())
    return ad


# Every kind of solver failure: name -> policy factory.
KINDS = {
    "osqp-not-solved": lambda: MpcPolicy(MpcSettings(solver={"osqp_max_iter": 1}), variant="avoid"),
    "raises": lambda: MpcPolicy(variant="avoid", solver=Raising()),
    "garbage": lambda: MpcPolicy(variant="avoid", solver=Garbage()),
    "nan": lambda: MpcPolicy(variant="avoid", solver=NanSolver()),
    "c-not-optimal": lambda: MpcPolicy(variant="avoid", solver=c_failing()),
}


@pytest.mark.parametrize("kind", KINDS)
def test_every_failure_kind_falls_back_is_counted_and_reaches_the_episode_record(kind):
    cell = PROTOCOLS["avoid-stop"].make_cells()[0]
    from dataclasses import replace

    pol = KINDS[kind]()
    tr = run_episode(replace(scenario_for(cell), duration=1.0), pol, 0, log_frames=False)
    n = len(tr.diagnostics)
    assert n == len(tr.frame_t) > 0
    assert all(d["fallback"] for d in tr.diagnostics)  # per step, in the episode record
    assert fallbacks(tr) == pol.fallbacks == n
    c = np.asarray(tr.commands, float)
    assert np.all(np.isfinite(c)) and np.all(np.hypot(c[:, 0], c[:, 1]) <= pol.settings.model.max_speed + 1e-9)
    assert np.all(c[:, 2] == 0.0)  # the fallback holds the yaw


@pytest.mark.parametrize("u, expect", [
    ((1.5, 1.5, 10.0), (1.5 / 2 ** 0.5, 1.5 / 2 ** 0.5, None)),  # norm scaled, direction kept; yaw at its bound
    ((-3.0, 0.0, -10.0), (-1.5, 0.0, None)),
    ((0.3, -0.4, 0.5), (0.3, -0.4, 0.5)),  # inside: untouched
])
def test_the_speed_bound_is_a_norm_and_the_yaw_rate_bound_holds(u, expect):
    # the bound itself, without the safety layer (its own tests: tests/test_mpc_safety.py)
    pol = MpcPolicy(MpcSettings().replace(safety={"enabled": False}), solver=Fixed(np.array(u)))
    cmd = pol.step(np.full((4, 8, 8), 2.0), 0.0, 0.0)
    m = pol.settings.model
    ex, ey, ez = expect
    assert (cmd.vx, cmd.vy) == pytest.approx((ex, ey), abs=1e-12)
    assert cmd.yaw_rate == pytest.approx(math.copysign(m.max_yaw_rate, u[2]) if ez is None else ez)
    assert math.hypot(cmd.vx, cmd.vy) <= m.max_speed + 1e-12 and not pol.used_fallback


def test_the_fallback_command_is_norm_bounded_too():
    from catchme.policy.settings import HeuristicSettings

    hs = HeuristicSettings.as_written(velocity={"escape_speed": 3.0})  # a decision faster than the MPC's bound
    pol = MpcPolicy(MpcSettings().replace(safety={"enabled": False}), variant="avoid", solver=Raising(),
                    heuristic_settings=hs)
    frames = np.full((4, 8, 8), np.nan)
    frames[0] = 0.4  # something close in front
    cmd = pol.step(frames, 0.0, 0.0)
    assert pol.used_fallback and pol.decision.speed == 3.0
    assert math.hypot(cmd.vx, cmd.vy) == pytest.approx(pol.settings.model.max_speed) and cmd.vx < 0


@pytest.mark.parametrize("solver", [Raising(), Garbage()], ids=["raises", "returns garbage"])
def test_a_failing_plugin_solver_falls_back_and_is_counted(solver):
    pol = MpcPolicy(variant="avoid", solver=solver)
    out = approach_scene(pol, speed=1.5)
    d = pol.diagnostics()
    assert d["fallback"] and d["fallbacks"] == len(out["sep"]) > 0
    assert str(d["solve_status"]).startswith(("raised: RuntimeError", "returned str"))
    cmds = np.asarray(out["cmds"], float)
    assert np.all(np.isfinite(cmds))
    assert np.max(np.hypot(cmds[:, 0], cmds[:, 1])) > 0.5  # the heuristic's escape, not a frozen drone


@pytest.mark.slow
def test_fallbacks_reach_the_harness_rows(tmp_path):
    names = {f"mpc-fail-{k}": k for k in KINDS}
    for name, kind in names.items():
        register_policy(name, PolicyEntry(lambda cell, kind=kind: KINDS[kind](), ("policy", "mpc")), replace=True)
    try:
        proto = PROTOCOLS["avoid-stop"]
        cells = [c for n in [*names, "avoid", "mpc"] for c in proto.make_cells(n) if c.cell == "v1.50"]
        res = run_sweep(cells, "sim", tmp_path, SweepSettings(runs=1, progress=False), executor="serial")
    finally:
        for name in names:
            POLICIES._objs.pop(name, None)
    rows = {r["policy"]: r for r in res.table.to_pylist()}
    for name in names:  # every kind falls back on its steps, and the row says so
        assert rows[name]["fallbacks"] > 0, name
    assert rows["mpc"]["fallbacks"] == 0
    assert rows["avoid"]["fallbacks"] is None  # the heuristic does not report fallbacks


def test_fallback_count_of_a_trajectory():
    cell = PROTOCOLS["avoid-stop"].make_cells()[0]
    sc = scenario_for(cell)
    from dataclasses import replace

    tr = run_episode(replace(sc, duration=1.0), MpcPolicy(MpcSettings(solver={"osqp_max_iter": 1}), variant="avoid"), 0,
                     log_frames=False)
    assert fallbacks(tr) == len(tr.diagnostics) == len(tr.frame_t)
    tr2 = run_episode(replace(sc, duration=1.0), MpcPolicy(variant="avoid"), 0, log_frames=False)
    assert fallbacks(tr2) == sum(bool(d["fallback"]) for d in tr2.diagnostics) < len(tr2.diagnostics)
