"""The compiled flight loop (eval/sim/flightloop.c, ``run_episode(...,
native_loop=True)``) against the Python steps of catchme.eval.sim.flight (the
reference): the same trajectory to the last bit on shipped scenarios (one
person or three, a plug-in behaviour among them; pose,
velocity, people, frames, commands, diagnostics, events, outcome); and which
loop runs where no compiler works or the setting chooses."""
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.cli.sim import make_policy
from catchme.eval.sim import load, native, run_episode

ARRAYS = ("t", "pose", "velocity", "people", "frame_t", "frames", "commands")
FIELDS = ("diagnostics", "events", "outcome", "flight_time", "min_separation", "crash_point", "params",
          "sensor_cast")


def _same(a, b):
    """Equal to the bit: arrays (shape, dtype, values, NaN where NaN), and
    nested dicts, lists, tuples and floats of the same types."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return (isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape
                and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


def _assert_same(fast, ref):
    assert (fast.flight_loop, ref.flight_loop) == ("native", "python")
    for name in ARRAYS + FIELDS:
        assert _same(getattr(fast, name), getattr(ref, name)), f"{name} differs"


def _both(sc, policy, seed, stop_on_crash=True):
    return [run_episode(sc, policy(), seed, stop_on_crash=stop_on_crash, native_loop=nl) for nl in (True, False)]


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("scenario", ["open-space", "maze", "cage", "avoid-stop", "focus", "doorway"])
def test_the_compiled_loop_flies_the_reference_trajectory(scenario, seed):
    sc = load(scenario)
    sc = replace(sc, duration=min(sc.hold + 6.0, sc.duration))
    fast, ref = _both(sc, lambda: make_policy("heuristic", sc.variant), seed)
    _assert_same(fast, ref)
    assert len(fast.frame_t) > 50 and np.ptp(fast.people[..., 0]) > 0.3  # frames seen, somebody walked


class Steady:
    """A fixed body-frame command."""

    def __init__(self, cmd):
        self.cmd = cmd

    def step(self, frames, yaw, t):
        return self.cmd


@pytest.mark.parametrize("scenario, cmd, seed, stop", [
    ("open-space", (0.6, 0.0, 0.0), 0, True),  # into a wall
    ("open-space", (0.6, 0.0, 0.0), 0, False),  # and on past the crash
    ("dead-end", (0.4, 0.3, 0.2), 1, True),
    ("avoid-through", (0.0, 0.0, 0.0), 2, False),  # caught
    ("pillars", None, 3, True),  # no setpoint: the watchdog stops the motors
    ("doorway", (math.nan, 0.0, 0.0), 4, True),  # refused commands
])
def test_crashes_and_refusals_are_the_references(scenario, cmd, seed, stop):
    sc = replace(load(scenario), duration=14.0)
    fast, ref = _both(sc, lambda: Steady(cmd), seed, stop_on_crash=stop)
    _assert_same(fast, ref)
    want = {"open-space": "crash_wall", "avoid-through": "caught", "pillars": "motors_stopped"}
    if scenario in want:
        assert fast.outcome == want[scenario]


def test_a_run_without_people_or_drift():
    sc = load("open-space")
    sc = replace(sc, duration=5.0, people=(), flight=replace(sc.flight, drift_sd=0.0))
    fast, ref = _both(sc, lambda: make_policy("heuristic", sc.variant), 0)
    _assert_same(fast, ref)


def test_without_a_compiler_the_python_steps_run(no_compiler):
    assert native.flight_path() == "python"
    sc = replace(load("open-space"), duration=1.0)
    tr = run_episode(sc, Steady((0.0, 0.0, 0.0)), 0)
    assert tr.flight_loop == "python" and tr.summary()["flight_loop"] == "python"
    with pytest.raises(native.NativeUnavailable, match="no-such-cc"):
        run_episode(sc, Steady((0.0, 0.0, 0.0)), 0, native_loop=True)


def test_the_setting_chooses_the_loop(monkeypatch):
    sc = replace(load("open-space"), duration=1.0)
    for flag, want in (("0", "python"), ("1", "native"), ("", "native")):
        monkeypatch.setenv("CATCHME_SIM_NATIVE", flag)
        assert native.flight_path() == want
        assert run_episode(sc, Steady((0.0, 0.0, 0.0)), 0).flight_loop == want
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "0")
    assert run_episode(sc, Steady((0.0, 0.0, 0.0)), 0, native_loop=True).flight_loop == "native"
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "maybe")
    with pytest.raises(native.NativeUnavailable, match="CATCHME_SIM_NATIVE"):
        native.flight_path()


def test_a_failing_compiler_falls_back(monkeypatch, failing_compiler):
    assert native.flight_path() == "python"
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "1")
    with pytest.raises(native.NativeUnavailable, match="false failed on flightloop.c"):
        native.flight_path()


def test_a_led_run_takes_the_python_steps(monkeypatch):
    from catchme.eval.sim.replay import LEAD_SPAN  # noqa: F401  (the replay module is there)

    sc = load("open-space")
    lead = np.array([[0.0, 3.5, 3.5, 0.0], [0.5, 3.6, 3.5, 0.0], [1.0, 3.7, 3.5, 0.0]])
    monkeypatch.setattr("catchme.eval.sim.replay.read_lead", lambda path: lead)
    sc = replace(sc, duration=1.5, lead_track="recorded.csv")
    monkeypatch.delenv("CATCHME_SIM_NATIVE", raising=False)
    assert run_episode(sc, Steady((0.0, 0.0, 0.0)), 0).flight_loop == "python"
    with pytest.raises(ValueError, match="lead track"):
        run_episode(sc, Steady((0.0, 0.0, 0.0)), 0, native_loop=True)


def test_builds_are_cached_by_source_compiler_and_flags(tmp_path):
    cc = native.compiler()
    lib = native.build(cc, tmp_path, native.FLIGHT_SOURCE, native.FLIGHT_FLAGS)
    key = native.digest(cc, native.FLIGHT_SOURCE, native.FLIGHT_FLAGS)
    assert lib.name == f"flightloop-{key}.so" and lib.is_file()
    assert key != native.digest(cc)  # not the cast's library
    assert {"-ffp-contract=off", "-fno-builtin"} <= set(native.FLIGHT_FLAGS)
    assert native.digest(cc, native.FLIGHT_SOURCE, native.FLIGHT_FLAGS + ("-O0",)) != key


@pytest.mark.parametrize("latency, rate", [
    (0.0, 15.0),  # a frame reaches the policy at the step it is captured
    (0.05, 15.0),  # a whole number of steps
    (0.2, 15.0),  # several frames on the way
    (0.033, 7.0),
    (0.013, 100.0),  # a frame every physics step
    (0.004, 150.0),  # faster than the physics clock: a capture a step at most
])
def test_the_frame_schedule_is_the_references(latency, rate):
    sc = load("open-space")
    sc = replace(sc, duration=sc.hold + 2.0, latency_range=(latency, latency),
                 sensor=replace(sc.sensor, rate=rate))
    fast, ref = _both(sc, lambda: make_policy("heuristic", sc.variant), 3)
    _assert_same(fast, ref)


def test_a_zero_yaw_lag_raises_as_the_reference_does():
    sc = load("open-space")
    sc = replace(sc, duration=1.0, flight=replace(sc.flight, tau_yaw=0.0), randomise={})
    for nl in (True, False):
        with pytest.raises(ZeroDivisionError):
            run_episode(sc, Steady((0.0, 0.0, 0.0)), 0, native_loop=nl)


def test_editing_the_flight_loop_changes_the_rows_tree(monkeypatch, tmp_path):
    """flightloop.c is no Python module of the run's import closure: its text
    is among each cell's sources."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import all_cells
    from catchme.eval.harness.runner import cell_tree

    cell = all_cells(["open-space"])[0]
    before = simhook.dependencies(cell)
    for h in native.local_headers(native.FLIGHT_SOURCE):
        (tmp_path / h.name).write_text(h.read_text())
    edited = tmp_path / "flightloop.c"
    edited.write_text(native.FLIGHT_SOURCE.read_text() + "\n/* an edit */\n")
    monkeypatch.setattr(native, "FLIGHT_SOURCE", edited)
    after = simhook.dependencies(cell)
    assert before["sources"] != after["sources"]
    assert cell_tree(cell, before, {}, "sim") != cell_tree(cell, after, {}, "sim")


