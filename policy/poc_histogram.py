"""The PoC histogram, every reading of it: column statistics, column PoC,
polar segments and smoothing, selected by :class:`HeuristicSettings`.

With the prose reading's settings (the defaults) each stage calls the
functions of :mod:`catchme.policy.avoidance` unchanged, so ``as_written`` is bit for
bit what it was; the C app's and the Python controller's rules (issue 11,
docs/perception.md audit table) are the other branches. Shapes: a frame set
is (4, 8, 8) (sensor front/left/back/right, row, column; NaN invalid), the
per-column arrays are (4, 8), the polar arrays (32,).
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from catchme.policy import avoidance as av
from catchme.policy.avoidance import N_SEGMENTS
from catchme.policy.frames import FOV_DEG, N_COLS, N_SENSORS, SENSOR_ANGLES_DEG
from catchme.policy.settings import HeuristicSettings, SegmentCombine, SmoothingKind

# c-app/avoidance.c fill_sensor_data walks the sensors right, back, left, front
# and the columns 0..7; only the order within one segment matters (running mean).
C_SENSOR_ORDER = (3, 2, 1, 0)


class Histogram(NamedTuple):
    """All intermediate arrays of one frame set's PoC histogram.

    column_min, column_mean : (4, 8) float, NaN where the column has no valid zone
    column_valid : (4, 8) int, number of valid zones per column
    column_poc : (4, 8) float
    segments : (32,) float, raw polar PoC, ``histogram.blind_poc`` where blind
    smoothed : (32,) float, smoothed polar PoC, ``histogram.blind_poc`` where blind
    free_distance : (32,) float, nearest column minimum per segment (inf: seen,
        nothing in range; NaN: blind)
    blind : (32,) bool, segments no column maps to (and, with the Python
        controller's smoothing, segments whose window held only zeros)
    """

    column_min: np.ndarray
    column_mean: np.ndarray
    column_valid: np.ndarray
    column_poc: np.ndarray
    segments: np.ndarray
    smoothed: np.ndarray
    free_distance: np.ndarray
    blind: np.ndarray


@functools.lru_cache(maxsize=16)
def _segment_map(angles_deg: tuple | None, integer_width: bool) -> tuple[np.ndarray, np.ndarray]:
    if angles_deg is None and not integer_width:
        return av.COLUMN_SEGMENT, av.BLIND
    if angles_deg is None:
        angles_deg = tuple((3.5 - np.arange(N_COLS)) * (FOV_DEG / N_COLS))
    # the C's SECTOR_ANGLE is 360/NR_OF_AREAS in integer arithmetic (11, not 11.25)
    width = float(360 // N_SEGMENTS) if integer_width else 360.0 / N_SEGMENTS
    seg = np.empty((N_SENSORS, N_COLS), dtype=int)
    for s in range(N_SENSORS):
        for j, a in enumerate(angles_deg):
            ang = (SENSOR_ANGLES_DEG[s] + a) % 360.0  # C: +360 if negative, then % 360
            seg[s, j] = min(int(ang // width), N_SEGMENTS - 1)  # C: clamp to NR_OF_AREAS-1
    blind = np.ones(N_SEGMENTS, dtype=bool)
    blind[seg.ravel()] = False
    seg.setflags(write=False)
    blind.setflags(write=False)
    return seg, blind


def segment_map(settings: HeuristicSettings) -> tuple[np.ndarray, np.ndarray]:
    """Segment of each column, shape (4, 8) int, and the blind mask, shape (32,) bool.

    The prose geometry is :data:`catchme.policy.avoidance.COLUMN_SEGMENT`; with
    ``histogram.column_angles_deg`` a column at body angle ``a`` (deg, wrapped to
    [0, 360)) lies in segment ``min(floor(a / w), 31)``, ``w`` 11 deg with
    ``histogram.sector_integer_width`` (the C's integer SECTOR_ANGLE) else 11.25 deg.
    """
    a = settings.histogram.column_angles_deg
    return _segment_map(None if a is None else tuple(float(x) for x in a), settings.histogram.sector_integer_width)


class _Plan(NamedTuple):
    """What one settings object's histogram needs, worked out once
    (:func:`_plan`): the segment map, the gathers that place columns in
    segments, the smoothing window and the PoC curves' constants."""

    seg_of: np.ndarray
    blind: np.ndarray
    rows: list | None  # None: every row, in order (no gather needed)
    gather: np.ndarray  # (32, most columns a segment has): flat column index, 32 pads
    rounds: tuple  # RUNNING_MEAN: per round, (segments, flat columns) in the C's order
    window: dict  # smoothing reach -> (2 reach, 32) circular index
    curves: dict  # moving sensor (or None) -> (scale, range, offset), each (8, 1): minima then means


#: Plans by ``id(settings)``, each kept with its settings object (so a reused
#: id never finds another object's plan); cleared when it grows large.
_PLANS: dict = {}


def _plan(settings: HeuristicSettings) -> _Plan:
    hit = _PLANS.get(id(settings))
    if hit is not None and hit[0] is settings:
        return hit[1]
    seg_of, blind = segment_map(settings)
    flat = seg_of.ravel()
    members = [[int(c) for c in np.flatnonzero(flat == k)] for k in range(N_SEGMENTS)]
    width = max(1, max(len(m) for m in members))
    gather = np.full((N_SEGMENTS, width), N_SENSORS * N_COLS, dtype=np.intp)
    for k, m in enumerate(members):
        gather[k, :len(m)] = m
    order = [[] for _ in range(N_SEGMENTS)]  # the C's visiting order per segment
    for sensor in C_SENSOR_ORDER:
        for j in range(N_COLS):
            order[seg_of[sensor, j]].append(sensor * N_COLS + j)
    rounds = tuple((np.array([k for k in range(N_SEGMENTS) if len(order[k]) > r], dtype=np.intp),
                    np.array([order[k][r] for k in range(N_SEGMENTS) if len(order[k]) > r], dtype=np.intp))
                   for r in range(max(len(o) for o in order)))
    h = settings.histogram
    curves = {}
    for ms in (None, *range(N_SENSORS)):
        moving = np.zeros((N_SENSORS, 1), dtype=bool)
        if ms is not None:
            moving[ms] = True
        moving = np.concatenate((moving, moving))  # minima, then means
        curves[ms] = (np.where(moving, h.moving_scale, h.static_scale), np.where(moving, h.moving_range, h.static_range),
                      np.where(moving, h.moving_offset, 0.0))
    rows = None if tuple(h.rows) == tuple(range(N_COLS)) else list(h.rows)
    plan = _Plan(seg_of, blind, rows, gather, rounds, {}, curves)
    if len(_PLANS) > 64:
        _PLANS.clear()
    _PLANS[id(settings)] = (settings, plan)
    return plan


def column_stats(frames: np.ndarray, settings: HeuristicSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-column min, mean (NaN if no valid zone) and valid count, each (4, 8).

    ``histogram.over_driver_rows`` takes "column" ``j`` from driver row ``j``
    (``frames[s, j, :]``), as the C does; ``histogram.rows`` then selects zones
    along that row. ``single_precision`` sums float32 distances in order in
    float32 and divides in double, as helper.c calculate_mean_and_min.
    """
    if not settings.single_precision:
        zones = np.swapaxes(frames, 1, 2) if settings.histogram.over_driver_rows else frames
        col_min, col_mean = av.column_stats(zones, settings.histogram.rows)
        n = np.isfinite(zones[:, list(settings.histogram.rows), :]).sum(axis=1)
        return col_min, col_mean, n
    rows = _plan(settings).rows
    sub = np.asarray(frames, dtype=np.float32)
    if settings.histogram.over_driver_rows:
        sub = sub.transpose(0, 2, 1)
    if rows is not None:
        sub = sub[:, rows, :]
    valid = np.isfinite(sub)
    n = np.add.reduce(valid, axis=1)  # valid.sum(axis=1)
    seen = n > 0
    # a cumulative sum runs in order (np.sum would pair up); adding 0.0f leaves a float sum unchanged
    total = np.add.accumulate(np.where(valid, sub, np.float32(0.0)), axis=1, dtype=np.float32)[:, -1, :]
    col_min = np.minimum.reduce(np.where(valid, sub, np.float32(np.inf)), axis=1).astype(float)
    col_mean = np.where(seen, total.astype(float) / np.maximum(n, 1), np.nan)  # no 0 division: n >= 1
    return np.where(seen, col_min, np.nan), col_mean, n


def poc_curve(d, moving, settings: HeuristicSettings):
    """PoC of distances (eq. 4.10-4.13 with the as-flown offset, closed range and cap).

    ``min(1, 1 + offset - d^2/scale)`` inside the range (``|d| <= range`` with
    ``histogram.range_inclusive``, else ``<``); the offset applies to the moving
    curve only. NaN gives 0. Broadcasts ``d`` and ``moving``.
    """
    if settings.histogram.moving_offset == 0.0 and not settings.histogram.range_inclusive:
        return av.poc(d, moving, settings)
    d = np.asarray(d, dtype=float)
    moving = np.asarray(moving, dtype=bool)
    scale = np.where(moving, settings.histogram.moving_scale, settings.histogram.static_scale)
    rng = np.where(moving, settings.histogram.moving_range, settings.histogram.static_range)
    offset = np.where(moving, settings.histogram.moving_offset, 0.0)
    with np.errstate(invalid="ignore"):
        inside = np.abs(d) <= rng if settings.histogram.range_inclusive else np.abs(d) < rng
        out = np.where(inside, np.minimum(1.0 - d * d / scale + offset, 1.0), 0.0)
    return np.where(np.isfinite(d), out, 0.0)


def _poc_curves(d: np.ndarray, moving_sensor: int | None, settings: HeuristicSettings) -> np.ndarray:
    """:func:`poc_curve` of (8, 8) distances, the column minima (4, 8) over the
    column means (4, 8), with the moving curve on ``moving_sensor``'s columns
    (the same operations, element by element)."""
    scale, rng, offset = _plan(settings).curves[moving_sensor]
    with np.errstate(invalid="ignore"):
        inside = np.abs(d) <= rng if settings.histogram.range_inclusive else np.abs(d) < rng
        out = np.where(inside, np.minimum(1.0 - d * d / scale + offset, 1.0), 0.0)
    return np.where(np.isfinite(d), out, 0.0)


def column_poc(col_min, col_mean, n_valid, moving_sensor: int | None,
               settings: HeuristicSettings) -> np.ndarray:
    """Column PoC ``w_min PoC(min) + w_mean PoC(mean)``, shape (4, 8); a column
    with fewer than ``histogram.column_min_valid`` valid zones gets ``histogram.column_default_poc``."""
    plain = (settings.histogram.mean_weight is None and settings.histogram.moving_offset == 0.0
             and not settings.histogram.range_inclusive)
    if plain:
        cp = av.column_poc(col_min, col_mean, moving_sensor, settings)
    else:
        w = settings.histogram.min_weight
        wm = 1 - w if settings.histogram.mean_weight is None else settings.histogram.mean_weight
        p = _poc_curves(np.concatenate((col_min, col_mean)), moving_sensor, settings)
        cp = w * p[:N_SENSORS] + wm * p[N_SENSORS:]
    h = settings.histogram
    if h.column_min_valid == 1 and h.column_default_poc == 0.0:
        return cp  # the prose: a column without a valid zone already has PoC 0
    return np.where(np.asarray(n_valid) < h.column_min_valid, h.column_default_poc, cp)


def polar_segments(col_values, settings: HeuristicSettings, blind_value: float | None = None,
                   reduce=np.maximum) -> np.ndarray:
    """Place the (4, 8) column values in the (32,) polar array; blind segments
    get ``blind_value`` (default ``settings.histogram.blind_poc``).

    ``SegmentCombine.MAX`` combines columns sharing a segment with ``reduce``
    (``np.minimum`` for distances); ``RUNNING_MEAN`` averages each new column
    with the value so far, in the C's order (only used for PoC values).
    """
    plan = _plan(settings)
    blind_value = settings.histogram.blind_poc if blind_value is None else blind_value
    vals = np.asarray(col_values, dtype=float).ravel()
    if reduce is np.maximum and settings.histogram.segment_combine is SegmentCombine.RUNNING_MEAN:
        # (out + v) / 2 per segment in the C's order, one round per rank in that order;
        # a NaN so far (nothing yet) takes the value as it is
        out = np.full(N_SEGMENTS, np.nan)
        for k, c in plan.rounds:
            cur, v = out[k], vals[c]
            out[k] = np.where(np.isnan(cur), v, (cur + v) / 2)
    elif reduce is np.maximum or reduce is np.minimum:
        pad = np.inf if reduce is np.minimum else -np.inf
        out = reduce.reduce(np.append(vals, pad)[plan.gather], axis=1)
    else:
        out = np.full(N_SEGMENTS, -np.inf)
        reduce.at(out, plan.seg_of.ravel(), vals)
    out[plan.blind] = blind_value
    return out


@functools.lru_cache(maxsize=8)
def _window(reach: int) -> np.ndarray:
    idx = (np.arange(N_SEGMENTS)[None, :] + np.arange(-reach, reach)[:, None]) % N_SEGMENTS
    idx.setflags(write=False)
    return idx


def _window_max(x: np.ndarray, blind: np.ndarray, reach: int) -> np.ndarray:
    """Max of the seen values of segments k-reach .. k+reach-1 (circular), per k."""
    src = np.where(blind, -np.inf, x)
    return src[_window(reach)].max(axis=0)


def smooth(segments, blind, settings: HeuristicSettings) -> tuple[np.ndarray, np.ndarray]:
    """Smooth the (32,) polar array; returns (smoothed (32,), blind (32,)).

    ``MEAN_WITH_MAX``: :func:`catchme.policy.avoidance.smooth` with
    ``histogram.smoothing_window``. ``C_APP``: ``(x + 2 max(0, m))/3`` with ``m`` the
    maximum of the unsmoothed seen segments k-reach .. k+reach-1
    (c-app/avoidance.c smooth_array with helper.c maximum, which starts at 0
    and so skips the -1 of blind segments). ``PYTHON_CONTROLLER``
    (basicAvoidance.py smoothArray): the same, but a seen segment whose
    window's seen values are all 0 becomes blind. Blind segments keep their
    value (``histogram.blind_poc``).
    """
    x = np.asarray(segments, dtype=float)
    blind = np.asarray(blind, dtype=bool)
    h = settings.histogram
    kind = h.smoothing_kind
    if kind is SmoothingKind.MEAN_WITH_MAX:
        out = av.smooth(x, h.smoothing_window, None if h.blind_in_smoothing else blind)
        return out, blind
    m = _window_max(x, blind, h.smoothing_reach)
    out = np.where(blind, x, (x + 2 * np.maximum(m, 0.0)) / 3)
    if kind is SmoothingKind.PYTHON_CONTROLLER:
        empty = ~blind & (m <= 0.0)  # the window's seen values sum to 0 (PoC >= 0)
        blind = blind | empty
        out = np.where(empty, settings.histogram.blind_poc, out)
    return out, blind


def histogram(frames: np.ndarray, moving_sensor: int | None, settings: HeuristicSettings) -> Histogram:
    """The whole PoC histogram of one sanitised (4, 8, 8) frame set.

    ``moving_sensor`` (0-3 or None) selects the moving-object curve for that
    sensor's columns.
    """
    col_min, col_mean, n = column_stats(frames, settings)
    cpoc = column_poc(col_min, col_mean, n, moving_sensor, settings)
    blind = _plan(settings).blind
    segments = polar_segments(cpoc, settings)
    smoothed, blind_out = smooth(segments, blind, settings)
    free = polar_segments(np.where(np.isfinite(col_min), col_min, np.inf), settings, np.nan, np.minimum)
    return Histogram(col_min, col_mean, n, cpoc, segments, smoothed, free, blind_out)
