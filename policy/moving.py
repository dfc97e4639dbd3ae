"""Moving-object classification with per-sensor position queues (thesis 4.2).

Each sensor keeps a queue of the world-frame position of its object cluster,
x = cos(yaw + sensorAngle + columnAngle) * distance (eq. 4.8), y likewise with
sin (eq. 4.9). Only the drone's yaw is compensated, not its translation, as in
the thesis. When a queue is full, the mean distance between consecutive
entries over their time span is a speed; above the threshold that sensor holds
a moving object.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from catchme.policy.clustering import ClusterFeatures, cluster_features_all
from catchme.policy.frames import COLUMN_ANGLES, N_SENSORS, SENSOR_ANGLES
from catchme.policy.settings import HeuristicSettings, SpeedEstimate


def object_bearing(sensor: int, feat: ClusterFeatures) -> float:
    """Body-frame azimuth of a cluster's centre column (rad)."""
    return float(SENSOR_ANGLES[sensor] + COLUMN_ANGLES[feat.center_col])


def world_position(sensor: int, feat: ClusterFeatures, yaw: float) -> np.ndarray:
    """Eq. 4.8/4.9: the object's yaw-compensated position, shape (2,).

    The distance is the cluster's mean distance (*choice*: the thesis says
    "objectDistance"; the mean of the cluster's zones is less noisy than its
    closest zone, and noise reads as speed here).
    """
    ang = yaw + object_bearing(sensor, feat)
    return feat.mean_distance * np.array([np.cos(ang), np.sin(ang)])


class MovingObjectDetector:
    """Per-sensor queues of world-frame object positions (SEARCH state).

    Parameters
    ----------
    settings : HeuristicSettings
    """

    def __init__(self, settings: HeuristicSettings | None = None):
        self.settings = settings or HeuristicSettings()
        self._queues = [deque(maxlen=self.settings.detector.queue_length) for _ in range(N_SENSORS)]
        self.speeds = np.zeros(N_SENSORS)  # last speed estimate per sensor, m/s

    def reset(self) -> None:
        """Empty every queue (on entering FOCUS, and when restarting)."""
        for q in self._queues:
            q.clear()
        self.speeds[:] = 0.0

    def push(self, sensor: int, feat: ClusterFeatures | None, yaw: float, t: float) -> float | None:
        """Add one sensor's cluster; return its speed once the queue is full."""
        q = self._queues[sensor]
        if feat is None or not feat.is_object:
            q.clear()  # the object left: its track restarts
            return None
        p = world_position(sensor, feat, yaw)
        if q and np.hypot(*(p - q[-1][1])) > self.settings.detector.max_step:
            q.clear()  # a jump to another object, not motion
        q.append((t, p))
        if len(q) < q.maxlen:
            return None
        span = q[-1][0] - q[0][0]
        if span <= 0:
            return None
        pts = np.array([e[1] for e in q])
        if self.settings.detector.speed_estimate is SpeedEstimate.NET:
            speed = float(np.hypot(*(pts[-1] - pts[0])) / span)
        else:
            # "mean distance between the stored objects" times the frame rate,
            # with the measured frame interval in place of the nominal rate.
            steps = np.hypot(*np.diff(pts, axis=0).T)
            speed = float(steps.mean() / (span / (len(q) - 1)))
        self.speeds[sensor] = speed
        return speed

    def update(self, frames: np.ndarray, yaw: float, t: float,
               features: list[ClusterFeatures | None] | None = None) -> int | None:
        """Feed one sanitised frame set; return the moving sensor or None.

        When several sensors exceed the threshold, the one with the closest
        object wins (it is the most dangerous).
        """
        if features is None:
            features = cluster_features_all(frames, self.settings)
        best, best_d = None, np.inf
        for s in range(N_SENSORS):
            speed = self.push(s, features[s], yaw, t)
            if speed is not None and speed > self.settings.detector.speed_threshold:
                if features[s].min_distance < best_d:
                    best, best_d = s, features[s].min_distance
        return best
