"""Issue 13, item 2 (in part): every solver failure falls back, is counted,
and reaches the episode record and the harness rows."""
import math

import numpy as np
import pytest

from eval.harness import SweepSettings, run_sweep
from eval.harness.policies import POLICIES, PolicyEntry, register_policy
from eval.harness.protocols import PROTOCOLS
from eval.harness.simhook import fallbacks
from eval.sim import run_episode
from eval.harness.simhook import scenario_for
from mpc import MpcPolicy, MpcSettings
from eval.scenes import approach_scene


class Raising:
    def solve(self, params):
        raise RuntimeError("plug-in solver broke")


class Garbage:
    def solve(self, params):
        return "not a SolveResult"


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


def test_fallbacks_reach_the_harness_rows(tmp_path):
    register_policy("mpc-starved", PolicyEntry(
        lambda cell: MpcPolicy(MpcSettings(solver={"osqp_max_iter": 1}), variant="avoid"), ("policy", "mpc")), replace=True)
    try:
        proto = PROTOCOLS["avoid-stop"]
        cells = [c for c in proto.make_cells("mpc-starved") + proto.make_cells("avoid") if c.cell == "v1.50"]
        res = run_sweep(cells, "sim", tmp_path, SweepSettings(runs=1, progress=False), executor="serial")
    finally:
        POLICIES._objs.pop("mpc-starved", None)
    rows = {r["policy"]: r for r in res.table.to_pylist()}
    assert rows["mpc-starved"]["fallbacks"] > 0  # 1 OSQP iteration never solves: every step falls back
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
