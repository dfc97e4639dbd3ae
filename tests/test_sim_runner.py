"""Episode runner: determinism, collisions, pursuers, watchdog, logging."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim import load, run_episode
from catchme.eval.sim.people import Chaser, PersonParams
from catchme.eval.sim.planner import GridPlanner
from catchme.eval.sim.world import segments_block
from catchme.policy import Command
from catchme.policy.frames import FRAME_PERIOD


class Const:
    """Constant body-frame command; counts steps as its diagnostics."""

    def __init__(self, vx=0.0, vy=0.0, r=0.0):
        self.c, self.n = Command(vx, vy, r), 0

    def reset(self):
        self.n = 0

    def step(self, frames, yaw, t):
        assert frames.shape == (4, 8, 8)
        self.n += 1
        return self.c

    def diagnostics(self):
        return {"n": self.n}


class Silent:
    def step(self, frames, yaw, t):
        return None


def short(name, duration, people=True):
    """A shipped scenario cut to ``duration``, the policy running from the
    first frame (no take-off ``hold``: these tests are of the loop)."""
    sc = load(name)
    return replace(sc, duration=duration, people=sc.people if people else (), hold=0.0)


@pytest.mark.parametrize("name", ["open-space", "maze", "focus"])
def test_same_seed_same_trajectory_bit_for_bit(name):
    sc = short(name, 6.0)
    a = run_episode(sc, Const(0.3, 0.1, 0.4), seed=7)
    b = run_episode(sc, Const(0.3, 0.1, 0.4), seed=7)
    for f in ("t", "pose", "velocity", "people", "frame_t", "frames", "commands"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    assert a.params == b.params and a.events == b.events
    c = run_episode(sc, Const(0.3, 0.1, 0.4), seed=8)
    assert not np.array_equal(a.frames, c.frames, equal_nan=True)


def test_frames_at_15_hz_with_latency():
    tr = run_episode(short("open-space", 3.0, people=False), Const(), seed=1)
    assert len(tr.frame_t) == pytest.approx(3.0 * 15, abs=1)
    assert np.diff(tr.frame_t).mean() == pytest.approx(FRAME_PERIOD, abs=0.005)
    assert tr.frame_t[0] == pytest.approx(tr.params["latency"], abs=0.011)
    assert [d["n"] for d in tr.diagnostics] == list(range(1, len(tr.frame_t) + 1))


@pytest.mark.parametrize("cmd, outcome", [
    (Const(1.0, 0, 0), "crash_wall"),  # straight into the wall ahead
    (Const(0, 0, 0), "survived"),
    (Silent(), "motors_stopped"),  # never a setpoint: watchdog after 2 s
])
def test_outcomes_without_people(cmd, outcome):
    sc = replace(short("open-space", 8.0, people=False), yaw_range=None)  # facing +x
    tr = run_episode(sc, cmd, seed=2)
    assert tr.outcome == outcome
    if outcome == "crash_wall":
        x, y = tr.crash_point
        assert x == pytest.approx(7.0 - 0.07, abs=0.05) and tr.flight_time < 8.0
    assert tr.min_separation == math.inf


@pytest.mark.parametrize("name", ["avoid-stop", "avoid-through", "avoid-wall", "detection"])
def test_hovering_drone_is_hit_by_the_approach(name):
    tr = run_episode(load(name), Const(), seed=3)
    assert tr.outcome == "caught"
    assert tr.min_separation < 0.1


def test_circler_keeps_radius_and_reverses():
    sc = short("focus", 20.0)  # the fixed circle: no wander, no walk-in
    o = {**sc.people[0].options, "radius_sd_frac": 0.0, "start_offset": 0.0}
    sc = replace(sc, people=(replace(sc.people[0], options=o),))
    tr = run_episode(sc, Const(), seed=4)
    p = tr.people[:, 0, :] - tr.pose[:, :2]  # about the drone where it is (follow)
    r = np.hypot(p[:, 0], p[:, 1])
    assert np.abs(r[200:] - 2.0).max() < 0.15
    ang = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    dirs = np.sign(np.diff(ang)[::50])
    assert (dirs > 0).any() and (dirs < 0).any()
    assert tr.outcome == "survived"


def no_reach(sc):
    """The scenario's chaser walking into the drone (reach off): a test of the pursuit itself."""
    p = sc.people[0]
    return replace(sc, people=(replace(p, options={**p.options, "reach": (0.0, 0.0)}), *sc.people[1:]))


