"""catchme.eval.studies.walker_check: the walker's scenario built from a replay's, the judging and the tables."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from catchme.eval.sim import load
from catchme.eval.studies import flight_replay as fr
from catchme.eval.studies import walker_check as W


def _run(group="avoid-through"):
    helmet = np.array([[0.0, 0.0, -2.5], [3.0, 0.0, 2.5]])
    drone = np.array([[0.0, 0.0, 0.5, 0.95], [3.0, 0.0, 0.5, 0.95]])
    return fr.RecordedRun("r1", group, 0.0, 4.0, (0.0, 0.5, 0.95), -90.0, helmet, drone,
                          {"crashed": False, "cause": None, "onset": None}, (1.0, -2.0))


@pytest.mark.parametrize("group", ["avoid-stop", "avoid-through"])
def test_synthetic_text_puts_the_group_walker_in_the_replay(tmp_path, group):
    run, rect = _run(group), [-3.5, -3.5, 3.5, 3.2]
    text = W.synthetic_text(fr.scenario_text(run, rect, "r1-helmet.csv"), run.hover, run.helmet[0, 1:3],
                            1.234, W.walker_options(group), rect)
    path = tmp_path / "s.toml"
    path.write_text(text)
    sc = load(path)
    (p,) = sc.people
    start = np.array(p.options["start"])
    # 5 m out from the hover point, on the line through the helmet's first position
    assert np.hypot(*(start - (0.0, 0.5))) == pytest.approx(W.RUN_UP, abs=1e-3)
    assert start[0] == pytest.approx(0.0, abs=1e-3) and start[1] < -2.5
    assert p.options["speed"] == pytest.approx(1.234)
    assert p.options["through"] is (group == "avoid-through")
    x0, y0, _, y1 = sc.world.bounds
    assert y0 <= start[1] - 0.5 + 1e-9 and y1 == pytest.approx(3.2) and x0 == pytest.approx(-3.5)
    assert sc.duration == W.DURATION
    assert sc.sensor.trim_front_deg == pytest.approx(1.0)  # the replay's deck tilt is kept


def test_synthetic_text_refuses_what_is_not_a_replay():
    with pytest.raises(ValueError, match="not a replay"):
        W.synthetic_text('name = "x"\n', (0, 0), (1, 1), 1.0, {}, [0, 0, 1, 1])
    run = _run()
    text = fr.scenario_text(run, [-3.5, -3.5, 3.5, 3.2], "t.csv")
    with pytest.raises(ValueError, match="no direction"):
        W.synthetic_text(text, (0.0, 0.5), (0.0, 0.5), 1.0, {}, [-3.5, -3.5, 3.5, 3.2])


def _traj(events, reaction_at=None):
    """A drone that holds still, then (from ``reaction_at``) moves off along +x."""
    t = np.arange(0.01, 10.0, 0.01)
    x = np.where(t < (reaction_at or math.inf), 0.0, (t - (reaction_at or 0.0)) * 0.5)
    pose = np.column_stack([x, np.zeros_like(t)])
    return SimpleNamespace(t=t, pose=pose, events=events)


@pytest.mark.parametrize("events, end, want", [
    ([], None, False),
    ([(9.5, "caught", "")], None, True),               # within TAIL of the reaction at 6 s
    ([(9.5, "caught", "")], 8.0, False),                # after the replay's window
    ([(2.0, "policy_state", "focus")], None, False),   # not a bad ending
])
def test_judged_counts_a_bad_end_within_the_window(events, end, want):
    helmet = np.array([[0.0, -3.0, 0.0], [6.0, -0.5, 0.0], [10.0, -0.5, 0.0]])
    got = W.judged(_traj(events, reaction_at=6.0), helmet, end=end)
    assert got["crashed"] is want
    assert got["reaction_distance"] is not None


def test_tables_count_crashes_per_group():
    rec = {"crashed": True, "reaction_distance": 0.6, "escape_angle_deg": -20.0}
    ok = {"crashed": False, "reaction_distance": 0.7, "escape_angle_deg": -25.0}
    bad = {"crashed": True, "reaction_distance": 0.5, "escape_angle_deg": None}
    rows = [{"run": "a", "group": "avoid-stop", "speed": 1.0, "recorded": rec, "replay": [ok, bad], "walker": [bad, bad],
             "cell": [ok, bad]},
            {"run": "b", "group": "avoid-stop", "speed": 1.5, "recorded": ok, "replay": [ok, ok], "walker": [ok, ok],
             "cell": [bad, bad]}]
    (line,) = [x for x in W.summary_table(rows) if x.startswith("| avoid-stop")]
    assert "| 2 (1.00-1.50) | 1 of 2 | 1 of 4 | 2 of 4 | 3 of 4 |" in line
    per_run = W.run_table(rows)
    assert any(x.startswith("| a | 1.00 | crashed | 1 of 2 | 2 of 2 |") and x.endswith("| 1 of 2 |") for x in per_run)


def test_cell_scenario_is_the_harness_cell_at_the_runs_speed():
    sc = W.cell_scenario("avoid-through", 1.11)
    assert sc.duration == W.DURATION
    assert sc.people[0].options["speed"] == pytest.approx(1.11)
    assert sc.people[0].options["through"] is True


@pytest.mark.slow
def test_on_the_thesis_flights():
    from catchme.eval.data import flights
    if flights.data_root() is None:
        pytest.skip("thesis flights not found (shared/data/thesis-flights; CATCHME_SHARED)")
    rows = {r["run"]: r for r in W.check(seeds=(0,))}
    assert len(rows) == 21
    assert sum(r["recorded"]["crashed"] for r in rows.values() if r["group"] == "avoid-stop") == 3
    # the slowest through run is escaped, the fastest stop run is not (docs/simulator.md)
    assert not rows["approachThrough1"]["walker"][0]["crashed"]
    assert rows["approach5"]["walker"][0]["crashed"]
