"""Basic avoidance (thesis section 4.4): column PoC -> polar segments ->
smoothing -> max/min features -> threshold -> regularisation.

Segments: 32 of 11.25 deg, segment ``k`` spanning ``[k w, (k+1) w)``
counter-clockwise from the drone's front (*choice*: edges on the sensors' FoV
borders, so each sensor fills exactly four segments with two columns each and
each blind wedge is exactly four segments: front 30, 31, 0, 1; blind 2-5; left
6-9; blind 10-13; back 14-17; blind 18-21; right 22-25; blind 26-29). A
segment's direction is its centre, ``(k + 0.5) w``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchme.policy.frames import BODY_COLUMN_ANGLES, N_SENSORS
from catchme.policy.settings import HeuristicSettings

#: Segments of the polar PoC histogram (thesis Fig. 4.10): its one home, the MPC's
#: and the generated C's (CATCHME_NSEG, CATCHME_MPC_NSEG, CATCHME_SAFETY_SEGMENTS) included.
N_SEGMENTS = 32
SEGMENT_WIDTH = 2 * np.pi / N_SEGMENTS
SEGMENT_ANGLES = (np.arange(N_SEGMENTS) + 0.5) * SEGMENT_WIDTH  # direction of each segment, rad
# Segment of each of the 32 columns, shape (4, 8).
COLUMN_SEGMENT = np.floor(BODY_COLUMN_ANGLES / SEGMENT_WIDTH + 1e-9).astype(int) % N_SEGMENTS
BLIND = np.ones(N_SEGMENTS, dtype=bool)
BLIND[COLUMN_SEGMENT.ravel()] = False

_DEFAULT = HeuristicSettings()


def poc(d, moving, settings: HeuristicSettings = _DEFAULT):
    """Probability of collision of a distance (eq. 4.10-4.13), vectorised.

    ``1 - d^2/9`` for ``|d| < 2.5`` toward the moving object, else
    ``1 - d^2/4`` for ``|d| < 2``; 0 outside (the moving curve jumps from 0.31
    to 0 at 2.5 m, as written). NaN (nothing seen in range) gives 0.

    Parameters
    ----------
    d : array_like
        Distances (m).
    moving : bool or array_like of bool
        Whether the distance lies in the moving-object sensor; broadcast with d.
    """
    d = np.asarray(d, dtype=float)
    moving = np.asarray(moving, dtype=bool)
    scale = np.where(moving, settings.histogram.moving_scale, settings.histogram.static_scale)
    rng = np.where(moving, settings.histogram.moving_range, settings.histogram.static_range)
    with np.errstate(invalid="ignore"):
        inside = np.abs(d) < rng
        out = np.where(inside, 1.0 - d * d / scale, 0.0)
    return np.where(np.isfinite(d), out, 0.0)


def column_stats(frames: np.ndarray, rows=_DEFAULT.histogram.rows) -> tuple[np.ndarray, np.ndarray]:
    """Per-column min and mean of valid distances, each shape (4, 8), NaN if none."""
    sub = frames[:, list(rows), :]
    valid = np.isfinite(sub)
    n = valid.sum(axis=1)
    col_min = np.where(valid, sub, np.inf).min(axis=1)
    col_sum = np.where(valid, sub, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        col_mean = np.where(n > 0, col_sum / np.maximum(n, 1), np.nan)
    col_min = np.where(n > 0, col_min, np.nan)
    return col_min, col_mean


def column_poc(col_min, col_mean, moving_sensor: int | None, settings: HeuristicSettings = _DEFAULT):
    """Column PoC = w PoC(min) + (1 - w) PoC(mean), shape (4, 8)."""
    moving = np.zeros((N_SENSORS, 1), dtype=bool)
    if moving_sensor is not None:
        moving[moving_sensor] = True
    w = settings.histogram.min_weight
    return w * poc(col_min, moving, settings) + (1 - w) * poc(col_mean, moving, settings)


def polar_segments(col_values, blind_value: float = 1.0, reduce=np.maximum) -> np.ndarray:
    """Place the 32 column values in the 32-segment polar array, shape (32,).

    Two columns share each seen segment; ``reduce`` combines them: the larger
    PoC counts (*choice*: the conservative one), and for distances
    ``np.minimum`` keeps the nearer. Blind segments get ``blind_value``.
    """
    # Start from the reduction's identity: -inf for a maximum, +inf for a minimum.
    seg = np.full(N_SEGMENTS, np.inf if reduce is np.minimum else -np.inf)
    reduce.at(seg, COLUMN_SEGMENT.ravel(), np.asarray(col_values, float).ravel())
    seg[BLIND] = blind_value
    return seg


def smooth(segments, window: int = 5, blind=None) -> np.ndarray:
    """Max-average smoothing: each segment becomes the mean of its own value and
    the maximum over a circular window centred on it (Figure 4.10: own 0.74,
    window maximum 0.85 -> 0.795).

    Parameters
    ----------
    segments : array_like, shape (n,)
    window : int
        Odd window length.
    blind : array_like of bool, optional
        Segments left out of the neighbours' window maximum and left unchanged
        (the ``histogram.blind_in_smoothing=False`` reading; see HeuristicSettings).
    """
    x = np.asarray(segments, dtype=float)
    half = window // 2
    src = x if blind is None else np.where(blind, -np.inf, x)
    idx = (np.arange(x.size)[None, :] + np.arange(-half, half + 1)[:, None]) % x.size  # (window, n)
    wmax = np.maximum(src[idx].max(axis=0), x)  # the window always holds the segment itself
    out = 0.5 * (x + wmax)
    if blind is not None:
        out = np.where(blind, x, out)
    return out


@dataclass(frozen=True)
class Decision:
    """Outcome of one basic-avoidance step.

    Attributes
    ----------
    max_poc : float
        Highest PoC (nearest object), over seen segments unless ``decision.blind_in_max``.
    min_poc : float
    min_segment : int
        Most open segment.
    segment : int or None
        Segment flown toward after regularisation; None when hovering.
    avoiding : bool
        The maximum exceeded the threshold.
    """

    max_poc: float
    min_poc: float
    min_segment: int
    segment: int | None
    avoiding: bool


def _min_segment(smoothed: np.ndarray, threat: int) -> int:
    """Most open segment; among ties the one most nearly opposite the threat
    (*choice*: the thesis takes "the" minimum; ties are common in open space)."""
    lo = smoothed.min()
    ties = np.flatnonzero(smoothed <= lo + 1e-12)
    if ties.size == 1:
        return int(ties[0])
    opposite = (threat + N_SEGMENTS // 2) % N_SEGMENTS
    gap = np.abs((ties - opposite + N_SEGMENTS // 2) % N_SEGMENTS - N_SEGMENTS // 2)
    return int(ties[np.argmin(gap)])


def decide(smoothed: np.ndarray, previous: int | None, settings: HeuristicSettings = _DEFAULT) -> Decision:
    """Features, threshold and regularisation of the smoothed array."""
    seen = ~BLIND if not settings.decision.blind_in_max else np.ones(N_SEGMENTS, bool)
    masked = np.where(seen, smoothed, -np.inf)
    threat = int(np.argmax(masked))
    max_poc = float(masked[threat])
    min_seg = _min_segment(smoothed, threat)
    min_poc = float(smoothed[min_seg])
    if max_poc <= settings.decision.threshold:
        return Decision(max_poc, min_poc, min_seg, None, False)
    segment = min_seg
    # Regularisation: stay on the previous direction unless the new one is
    # considerably better, so near-equal directions do not alternate.
    if previous is not None and smoothed[previous] - min_poc <= settings.regularisation.margin:
        segment = previous
    return Decision(max_poc, min_poc, min_seg, segment, True)


def escape_velocity(segment: int | None, speed: float) -> tuple[float, float]:
    """Body-frame velocity toward a segment's direction (hover for None)."""
    if segment is None:
        return 0.0, 0.0
    ang = SEGMENT_ANGLES[segment]
    return float(speed * np.cos(ang)), float(speed * np.sin(ang))
