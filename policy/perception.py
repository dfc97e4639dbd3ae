"""The perception half of the heuristic: clustering, moving-object detection,
the SEARCH/FOCUS state machine's tracking and the PoC histogram.

The heuristic's decision and the MPC both start from the ``Perception`` this
produces, so they see the world through the very same stages.
"""
from __future__ import annotations

import math

import numpy as np

from policy import avoidance as av
from policy.clustering import ClusterFeatures, cluster_features_all
from policy.frames import sanitize
from policy.moving import MovingObjectDetector, object_bearing, world_position
from policy.settings import HeuristicSettings
from policy.types import Perception, State, TrackedObject


def histogram(frames: np.ndarray, moving_sensor: int | None, settings: HeuristicSettings):
    """Column stats, column PoC, raw and smoothed polar arrays, free distance."""
    col_min, col_mean = av.column_stats(frames, settings.avoid_rows)
    cpoc = av.column_poc(col_min, col_mean, moving_sensor, settings)
    segments = av.polar_segments(cpoc, settings.blind_poc)
    smoothed = av.smooth(segments, settings.smoothing_window,
                         None if settings.blind_in_smoothing else av.BLIND)
    free = av.polar_segments(np.where(np.isfinite(col_min), col_min, np.inf), np.nan, np.minimum)
    return col_min, col_mean, cpoc, segments, smoothed, free


class Perceiver:
    """SEARCH/FOCUS tracking over frame sets (thesis Figure 4.1).

    Parameters
    ----------
    settings : HeuristicSettings
    detect : bool
        Run moving-object detection and focus tracking. False for the
        avoidance-only variant, which never leaves SEARCH and never has a
        moving-object sensor.
    """

    def __init__(self, settings: HeuristicSettings | None = None, detect: bool = True):
        self.settings = settings or HeuristicSettings()
        self.detect = detect
        self.detector = MovingObjectDetector(self.settings)
        self.reset()

    def reset(self) -> None:
        self.detector.reset()
        self.state = State.SEARCH
        self.moving_sensor: int | None = None
        self.lost = 0
        self.just_detected = False
        self._last_pos: np.ndarray | None = None  # world frame, for the velocity
        self._last_t: float | None = None
        self._last_distance = math.nan
        self.focus_features: ClusterFeatures | None = None

    def _track(self, feat: ClusterFeatures | None, yaw: float, t: float) -> TrackedObject | None:
        s = self.settings
        ok = (feat is not None and feat.is_object
              and (not math.isfinite(self._last_distance)
                   or abs(feat.min_distance - self._last_distance) <= s.focus_gate))
        if not ok:
            self.lost += 1
            self.focus_features = None
            if self.lost >= s.lost_frames:
                self.state, self.moving_sensor = State.SEARCH, None
                self._last_pos, self._last_distance = None, math.nan
            return None
        self.lost = 0
        self.focus_features = feat
        self._last_distance = feat.min_distance
        sensor = self.moving_sensor
        pos_w = world_position(sensor, feat, yaw)
        vel_w = np.zeros(2)
        if self._last_pos is not None and t > self._last_t:
            vel_w = (pos_w - self._last_pos) / (t - self._last_t)
        self._last_pos, self._last_t = pos_w, t
        c, s_ = math.cos(-yaw), math.sin(-yaw)
        rot = np.array([[c, -s_], [s_, c]])  # world -> body
        bearing = object_bearing(sensor, feat)
        return TrackedObject(sensor, bearing, feat.min_distance, rot @ pos_w, rot @ vel_w, feat.center_col)

    def update(self, frames, yaw: float, t: float) -> Perception:
        """One frame set (raw; it is sanitised here) -> Perception."""
        s = self.settings
        f = sanitize(frames, s.max_range)
        tracked = None
        self.just_detected = False
        if self.detect:
            feats = cluster_features_all(f, s)
            if self.state is State.SEARCH:
                sensor = self.detector.update(f, yaw, t, feats)
                if sensor is not None:
                    self.state, self.moving_sensor, self.lost = State.FOCUS, sensor, 0
                    self.just_detected = True
                    self.detector.reset()
                    self._last_distance = math.nan
                    self._last_pos = None
            if self.state is State.FOCUS:
                tracked = self._track(feats[self.moving_sensor], yaw, t)
        col_min, col_mean, cpoc, seg, smoothed, free = histogram(f, self.moving_sensor, s)
        return Perception(f, col_min, col_mean, cpoc, seg, smoothed, free, av.BLIND, tracked)
