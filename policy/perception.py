"""The perception half of the heuristic: clustering, moving-object detection,
the SEARCH/FOCUS state machine's tracking and the PoC histogram.

The heuristic's decision and the MPC both start from the ``Perception`` this
produces, so they see the world through the very same stages.
"""
from __future__ import annotations

import math

import numpy as np

from catchme.policy import poc_histogram as ph
from catchme.policy.clustering import ClusterFeatures, cluster_features_all
from catchme.policy.detector import RangeQueueDetector
from catchme.policy.frames import sanitize
from catchme.policy.moving import MovingObjectDetector, object_bearing, world_position
from catchme.policy.settings import DetectorKind, FocusExit, HeuristicSettings
from catchme.policy.types import Perception, State, TrackedObject


def histogram(frames: np.ndarray, moving_sensor: int | None, settings: HeuristicSettings):
    """Column stats, column PoC, raw and smoothed polar arrays, free distance
    (:func:`catchme.policy.poc_histogram.histogram` has them all, the blind mask included)."""
    h = ph.histogram(frames, moving_sensor, settings)
    return h.column_min, h.column_mean, h.column_poc, h.segments, h.smoothed, h.free_distance


def make_detector(settings: HeuristicSettings):
    """The moving-object detector ``settings.detector.kind`` names."""
    if settings.detector.kind is DetectorKind.RANGE_QUEUE:
        return RangeQueueDetector(settings)
    return MovingObjectDetector(settings)


class Perceiver:
    """SEARCH/FOCUS tracking over frame sets (thesis Figure 4.1).

    With ``machine.focus_exit = LOST_FRAMES`` FOCUS ends here, after ``machine.lost_frames``
    frames without the object. With ``QUIET_FRAMES`` (the C app) it ends on the
    decision stage's word: the caller reports each FOCUS frame's decision with
    :meth:`end_frame`.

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
        self.detector = make_detector(self.settings)
        self.reset()

    def reset(self) -> None:
        self.detector.reset()
        self.state = State.SEARCH
        self.moving_sensor: int | None = None
        self.lost = 0
        self.quiet = 0  # FocusExit.QUIET_FRAMES: quiet FOCUS frames so far
        self.just_detected = False
        self._last_pos: np.ndarray | None = None  # world frame, for the velocity
        self._last_t: float | None = None
        self._last_distance = math.nan
        self.focus_features: ClusterFeatures | None = None

    def start_focus(self, sensor: int) -> None:
        """Begin in FOCUS on ``sensor`` (0-3), as the detector's switch does,
        for a flight whose detection happened before it starts (the thesis's
        focus logs: the drone holds still with the person in front at their
        first tracked sample)."""
        if not self.detect:
            raise ValueError("this variant never leaves SEARCH: it cannot start in FOCUS")
        if sensor not in range(4):
            raise ValueError(f"sensor must be 0-3 (front, left, back, right), got {sensor!r}")
        self.detector.reset()
        self.state, self.moving_sensor, self.lost, self.quiet = State.FOCUS, int(sensor), 0, 0
        self._last_distance, self._last_pos = math.nan, None

    def _track(self, feat: ClusterFeatures | None, yaw: float, t: float) -> TrackedObject | None:
        s = self.settings
        ok = (feat is not None and feat.is_object
              and (not s.machine.focus_gated or not math.isfinite(self._last_distance)
                   or abs(feat.min_distance - self._last_distance) <= s.machine.focus_gate))
        if not ok:
            self.lost += 1
            self.focus_features = None
            if s.machine.focus_exit is FocusExit.LOST_FRAMES and self.lost >= s.machine.lost_frames:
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
        f = sanitize(frames, s.inputs.max_range, s.inputs.zero_is_valid)
        tracked = None
        self.just_detected = False
        if self.detect:
            feats = cluster_features_all(f, s)
            if self.state is State.SEARCH:
                sensor = self.detector.update(f, yaw, t, feats)
                if sensor is not None:
                    self.state, self.moving_sensor, self.lost, self.quiet = State.FOCUS, sensor, 0, 0
                    self.just_detected = True
                    self.detector.reset()
                    self._last_distance = math.nan
                    self._last_pos = None
            if self.state is State.FOCUS:
                tracked = self._track(feats[self.moving_sensor], yaw, t)
        h = ph.histogram(f, self.moving_sensor, s)
        return Perception(f, h.column_min, h.column_mean, h.column_poc, h.segments, h.smoothed,
                          h.free_distance, h.blind, tracked)

    def end_frame(self, avoiding: bool) -> None:
        """Report a frame's decision (``Decision.avoiding``); with
        ``machine.focus_exit = QUIET_FRAMES`` in FOCUS, a quiet frame after
        ``machine.quiet_frames`` earlier ones returns to SEARCH (c-app/avoidance.c
        closest_area_avoidance: AbortCounter, never reset by avoiding frames).
        A no-op otherwise."""
        s = self.settings
        if s.machine.focus_exit is not FocusExit.QUIET_FRAMES or self.state is not State.FOCUS or avoiding:
            return
        if self.quiet >= s.machine.quiet_frames:
            self.state, self.moving_sensor, self.quiet = State.SEARCH, None, 0
            self._last_pos, self._last_distance = None, math.nan
            self.focus_features = None
        else:
            self.quiet += 1
