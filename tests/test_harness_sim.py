"""The harness wired to the real simulator (eval/harness/simhook.py)."""
import math
import textwrap
from pathlib import Path

import pytest

from catchme.eval.harness import LocalExecutor, DaskExecutor, PROTOCOLS, SweepSettings, all_cells, comparable_rows, run_sweep
from catchme.eval.sim import calibration
from catchme.eval.harness import simhook
from catchme.eval.harness.protocols import Cell
from catchme.eval.sim import Scenario, run_episode
from killresume import kill_midway_then_resume


from catchme.eval.harness.protocols import variant_of


def short(cell, duration):
    return Cell(cell.protocol, cell.cell, cell.policy, {**cell.params, "duration": duration})


@pytest.mark.parametrize("pid", list(PROTOCOLS))
def test_every_cell_builds_a_scenario_and_policy(pid):
    for cell in PROTOCOLS[pid].make_cells(extended=True):
        sc = simhook.scenario_for(cell)
        assert isinstance(sc, Scenario) and sc.name == Path(cell.scenario).stem  # a shipped name or a file
        p = cell.params
        opts = sc.people[0].options
        if pid == "focus":  # a calibrated speed replaces the cell's; a lateral acceleration caps it
            vals = calibration.values()
            a = vals.get("circle_lateral_accel", math.inf)
            assert opts["circle_radius"] == p["radius"]
            assert opts["speed"] == pytest.approx(min(vals.get("circle_speed", p["speed"]),
                                                      math.sqrt(a * p["radius"])))
        if "approach_speed" in p:
            assert opts["speed"] == p["approach_speed"]
        if "duration" in p:
            assert sc.duration == p["duration"]
        if "pursuer_speed" in p:
            assert opts["mean_speed"] == p["pursuer_speed"]
        assert simhook.policy_for(cell).variant.value == variant_of(cell.policy)
        assert simhook.wired(cell) == (True, "")


def test_calibration_reaches_the_people():
    cell = PROTOCOLS["open-space"].make_cells()[0]
    sc = simhook.scenario_for(cell, {"chaser_reaction": 0.9, "chaser_accel": 2.0})
    assert sc.people[0].params.reaction == 0.9 and sc.people[0].params.accel == 2.0
    focus = simhook.scenario_for(PROTOCOLS["focus"].make_cells()[0], {"circle_reversal_interval": 7.0})
    assert focus.people[0].options["reversal_interval"] == 7.0


def test_unknown_policy_and_lazy_mpc():
    cell = PROTOCOLS["maze"].make_cells()[0]
    with pytest.raises(KeyError, match="unknown policy"):
        simhook.policy_for(cell.with_policy("nope"))
    try:
        pol = simhook.policy_for(cell.with_policy("mpc-avoid"))
    except NotImplementedError:
        pytest.skip("mpc not importable here")
    assert hasattr(pol, "step")


@pytest.mark.parametrize("protocol, reading", [("focus", "as_python_controller"), ("open-space", "as_flown"),
                                               ("avoid-stop", "as_flown")])
def test_mpc_flies_the_protocols_reading(protocol, reading):
    """Like for like: the harness's MPC perceives and leaves FOCUS as the
    ``thesis`` policy of the protocol does; ``mpc-written`` keeps the prose's."""
    from catchme.eval.harness.policies import entry_for
    from catchme.policy import HeuristicSettings

    cell = PROTOCOLS[protocol].make_cells()[0].with_policy("mpc")
    assert PROTOCOLS[protocol].reading == reading
    assert entry_for(cell).settings_for(cell)["perception"] == reading
    pol = simhook.policy_for(cell)
    rows = tuple(pol.settings.perception_rows)
    assert pol.heuristic_settings == getattr(HeuristicSettings, reading)(histogram={"rows": rows})
    assert simhook.policy_for(cell.with_policy("mpc-written")).perception_reading == "as_written"
    assert entry_for(cell.with_policy("mpc-c")).settings_for(cell)["perception"] == "as_flown"  # the C step's


