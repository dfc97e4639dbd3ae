"""The runner's shortcuts give the runs they replace: a frame nobody reads
(the hold) is not cast but its noise is drawn, and the wall distance is
measured only when the path flown since could have brought a wall within the
drone's radius."""
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim import load, run_episode
from catchme.eval.sim.sensor import SensorParams, ToFDeck
from catchme.eval.sim.world import World, nearest_distance, segment_list


def test_skip_draws_what_measure_draws():
    deck = ToFDeck(SensorParams())
    seg = np.array([[[2.0, -5.0], [2.0, 5.0]]])
    world = World(seg=seg, zlo=np.zeros(1), zhi=np.full(1, 3.0), reflectance=np.full(1, 0.6))
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    deck.measure(world, (0.0, 0.0, 0.7, 0.1, 0.0, 0.0), None, a)
    deck.skip(b)
    assert np.array_equal(a.random(5), b.random(5))


class Steady:
    """Flies a fixed body-frame command (toward a wall, then along it)."""

    def __init__(self, vx, vy, rate):
        self.cmd = (vx, vy, rate)

    def step(self, frames, yaw, t):
        return self.cmd


@pytest.mark.parametrize("scenario, cmd, seed", [
    ("open-space", (0.6, 0.0, 0.0), 0),
    ("open-space", (0.3, 0.25, 0.05), 1),
    ("maze", (0.5, -0.1, 0.0), 2),
    ("pillars", (0.4, 0.2, -0.1), 3),
    ("doorway", (0.8, 0.0, 0.2), 4),
])
def test_wall_crash_is_the_first_step_within_the_radius(scenario, cmd, seed):
    """The crash time is that of the first logged pose within ``drone_radius``
    of a wall (no catch or motor stop first), and a run without a crash
    never came that close."""
    sc = replace(load(scenario), duration=25.0)
    tr = run_episode(sc, Steady(*cmd), seed, stop_on_crash=False)
    at_height = (sc.world.zlo <= sc.height) & (sc.world.zhi >= sc.height)
    segs = segment_list(sc.world.seg[at_height])
    d = np.array([nearest_distance(x, y, segs) for x, y in tr.pose[:, :2]])
    first = np.flatnonzero(d < sc.drone_radius)
    if tr.outcome == "crash_wall":
        assert tr.flight_time == tr.t[first[0]]
    elif tr.outcome == "survived":
        assert not len(first)
    else:  # caught or motors stopped first: no wall contact before
        assert not len(first) or tr.t[first[0]] >= tr.flight_time
    assert tr.outcome in ("crash_wall", "survived", "caught", "motors_stopped")
    if scenario == "open-space" and seed == 0:
        assert tr.outcome == "crash_wall"  # the table has a wall crash to check
        assert math.isfinite(tr.flight_time)


def test_every_frame_of_the_hold_draws_its_noise(monkeypatch):
    """Frames that arrive during the hold are skipped, not dropped: each draws
    the noise a measured one would (test_skip_draws_what_measure_draws)."""
    calls = {"measure": 0, "skip": 0}
    measure, skip = ToFDeck.measure, ToFDeck.skip

    def counted(name, fn):
        def wrapper(self, *args):
            calls[name] += 1
            return fn(self, *args)
        return wrapper

    monkeypatch.setattr(ToFDeck, "measure", counted("measure", measure))
    monkeypatch.setattr(ToFDeck, "skip", counted("skip", skip))
    sc = replace(load("open-space"), duration=6.0)
    tr = run_episode(sc, Steady(0.0, 0.0, 0.0), 0, stop_on_crash=False)
    arrive = np.arange(0.0, sc.duration, 1.0 / sc.sensor.rate) + tr.params["latency"]
    arrive = arrive[arrive < sc.duration - 0.02]  # clear of the last steps' rounding
    assert calls["measure"] == len(tr.frame_t) and calls["skip"] > 0
    assert np.sum(arrive < sc.hold - 0.02) <= calls["skip"] <= np.sum(arrive < sc.hold + 0.02)
    assert len(arrive) <= calls["measure"] + calls["skip"] <= len(arrive) + 1


@pytest.mark.parametrize("scenario, seed", [("doorway", 0), ("maze", 1), ("pillars", 2), ("l-room", 3), ("cage", 4)])
def test_people_walk_the_same_without_the_wall_shortcut(monkeypatch, scenario, seed):
    """Person._respect_walls skips its wall tests only where they would pass:
    the same runs with the wall distance measured at every step."""
    from catchme.eval.cli.sim import make_policy
    from catchme.eval.sim.people import Person

    sc = replace(load(scenario), duration=10.0)

    def fly():
        return run_episode(sc, make_policy("heuristic", sc.variant, "as_flown"), seed, stop_on_crash=False)

    fast = fly()
    respect = Person._respect_walls

    def always_measured(self, nx, ny):
        self._clear = (0.0, 0.0, -math.inf)
        return respect(self, nx, ny)

    monkeypatch.setattr(Person, "_respect_walls", always_measured)
    ref = fly()
    assert np.array_equal(fast.people, ref.people) and np.array_equal(fast.pose, ref.pose)
    assert fast.outcome == ref.outcome
    assert np.ptp(fast.people[..., 0]) > 0.5  # somebody walked


class _Collects:
    """A hover that notes whether the garbage collector runs while it is stepped."""

    def __init__(self):
        self.gc_on = []

    def step(self, frames, yaw, t):
        import gc
        self.gc_on.append(gc.isenabled())
        return (0.0, 0.0, 0.0)


class _Raises:
    def step(self, frames, yaw, t):
        raise RuntimeError("a policy's bug")


@pytest.mark.parametrize("enabled", [True, False])
def test_the_collector_pauses_for_an_episode_and_comes_back_as_it_was(enabled):
    import gc
    sc = replace(load("avoid-stop"), duration=1.5)
    pol = _Collects()
    was = gc.isenabled()
    try:
        (gc.enable if enabled else gc.disable)()
        run_episode(sc, pol, 0)
        assert gc.isenabled() is enabled
        with pytest.raises(RuntimeError, match="a policy's bug"):  # an episode that raises leaves it as it was too
            run_episode(sc, _Raises(), 0)
        assert gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()
    assert pol.gc_on and not any(pol.gc_on)


def test_c_step_diagnostics_are_a_fresh_dict_per_call():
    from catchme.codegen.step import CStepPolicy
    p = CStepPolicy()
    p.step(np.full((4, 8, 8), 2.0), 0.0, 0.1)
    a = p.diagnostics()
    a["status_flags"].append("mine")
    a["state"] = "mine"
    b = p.diagnostics()
    assert b["state"] != "mine" and "mine" not in b["status_flags"] and b["status"] == p.status
