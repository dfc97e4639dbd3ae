"""The C app's moving-object detector: a queue of the closest distance per
sensor (``c-app/mapping.c`` mapObjectMovement, findMovingObject;
``c-app/queue_drone.c`` mean_Speed_Between_Objects).

Per sensor, each SEARCH frame whose cluster is an object appends the
cluster's closest distance (range only: no bearing, no yaw); a frame without
an object appends the last entry ``detector.range_padding`` times (a non-empty queue
only), which flattens the queue so a flickering object reads as still. When
an object frame leaves the queue full, the score

    sum over k of |q[k] - q[(k + gap) % n]|, pairs >= range_pair_max dropped,
    divided by (n - 1) * range_period

(n = ``detector.queue_length``, oldest first; the pairs wrap around, so the last two
entries are compared with the first two) above ``detector.speed_threshold``
makes that sensor the moving-object sensor. With several at once, the first
in ``detector.priority`` wins (C: front, left, back, right).

The C's position gate (``|x|, |y| < 4`` m from yaw and column angle) always
passes, since its ObjectDistance is at most 3 m, so it is left out.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from catchme.policy.clustering import ClusterFeatures, cluster_features_all
from catchme.policy.frames import N_SENSORS
from catchme.policy.settings import HeuristicSettings


def range_score(queue, gap: int = 2, pair_max: float = 0.5, period: float = 0.05,
                single: bool = False) -> float:
    """The C's mean_Speed_Between_Objects on a full queue.

    Parameters
    ----------
    queue : array_like, shape (n,)
        Closest distances (m), oldest first.
    gap : int
        Entries compared are ``gap`` apart, circularly.
    pair_max : float
        Pairs differing by this much or more are dropped (m).
    period : float
        The nominal frame period (s) the sum is divided by, times ``n - 1``.
    single : bool
        Accumulate in float32, in the C's order, as on the STM32.

    Returns
    -------
    float
        The score (m/s by the C's reading).
    """
    typ = np.float32 if single else np.float64
    q = np.asarray(queue, dtype=typ)
    n = q.size
    g = gap % n if n else 0
    diff = np.abs(q - np.concatenate((q[g:], q[:g])))  # np.roll(q, -gap)
    kept = np.where(diff < typ(pair_max), diff, typ(0))
    total = np.cumsum(kept, dtype=typ)[-1]  # sequential, as the C's loop
    return float(total / (typ(n - 1) * typ(period)))


class RangeQueueDetector:
    """Per-sensor queues of the closest distance (SEARCH state); the same
    interface as :class:`catchme.policy.moving.MovingObjectDetector`.

    Parameters
    ----------
    settings : HeuristicSettings
        ``detector.queue_length``, ``detector.range_pair_gap``, ``detector.range_pair_max``,
        ``detector.range_period``, ``detector.range_padding``, ``detector.speed_threshold``,
        ``detector.priority``, ``single_precision``.
    """

    def __init__(self, settings: HeuristicSettings | None = None):
        self.settings = settings or HeuristicSettings()
        self._queues = [deque(maxlen=self.settings.detector.queue_length) for _ in range(N_SENSORS)]
        self.speeds = np.zeros(N_SENSORS)  # last score per sensor

    def reset(self) -> None:
        """Empty every queue (mapping.c: on the first FOCUS frame)."""
        for q in self._queues:
            q.clear()
        self.speeds[:] = 0.0

    def queue(self, sensor: int) -> np.ndarray:
        """A sensor's queue, oldest first, shape (len,)."""
        return np.array(self._queues[sensor], dtype=float)

    def push(self, sensor: int, feat: ClusterFeatures | None) -> float | None:
        """One sensor's frame; the score when an object frame fills the queue."""
        s, q = self.settings, self._queues[sensor]
        if feat is None or not feat.is_object:
            if q:
                q.extend([q[-1]] * s.detector.range_padding)
            return None
        q.append(feat.min_distance)
        if len(q) < q.maxlen:
            return None
        d = s.detector
        score = range_score(q, d.range_pair_gap, d.range_pair_max, d.range_period, s.single_precision)
        self.speeds[sensor] = score
        return score

    def update(self, frames: np.ndarray, yaw: float, t: float,
               features: list[ClusterFeatures | None] | None = None) -> int | None:
        """Feed one sanitised frame set (4, 8, 8); return the moving sensor or
        None. ``yaw`` and ``t`` are unused: the queue holds range only."""
        s = self.settings
        if features is None:
            features = cluster_features_all(frames, s)
        hits = []
        for k in range(N_SENSORS):
            score = self.push(k, features[k])
            if score is not None and score > s.detector.speed_threshold:
                hits.append(k)
        if not hits:
            return None
        if s.detector.priority is None:
            return min(hits, key=lambda k: features[k].min_distance)
        return min(hits, key=s.detector.priority.index)