def _episode(cell, seed):
    tr = run_episode(simhook.scenario_for(cell), simhook.policy_for(cell), seed, log_frames=False)
    return tr, simhook.outcome_from(tr, cell)


def test_detection_outcome_on_a_real_episode():
    cell = PROTOCOLS["detection"].make_cells()[0]
    tr, out = _episode(cell, 12345)
    assert out["outcome"] in {"detected", "false_detection", "caught", "missed"}
    if out["success"]:
        k = next(k for k, d in enumerate(tr.diagnostics) if d["state"] == "focus")
        assert tr.frame_t[k] == out["detect_time"] < tr.flight_time
        assert simhook._in_view(tr, tr.diagnostics[k], k)


def test_focus_outcomes_on_real_episodes():
    # The prose reading's planar detector: as flown, the range-only detector
    # never sees a person circling at a constant radius (docs/reproduction.md).
    cells = {c.cell: short(c, 6.0) for c in PROTOCOLS["focus"].make_cells("focus-written")}
    _, far = _episode(cells["r3.0"], 1)
    # the fitted walker wanders (and walks in from outside), so it may be seen and lost
    assert far["outcome"] in {"never_detected", "lost"} and not far["success"]
    tr, near = _episode(cells["r2.0"], 1)
    assert near["outcome"] in {"kept", "lost"}
    if near["outcome"] == "kept":
        first = near["acquire_time"]
        after = [d["state"] for t, d in zip(tr.frame_t, tr.diagnostics) if t >= first]
        assert set(after) == {"focus"}


def test_crash_and_flight_time_outcomes():
    slow = short(PROTOCOLS["avoid-stop"].make_cells()[0], 4.0)
    _, out = _episode(slow, 3)
    assert out["success"] == (out["outcome"] == "success") and out["min_separation"] > 0
    cage = short(PROTOCOLS["cage"].make_cells()[0], 3.0)
    tr, out = _episode(cage, 3)
    assert out["possible_time"] == 3.0 and 0 < out["flight_time"] <= 3.0
    assert out["success"] == (tr.outcome == "survived")
    assert out["outcome"] == ("success" if out["success"] else tr.outcome)


def test_episode_function_reports_compute_time():
    out = simhook.simulator_episode(short(PROTOCOLS["avoid-wall"].make_cells()[0], 1.0), 5)
    assert 0 < out["compute_time_per_step"] < 0.1 and out["outcome"]


TINY = [short(c, 1.5) for c in all_cells(["avoid-stop"])[:2]] + [short(PROTOCOLS["focus"].make_cells()[1], 1.5)]
TINY_SWEEP = SweepSettings(runs=2, chunk_size=2, progress=False)


@pytest.mark.slow
def test_local_pool_and_dask_give_identical_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    with LocalExecutor(max_workers=2) as ex:
        local = run_sweep(TINY, "sim", tmp_path / "local", TINY_SWEEP, executor=ex)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster) as ex:
            dask = run_sweep(TINY, "sim", tmp_path / "dask", TINY_SWEEP, executor=ex)
    rows = comparable_rows(local.table)
    assert len(rows) == 6 and all(r["outcome"] != "error" for r in rows)
    assert rows == comparable_rows(dask.table)


KILL_SCRIPT = textwrap.dedent("""
    import sys
    from catchme.eval.harness import SweepSettings, all_cells, run_sweep
    from catchme.eval.harness.protocols import Cell
    cells = [Cell(c.protocol, c.cell, c.policy, {**c.params, "duration": 1.0}) for c in all_cells(["avoid-wall"])]
    res = run_sweep(cells, "sim", sys.argv[1], SweepSettings(runs=4, progress=False, chunk_size=2),
                    executor="serial")
    print(res.computed, res.reused, res.table.num_rows)
""")


@pytest.mark.slow
def test_kill_and_resume_with_the_simulator(tmp_path):
    done, words = kill_midway_then_resume(KILL_SCRIPT, tmp_path, chunks=3, timeout=40)
    total = 9 * 4
    assert 0 < done < total
    assert words == [str(total - done), str(done), str(total)]
