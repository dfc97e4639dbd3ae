"""``[drone] start_state``: a flight that begins in FOCUS (the focus logs), and
the per-protocol reading the ``thesis`` label flies."""
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim import load, run_episode
from catchme.eval.sim.runner import facing_sensor
from catchme.eval.sim.scenario import ScenarioError, parse
from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant
from catchme.policy.perception import Perceiver
from catchme.policy.types import State


def _doc(start_state=None, people=True):
    drone = {"start": [2.0, 2.0]}
    if start_state is not None:
        drone["start_state"] = start_state
    doc = {"name": "t", "duration": 2.0, "room": {"rectangle": [0, 0, 4, 4]}, "drone": drone}
    if people:
        doc["people"] = [{"behaviour": "approach", "start": [3.5, 2.0], "t_start": 100.0}]  # stands still
    return doc


def test_start_state_parses_and_defaults_to_search():
    assert parse(_doc()).start_state == "search"
    assert parse(_doc("focus")).start_state == "focus"


@pytest.mark.parametrize("doc, message", [
    (_doc("hover"), "drone.start_state: expected one of search, focus, got \"hover\""),
    (_doc(3), "drone.start_state: expected a string"),
    (_doc("focus", people=False), "drone.start_state: 'focus' needs a person"),
])
def test_bad_start_state_names_the_field(doc, message):
    with pytest.raises(ScenarioError, match=message):
        parse(doc)


@pytest.mark.parametrize("yaw_deg, person, sensor", [
    (0.0, (3.0, 2.0), 0),     # ahead
    (0.0, (2.0, 3.0), 1),     # left
    (0.0, (1.0, 2.0), 2),     # behind
    (0.0, (2.0, 1.0), 3),     # right
    (90.0, (2.0, 3.0), 0),    # turned left: the person ahead
    (0.0, (3.0, 2.9), 0),     # 42 deg: still nearer the front's axis
    (0.0, (3.0, 3.1), 1),     # 48 deg: nearer the left's
])
def test_facing_sensor(yaw_deg, person, sensor):
    assert facing_sensor((2.0, 2.0), math.radians(yaw_deg), person) == sensor


def test_episode_starts_in_focus_on_the_sensor_facing_the_person():
    sc = replace(parse(_doc("focus")), yaw=math.radians(90.0))  # the person on the right
    pol = HeuristicPolicy(HeuristicSettings.as_flown(), Variant.FOCUS_ONLY)
    tr = run_episode(sc, pol, seed=0)
    assert tr.diagnostics[0]["state"] == "focus"
    assert tr.diagnostics[0]["moving_sensor"] == 3
    assert (0.0, "start_state", "focus on sensor 3") in tr.events
    searched = run_episode(replace(sc, start_state="search"), pol, seed=0)
    assert searched.diagnostics[0]["state"] == "search"


def test_a_policy_without_states_starts_as_built_and_says_so():
    from catchme.policy import Command

    class Hover:
        def step(self, frames, yaw, t):
            return Command()

    tr = run_episode(parse(_doc("focus")), Hover(), seed=0)
    assert tr.outcome == "survived"
    assert any(e[1] == "start_state" and "has no start_focus" in e[2] for e in tr.events)


def test_start_focus_rejects_a_bad_sensor_and_the_avoid_only_variant():
    with pytest.raises(ValueError, match="sensor must be 0-3"):
        Perceiver(HeuristicSettings.as_flown()).start_focus(4)
    with pytest.raises(ValueError, match="never leaves SEARCH"):
        HeuristicPolicy(HeuristicSettings.as_flown(), Variant.AVOID_ONLY).start_focus(0)


def test_reset_returns_to_search():
    pol = HeuristicPolicy(HeuristicSettings.as_flown(), Variant.FOCUS_ONLY)
    pol.start_focus(2)
    assert pol.state is State.FOCUS and pol.perceiver.moving_sensor == 2
    pol.reset()
    assert pol.state is State.SEARCH and pol.perceiver.moving_sensor is None


def test_shipped_focus_scenario_starts_in_focus():
    assert load("focus").start_state == "focus"


@pytest.mark.parametrize("protocol, thesis, written", [
    ("focus", "focus-python", "focus-written"),
    ("detection", "search", "search-written"),
    ("avoid-stop", "avoid", "avoid-written"),
    ("open-space", "full", "full-written"),
])
def test_thesis_label_flies_each_protocols_reading(protocol, thesis, written):
    from catchme.eval.cli.reproduce import policy_name
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.policies import POLICIES

    p = PROTOCOLS[protocol]
    assert policy_name("thesis", p) == thesis
    assert policy_name("thesis-written", p) == written
    assert POLICIES.get(thesis) is not None


def test_python_reading_policy_is_the_python_controller():
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.policies import POLICIES

    cell = PROTOCOLS["focus"].make_cells("focus-python")[0]
    pol = POLICIES.get("focus-python").build(cell)
    assert pol.settings == HeuristicSettings.as_python_controller()
    assert pol.variant is Variant.FOCUS_ONLY


@pytest.mark.parametrize("name, variant", [
    ("focus-python", "focus"), ("full-written", "full"), ("avoid", "avoid"), ("mpc-full", "mpc-full")])
def test_variant_of(name, variant):
    from catchme.eval.harness.protocols import variant_of

    assert variant_of(name) == variant


def test_a_protocol_with_an_unknown_reading_is_refused():
    from catchme.eval.harness.protocols import Metric, Protocol

    with pytest.raises(ValueError, match="reading must be one of as_flown"):
        Protocol("x", "d", Metric.BINARY, ("focus",), cells={}, thesis={}, reading="as_guessed")


def test_focus_start_evidence_on_a_synthetic_track():
    from catchme.eval.studies.readings_evidence import GRID, Track, focus_start_evidence

    t = np.arange(0, 4, GRID)
    heading = np.where(t < 3.0, 0.1, 1.0)  # still for 3 s, then a jump
    person = np.column_stack([np.cos(0.1 + math.radians(10)) * 2, np.sin(0.1 + math.radians(10)) * 2])
    person = np.repeat(person, t.size, axis=0)
    person[:5] = np.nan  # the helmet is tracked from the fifth sample
    ev = focus_start_evidence(Track(t, np.zeros((t.size, 2)), heading, person))
    assert ev["bearing_deg"] == pytest.approx(10.0, abs=1e-6)
    assert ev["turn_deg"] == pytest.approx(0.0, abs=1e-9)
    assert ev["span_s"] == pytest.approx(2.0, abs=GRID)


def test_the_harness_episode_starts_the_focus_cells_in_focus():
    """The harness wraps the policy (timing, command checks): the FOCUS start
    must reach the wrapped policy."""
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.simhook import TimedPolicy, policy_for, scenario_for

    cell = [c for c in PROTOCOLS["focus"].make_cells("focus-python") if c.cell == "r2.0"][0]
    sc = replace(scenario_for(cell), duration=0.5)
    tr = run_episode(sc, TimedPolicy(policy_for(cell)), seed=0, log_frames=False)
    assert tr.diagnostics[0]["state"] == "focus"
    assert any(e[1] == "start_state" and e[2].startswith("focus on sensor") for e in tr.events)
