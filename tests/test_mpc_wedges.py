"""catchme.mpc.wedges: the yaw that keeps a seen threat out of the blind wedges."""
import math

import numpy as np
import pytest

from catchme.mpc.wedges import WedgeKeeper, WedgeSettings, axis_offset, closing_bearing, yaw_offset
from catchme.policy.avoidance import BLIND, SEGMENT_ANGLES
from catchme.policy.frames import FRAME_PERIOD

D = math.radians


@pytest.mark.parametrize("bearing, offset", [
    (0.0, 0.0), (30.0, 30.0), (-30.0, -30.0), (60.0, -30.0), (90.0, 0.0), (100.0, 10.0),
    (-100.0, -10.0), (180.0, 0.0), (-170.0, 10.0), (44.0, 44.0), (46.0, -44.0), (765.0, -45.0),  # 765 = 45 + 2 turns: a tie goes to the next axis
])
def test_axis_offset_is_from_the_nearest_sensor_axis(bearing, offset):
    assert math.degrees(axis_offset(D(bearing))) == pytest.approx(offset, abs=1e-9)


@pytest.mark.parametrize("bearing, deadband, turn", [
    (5.0, 11.25, 0.0), (11.25, 11.25, 0.0), (20.0, 11.25, 8.75), (-20.0, 11.25, -8.75),
    (44.0, 11.25, 32.75), (70.0, 11.25, -8.75), (20.0, 0.0, 20.0),
])
def test_yaw_offset_turns_only_beyond_the_dead_band(bearing, deadband, turn):
    assert math.degrees(yaw_offset(D(bearing), D(deadband))) == pytest.approx(turn, abs=1e-6)


def _closing(**at):
    c = np.zeros(32)
    for j, v in at.items():
        c[int(j[1:])] = v
    return c


SEEN = [j for j in range(32) if not BLIND[j]]
WEDGE = [j for j in range(32) if BLIND[j]]


@pytest.mark.parametrize("closing, free, expect", [
    (_closing(), np.full(32, 2.0), None),  # nothing closes
    (_closing(**{f"s{SEEN[0]}": 0.4}), np.full(32, 2.0), None),  # below closing_min
    (_closing(**{f"s{SEEN[0]}": 1.0, f"s{SEEN[5]}": 2.0}), np.full(32, 2.0), SEEN[5]),  # the fastest
    (_closing(**{f"s{SEEN[5]}": 2.0}), np.where(np.arange(32) == SEEN[5], 3.5, 2.0), None),  # beyond max_range
    (_closing(**{f"s{SEEN[5]}": 2.0}), np.where(np.arange(32) == SEEN[5], np.inf, 2.0), None),  # nothing in range
    (_closing(**{f"s{WEDGE[0]}": 3.0, f"s{SEEN[2]}": 1.0}), np.full(32, 2.0), SEEN[2]),  # blind segments never
    (_closing(**{f"s{SEEN[1]}": np.nan, f"s{SEEN[2]}": 1.0}), np.full(32, 2.0), SEEN[2]),  # NaN ignored
    (np.ones(31), np.full(32, 2.0), None),  # wrong length
])
def test_closing_bearing_picks_the_fastest_seen_segment_in_range(closing, free, expect):
    got = closing_bearing(closing, free, WedgeSettings())
    assert (got is None) if expect is None else got == pytest.approx(SEGMENT_ANGLES[expect])


@pytest.mark.parametrize("yaw_rate, seen", [(0.0, True), (D(9.0), True), (D(-9.0), True), (D(11.0), False),
                                            (D(-30.0), False), (math.nan, False)])
def test_no_closing_sighting_while_turning(yaw_rate, seen):
    got = closing_bearing(_closing(**{f"s{SEEN[3]}": 1.5}), np.full(32, 2.0), WedgeSettings(), yaw_rate)
    assert (got is not None) == seen


def test_keeper_remembers_the_world_bearing_then_forgets():
    k = WedgeKeeper(WedgeSettings(enabled=True, hold_time=1.0, deadband=0.0))
    assert k.update(0.0, 0.0, None) is None  # nothing seen yet
    assert k.update(0.0, 0.0, D(40.0)) == pytest.approx(D(40.0))  # mid-wedge side of the front axis
    # the drone has turned 30 deg toward it: 10 deg to go, from memory
    assert k.update(D(30.0), 0.5, None) == pytest.approx(D(10.0))
    # turned past the wedge's middle: the left sensor's axis is now the nearer one
    assert k.update(D(-20.0), 0.9, None) == pytest.approx(D(-30.0))
    assert k.update(0.0, 1.01, None) is None  # held for hold_time only
    assert k.update(0.0, 2.0, D(-50.0)) == pytest.approx(D(40.0))  # a new sighting
    k.reset()
    assert k.update(0.0, 2.1, None) is None


@pytest.mark.parametrize("yaw, bearing", [(math.nan, 0.3), (0.0, math.nan), (0.0, math.inf)])
def test_keeper_ignores_non_finite_sightings(yaw, bearing):
    k = WedgeKeeper(WedgeSettings(enabled=True))
    assert k.update(yaw, 0.0, bearing) is None


def test_disabled_keeper_gives_nothing():
    assert WedgeKeeper().update(0.0, 0.0, D(40.0)) is None  # off by default
    assert WedgeKeeper(WedgeSettings(enabled=False)).update(0.0, 0.0, D(40.0)) is None


@pytest.mark.parametrize("field, value, match", [
    ("hold_time", -1.0, "hold_time"), ("deadband", D(45.0), "deadband"), ("deadband", math.nan, "deadband"),
    ("closing_min", -0.1, "closing_min"), ("max_range", 0.0, "max_range"), ("max_range", math.inf, "max_range"),
    ("max_turn_rate", -0.1, "max_turn_rate"),
])
def test_settings_are_checked(field, value, match):
    with pytest.raises(ValueError, match=match):
        WedgeSettings(**{field: value})


@pytest.mark.parametrize("variant, enabled, ref0, ref_rate", [
    ("avoid", True, 40.0 - 11.25, 0.0),  # a threat seen at 40 deg: the front axis turned toward it
    ("avoid", False, 0.0, 0.0),  # off: the heading held
    ("full", True, 40.0 - 11.25, 0.0),  # in place of the search rotation
    ("full", False, 0.0, None),  # off: the search rotation
    ("focus", True, 0.0, None),  # the focus variant never uses it
])
def test_the_policy_flies_the_keepers_reference(variant, enabled, ref0, ref_rate):
    from catchme.mpc import MpcPolicy
    from catchme.mpc.qp import param_slices

    pol = MpcPolicy(variant=variant, wedges=WedgeSettings(enabled=enabled))
    empty = np.full((4, 8, 8), np.nan)  # nothing in range: no sighting of its own
    pol.step(empty, 0.0, 0.0)
    pol.wedges.world_bearing, pol.wedges.seen_at = D(40.0), 0.0  # as if seen at 40 deg a frame ago
    pol.step(empty, 0.0, FRAME_PERIOD)
    sl = param_slices()
    assert math.degrees(float(pol.params[sl["ref0"]][0])) == pytest.approx(ref0, abs=1e-6)
    search = pol.heuristic_settings.machine.search_yaw_rate
    assert float(pol.params[sl["ref_rate"]][0]) == pytest.approx(search if ref_rate is None else ref_rate)


def test_axis_step_is_the_sensors_spacing():
    from catchme.mpc.wedges import AXIS_STEP
    from catchme.policy.frames import SENSOR_ANGLES
    assert np.allclose(np.diff(SENSOR_ANGLES), AXIS_STEP) and SENSOR_ANGLES[0] == 0.0