def test_editing_the_shared_header_changes_the_builds_and_the_rows_tree(monkeypatch, tmp_path):
    """simworld.h (the wall helpers flightloop.c and peoplestep.c include) keys
    both libraries' builds and the rows, as their own text does."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import all_cells

    cc = native.compiler() or ["cc"]
    assert [h.name for h in native.local_headers(native.FLIGHT_SOURCE)] == ["simworld.h"]
    assert [h.name for h in native.local_headers(native.PEOPLE_SOURCE)] == ["simworld.h"]
    cell = all_cells(["open-space"])[0]
    before = simhook.dependencies(cell)
    for src in (native.FLIGHT_SOURCE, native.PEOPLE_SOURCE):
        (tmp_path / src.name).write_text(src.read_text())
    header = tmp_path / "simworld.h"
    header.write_text((native.FLIGHT_SOURCE.with_name("simworld.h")).read_text())
    monkeypatch.setattr(native, "FLIGHT_SOURCE", tmp_path / "flightloop.c")
    monkeypatch.setattr(native, "PEOPLE_SOURCE", tmp_path / "peoplestep.c")
    same = simhook.dependencies(cell)
    key = native.digest(cc, native.FLIGHT_SOURCE, native.FLIGHT_FLAGS)
    header.write_text(header.read_text() + "\n/* an edit */\n")
    assert native.digest(cc, native.FLIGHT_SOURCE, native.FLIGHT_FLAGS) != key
    assert same["sources"] != simhook.dependencies(cell)["sources"]
    assert before["sources"] != simhook.dependencies(cell)["sources"]


def test_a_replayed_person(tmp_path):
    """The ``replay`` behaviour (a recorded track) steps along the compiled loop's poses as along the Python one's."""
    (tmp_path / "walk.csv").write_text("t,x,y\n0.0,-2.0,0.0\n2.0,0.0,0.0\n4.0,0.5,1.5\n")
    path = tmp_path / "s.toml"
    path.write_text('duration = 5.0\n[room]\nrectangle = [-5.0, -5.0, 5.0, 5.0]\n[drone]\nstart = [1.0, 1.0]\n'
                    '[[people]]\nbehaviour = "replay"\ntrack = "walk.csv"\n')
    sc = load(path)
    fast, ref = _both(sc, lambda: make_policy("heuristic", sc.variant), 0, stop_on_crash=False)
    _assert_same(fast, ref)
    assert np.ptp(fast.people[..., 0]) > 1.0
