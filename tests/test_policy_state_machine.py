"""SEARCH/FOCUS transitions and the policy variants."""
import math

import numpy as np
import pytest

from catchme.eval.studies.synthetic import render
from catchme.policy import HeuristicPolicy, HeuristicSettings, State, Variant
from catchme.policy.frames import FRAME_PERIOD
from catchme.eval.studies.scenes import PERSON_R

DT = FRAME_PERIOD
DRONE = np.array([3.5, 3.5])


def approach(policy, speed=1.0, start=(6.0, 3.5), n=20, stop_at=None, yaw0=0.0):
    """Person walks toward the (fixed) drone; the drone's yaw integrates the command."""
    start = np.array(start, float)
    u = (DRONE - start) / np.hypot(*(DRONE - start))
    yaw, log = yaw0, []
    for k in range(n):
        t = k * DT
        travel = speed * t if stop_at is None else min(speed * t, stop_at)
        p = start + u * travel
        cmd = policy.step(render(DRONE, yaw, people=[(p[0], p[1], PERSON_R)]), yaw, t)
        log.append((policy.state, cmd))
        yaw += cmd.yaw_rate * DT
    return log


def test_search_rotates_at_25_deg_s_and_hovers():
    pol = HeuristicPolicy()
    cmd = pol.step(render(DRONE, 0.0), 0.0, 0.0)
    assert pol.state is State.SEARCH
    assert cmd.yaw_rate == pytest.approx(math.radians(25)) and cmd.vx == cmd.vy == 0.0


def test_search_to_focus_on_approach():
    pol = HeuristicPolicy()
    log = approach(pol, speed=1.2, n=12)
    states = [s for s, _ in log]
    k = states.index(State.FOCUS)
    assert all(s is State.SEARCH for s in states[:k]) and k == 4
    assert pol.perceiver.moving_sensor == 0


def test_focus_to_search_after_lost_frames():
    s = HeuristicSettings(machine={"lost_frames": 10})
    pol = HeuristicPolicy(s)
    approach(pol, speed=1.2, n=8)
    assert pol.state is State.FOCUS
    empty = render(DRONE, 0.0)  # the person is gone
    for k in range(9):
        pol.step(empty, 0.0, 1.0 + k * DT)
        assert pol.state is State.FOCUS, k
    pol.step(empty, 0.0, 1.0 + 9 * DT)
    assert pol.state is State.SEARCH and pol.perceiver.moving_sensor is None


def test_focus_keeps_object_when_it_returns():
    pol = HeuristicPolicy()
    approach(pol, speed=1.2, n=8)
    person = render(DRONE, 0.0, people=[(5.0, 3.5, PERSON_R)])
    pol.step(render(DRONE, 0.0), 0.0, 2.0)
    pol.step(person, 0.0, 2.0 + DT)
    assert pol.state is State.FOCUS and pol.perceiver.lost == 0


def test_full_avoids_in_focus_away_from_person():
    pol = HeuristicPolicy(variant=Variant.FULL)
    log = approach(pol, speed=1.2, n=20)
    moving = [c for s, c in log if s is State.FOCUS and (c.vx or c.vy)]
    assert moving and all(c.vx < 0 for c in moving)  # person in front: fly back


def test_full_focus_turns_toward_off_centre_person():
    pol = HeuristicPolicy(variant=Variant.FOCUS_ONLY)
    log = approach(pol, speed=1.2, start=(6.0, 4.3), n=8)
    assert log[-1][0] is State.FOCUS
    assert any(c.yaw_rate > 0 for s, c in log if s is State.FOCUS)  # person to the left


@pytest.mark.parametrize("variant", list(Variant))
def test_variant_command_channels(variant):
    pol = HeuristicPolicy(variant=variant)
    log = approach(pol, speed=1.2, n=30, start=(5.8, 4.0))
    focus = [c for s, c in log if s is State.FOCUS]
    translating = any(c.vx or c.vy for _, c in log)
    if variant is Variant.AVOID_ONLY:
        assert not focus and all(c.yaw_rate == 0.0 for _, c in log) and translating
    elif variant is Variant.SEARCH_ONLY:
        assert focus and all(c.yaw_rate == 0.0 and c.vx == c.vy == 0.0 for c in focus)
    elif variant is Variant.FOCUS_ONLY:
        assert focus and not translating
    else:
        assert focus and translating


def test_avoid_only_uses_static_poc():
    pol = HeuristicPolicy(variant="avoid")
    approach(pol, speed=1.2, n=10)
    assert pol.perceiver.moving_sensor is None and pol.state is State.SEARCH


def test_reset_restores_initial_state():
    pol = HeuristicPolicy()
    a = [c for _, c in approach(pol, speed=1.2, n=15)]
    pol.reset()
    b = [c for _, c in approach(pol, speed=1.2, n=15)]
    assert a == b