def test_chaser_with_reach_passes_a_hovering_drone():
    """The shipped chaser comes no nearer than about its reach (0.66-0.90 m as
    seen) to a drone that does not move, and walks past it, never standing within 1 m."""
    sc = short("open-space", 20.0)
    tr = run_episode(sc, Const(), seed=5)
    sep = np.hypot(*(tr.people[:, 0, :] - tr.pose[:, :2]).T)
    speed = np.hypot(*np.diff(tr.people[:, 0, :], axis=0).T) / 0.01
    close = sep[1:] < 1.0
    assert tr.outcome == "survived" and sep.min() > 0.5 and close.mean() > 0.1
    assert np.mean(speed[close] < 0.1) < 0.05


def test_chaser_limits_and_catch():
    sc = no_reach(short("open-space", 20.0))
    tr = run_episode(sc, Const(), seed=5)
    assert tr.outcome == "caught"
    v = np.diff(tr.people[:, 0, :], axis=0) / 0.01
    speed = np.hypot(v[:, 0], v[:, 1])
    assert speed.max() <= sc.people[0].options["peak_speed"] + 1e-6
    acc = np.abs(np.diff(speed)) / 0.01
    assert acc.max() <= PersonParams().accel + 1e-6


def test_chaser_goes_around_maze_walls():
    sc = no_reach(short("maze", 30.0))
    tr = run_episode(sc, Const(), seed=6)
    assert tr.outcome == "caught"  # the hovering drone is reached around the walls
    path = tr.people[:, 0, :]
    crossings = [segments_block(sc.world.seg, path[i], path[i + 1]) for i in range(0, len(path) - 1)]
    assert not any(crossings)


def test_planner_shortest_path_around_wall():
    sc = load("maze")
    g = GridPlanner(sc.world, clearance=0.26)
    f = g.field((1.0, 3.8))  # west ring corridor, beside the west block's middle
    i, j = g.index((3.38, 3.8))  # the passage, across the block
    # Round one end of the 3.6 m block (about 5.3 m with the clearance), not
    # the straight 2.38 m through it; at most along the ring's centre lines.
    assert 4.8 < f[i, j] <= 6.5
    assert not g.free[g.index((2.0, 3.8))]  # on the west block's west wall


def test_start_yaw_drawn_per_run():
    sc = short("cage", 0.5, people=False)
    yaws = {run_episode(sc, Const(), seed=s).params["start_yaw"] for s in range(3)}
    assert len(yaws) == 3 and all(0 <= y <= 2 * math.pi for y in yaws)
    a = run_episode(sc, Const(), seed=1)
    assert a.pose[0, 3] == pytest.approx(a.params["start_yaw"])


def test_summary_is_json():
    tr = run_episode(short("cage", 3.0), Const(), seed=1)
    s = json.loads(json.dumps(tr.summary()))
    assert s["scenario"] == "cage" and s["seed"] == 1 and "latency" in s["params"]


@pytest.mark.parametrize("commit, keeps_heading", [(1.0, True), (0.0, False)])
def test_chaser_commits_to_a_lunge(commit, keeps_heading):
    sc = load("open-space")
    ch = Chaser((1.0, 3.5), 1.5, 1.5, 2.0, 0.0, np.random.default_rng(0), replace(PersonParams(), reaction=0.0),
                sc.world, None, commit_distance=commit)
    t = 0.0
    while math.hypot(ch.x - 3.5, ch.y - 3.5) > 0.9:  # walk at a drone hovering at (3.5, 3.5)
        ch.step(t, 0.01, (3.5, 3.5))
        t += 0.01
    h0 = ch.heading
    for _ in range(30):  # the drone dodges 1 m sideways
        ch.step(t, 0.01, (3.5, 4.5))
        t += 0.01
    assert (abs(ch.heading - h0) < 1e-9) == keeps_heading


