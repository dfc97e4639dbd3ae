"""Moving-object classification (thesis 4.2) and the focus PID (4.3)."""
import math

import numpy as np
import pytest

from catchme.eval.studies.synthetic import render
from catchme.policy import FocusPID, HeuristicSettings, MovingObjectDetector, focus_error, sanitize
from catchme.policy.moving import world_position
from catchme.policy.settings import SpeedEstimate
from catchme.policy.clustering import cluster_features
from catchme.policy.frames import FRAME_PERIOD
from catchme.eval.studies.scenes import PERSON_R

DT = FRAME_PERIOD


def run_detector(person_path, yaw_rate, n=30, drone=(3.5, 3.5), settings=None):
    det = MovingObjectDetector(settings)
    hits = []
    for k in range(n):
        yaw = yaw_rate * k * DT
        frames = sanitize(render(drone, yaw, people=[(*person_path(k * DT), PERSON_R)]))
        s = det.update(frames, yaw, k * DT)
        if s is not None:
            hits.append((k, s))
            det.reset()
    return hits


def test_world_position_is_yaw_compensated():
    f = np.full((8, 8), 3.5)
    f[2:6, 3:5] = 1.0
    feat = cluster_features(f)
    p0 = world_position(0, feat, 0.0)
    p1 = world_position(1, feat, -np.pi / 2)  # left sensor after turning right by 90 deg
    np.testing.assert_allclose(p0, p1, atol=1e-12)
    np.testing.assert_allclose(p0, [np.cos(feat_angle(feat)) * feat.mean_distance,
                                    np.sin(feat_angle(feat)) * feat.mean_distance])


def feat_angle(feat):
    return (3.5 - feat.center_col) * math.radians(5.625)


@pytest.mark.parametrize("yaw_rate_deg", [0.0, 25.0, 50.0])
def test_static_person_while_rotating_is_not_moving(yaw_rate_deg):
    # A person 1 m away, one full turn: the net-displacement speed cancels the
    # centre column's flicker (docs/perception.md has the rates farther away).
    n = int(15 * 360 / max(yaw_rate_deg, 25.0))
    assert run_detector(lambda t: (4.5, 3.5), math.radians(yaw_rate_deg), n=n) == []


@pytest.mark.parametrize("mode", list(SpeedEstimate))
def test_static_person_without_rotation_is_not_moving(mode):
    s = HeuristicSettings(detector={"speed_estimate": mode})
    assert run_detector(lambda t: (5.5, 3.9), 0.0, n=60, settings=s) == []


def test_consecutive_estimate_counts_column_flicker():
    # The literal reading sums every one-column flicker as motion: with a
    # person 1.5 m away and 25 deg/s it fires where the net estimate does not.
    s = HeuristicSettings(detector={"speed_estimate": SpeedEstimate.CONSECUTIVE})
    assert run_detector(lambda t: (5.0, 3.5), math.radians(25.0), n=60, settings=s)


@pytest.mark.parametrize("speed, sensor, start", [
    (1.0, 0, (6.0, 3.5)),  # from the front
    (1.5, 1, (3.5, 6.0)),  # from the left
    (1.0, 2, (1.0, 3.5)),  # from behind
])
def test_approaching_person_detected_in_its_sensor(speed, sensor, start):
    start = np.array(start)
    direction = (np.array([3.5, 3.5]) - start) / np.hypot(*(np.array([3.5, 3.5]) - start))
    hits = run_detector(lambda t: start + direction * speed * t, 0.0, n=20)
    assert hits and hits[0][1] == sensor
    assert hits[0][0] == 4  # the first frame with a full queue of 5


def test_slow_person_below_threshold():
    start = np.array([6.0, 3.5])
    assert run_detector(lambda t: start + np.array([-0.3 * t, 0.0]), 0.0, n=30) == []


def test_queue_needs_consecutive_object_frames():
    det = MovingObjectDetector()
    f = np.full((4, 8, 8), np.nan)
    for k in range(4):
        f[0] = np.nan
        f[0, 2:6, 3:5] = 2.0 - 0.1 * k
        assert det.update(f, 0.0, k * DT) is None
    f[0] = np.nan  # the object vanishes: the queue restarts
    assert det.update(f, 0.0, 4 * DT) is None
    f[0, 2:6, 3:5] = 1.5
    assert det.update(f, 0.0, 5 * DT) is None


@pytest.mark.parametrize("col, expected_sign", [(0, 1), (1, 1), (2, 1), (3, 0), (4, 0), (5, -1), (7, -1)])
def test_focus_error_sign_and_deadband(col, expected_sign):
    e = focus_error(col, HeuristicSettings())
    assert np.sign(e) == expected_sign
    if expected_sign:
        assert abs(e) == pytest.approx(abs(3.5 - col) * math.radians(5.625))


def test_focus_pid_turns_toward_object_and_saturates():
    s = HeuristicSettings(focus={"kp": 4.0, "kd": 0.0})
    pid = FocusPID(s)
    assert pid.update(focus_error(0, s), 0.0) == pytest.approx(4.0 * math.radians(19.6875))
    big = FocusPID(HeuristicSettings(focus={"kp": 100.0}))
    assert big.update(1.0, 0.0) == pytest.approx(s.limits.max_yaw_rate)


def test_focus_pid_integral_and_derivative():
    s = HeuristicSettings(focus={"kp": 0.0, "ki": 2.0, "kd": 0.5})
    pid = FocusPID(s)
    assert pid.update(0.1, 0.0) == 0.0  # no dt yet
    assert pid.update(0.1, 0.1) == pytest.approx(2.0 * 0.01)
    assert pid.update(0.3, 0.2) == pytest.approx(2.0 * 0.04 + 0.5 * 2.0)