def test_policy_state_events():
    import catchme.policy as policy
    sc = load("detection")
    tr = run_episode(sc, policy.HeuristicPolicy(variant=sc.variant), seed=2)
    kinds = [(k, d) for _, k, d in tr.events]
    assert kinds[0] == ("policy_state", "search")
    assert ("policy_state", "focus") in kinds


@pytest.mark.parametrize("box_height, outcome", [(0.6, "survived"), (2.0, "crash_wall")])
def test_boxes_below_flight_height_are_flown_over(box_height, outcome):
    import tomllib
    from catchme.eval.sim.scenario import SCENARIO_DIR, parse
    d = tomllib.loads((SCENARIO_DIR / "open-space.toml").read_text())
    d["people"] = []
    d["drone"]["yaw_deg"] = 0.0
    d["drone"]["hold"] = 0.0
    d["duration"] = 4.0
    d["room"]["boxes"] = [{"centre": [5.0, 3.5], "size": [0.6, 0.6, box_height]}]
    tr = run_episode(parse(d), Const(0.8, 0, 0), seed=0)
    assert tr.outcome == outcome
    if outcome == "crash_wall":
        assert tr.crash_point[0] == pytest.approx(5.0 - 0.3 - 0.07, abs=0.03)
    else:  # the box top is seen from above by the low rows
        assert np.nanmin(tr.frames[-20:, 0, 7]) < 1.2


def _digest(name, seed):
    import hashlib
    tr = run_episode(short(name, 4.0), Const(0.3, -0.2, 0.5), seed=seed)
    h = hashlib.sha256()
    for a in (tr.pose, tr.people, tr.frames, tr.commands):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.slow
def test_same_seed_same_trajectory_across_processes():
    import os
    import subprocess
    import sys
    from pathlib import Path
    here = str(Path(__file__).resolve().parent)  # the child imports this file: tests/ on its PYTHONPATH
    path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p)
    code = "from test_sim_runner import _digest; print(_digest('maze', 11))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": path, "PYTHONHASHSEED": "123"})
    assert out.stdout.strip() == _digest("maze", 11)


class NaNThenTuple:
    def __init__(self):
        self.k = 0

    def step(self, frames, yaw, t):
        self.k += 1
        return (float("nan"), 0.0, 0.0) if self.k <= 3 else (0.2, 0.0, 0.0)


def test_bad_commands_refused_and_tuples_accepted():
    tr = run_episode(short("open-space", 2.0, people=False), NaNThenTuple(), seed=0)
    assert [k for _, k, _ in tr.events].count("bad_command") == 3
    assert np.isfinite(tr.pose).all() and tr.outcome == "survived"
    assert np.hypot(*tr.velocity[-1]) == pytest.approx(0.2, abs=0.05)


class _Recorder:
    """Commands a constant forward speed and records when it is asked."""

    def __init__(self):
        self.times = []

    def step(self, frames, yaw, t):
        self.times.append(t)
        return (0.5, 0.0, 0.0)


def test_hold_hovers_before_the_policy_runs():
    """[drone] hold: the C app's START_TIME hover; the policy sees no frame
    and the drone holds its point until then."""
    sc = replace(load("avoid-stop"), duration=3.0, people=())
    rec = _Recorder()
    tr = run_episode(replace(sc, hold=2.0), rec, seed=1)
    assert rec.times and min(rec.times) >= 2.0
    before = tr.t < 2.0
    assert np.abs(tr.velocity[before]).max() < 0.05
    assert np.abs(tr.velocity[tr.t > 2.9]).max() > 0.1
    free = _Recorder()
    run_episode(sc, free, seed=1)
    assert min(free.times) < 0.2


def test_hold_is_read_and_checked(tmp_path):
    from catchme.eval.sim.scenario import ScenarioError

    base = 'name = "x"\nduration = 5.0\n[room]\nrectangle = [0.0, 0.0, 4.0, 4.0]\n[drone]\nstart = [2.0, 2.0]\n'
    p = tmp_path / "ok.toml"
    p.write_text(base + "hold = 5.0\n")
    assert load(p).hold == 5.0
    bad = tmp_path / "bad.toml"
    bad.write_text(base + "hold = -1.0\n")
    with pytest.raises(ScenarioError, match="hold"):
        load(bad)
