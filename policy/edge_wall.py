"""The C app's angled-wall test on the edge columns (``c-app/objects.c``
detect_wall, check_edge, check_first_Col, check_second_Col, check_third_Col;
``c-app/helper.c`` computeAproachingAngle, getNextPixelDistance).

A wall seen at an angle fills the sensor's edge columns from the bottom up
with near-constant readings (a vertical plane has one depth per column) up to
the same break row in each. The test, for a cluster whose closest zone is in
column 0 or 7, tries the left edge (columns 0, 1, 2) and then the right edge
(7, 6, 5):

1. the first column, scanned from the bottom row up, is uniform (every reading
   within ``clustering.angled_wall_column_offset`` of the bottom one) until a break row
   ``h`` (an invalid zone or a reading off the reference; a break at row 1
   fails, an invalid bottom zone fails, no break gives ``h = 8``);
2. the second column breaks within one row of ``h`` (or never);
3. the two bottom readings give the approach angle (eq. 4.5, acos form) and
   the predicted third-column distance (eq. 4.7);
4. the third column, read against that prediction, breaks within one row of
   ``h`` -- unless ``clustering.angled_wall_skip_third_column`` (the C's bug: it ends
   with ``isWall = true`` whatever the third column says).

Every function is pure; frames are one sensor's (8, 8) distances (m), NaN
invalid (the C's -1), row 0 at the top, column 0 at the left.
"""
from __future__ import annotations

import math

import numpy as np

from catchme.policy.settings import HeuristicSettings

ZONE = 0.0982  # helper.c computeAproachingAngle: a (the zone angle, rad)
TWO_ZONES = 0.1963  # helper.c getNextPixelDistance: the second ray's offset (rad)
LEFT_EDGE, RIGHT_EDGE = (0, 1, 2), (7, 6, 5)


def _off(a, b, tol, f32: bool) -> bool:
    if f32:
        return bool(np.abs(np.float32(a) - np.float32(b)) > np.float32(tol))
    return abs(a - b) > tol


def _offs(col, tol, f32: bool):
    """``off(v, ref)`` for one column's values as :func:`_off` computes it, the
    float32 conversions done once: ``off(i, ref)`` compares row ``i``."""
    if not f32:
        return lambda i, ref: abs(col[i] - ref) > tol
    c32, t32 = np.asarray(col, dtype=np.float32), np.float32(tol)
    return lambda i, ref: bool(abs(c32[i] - np.float32(ref)) > t32)


def first_column(col, tol: float, f32: bool = False) -> tuple[bool, int, float]:
    """Step 1 on one column, shape (8,) top to bottom.

    Returns
    -------
    (passed, h, ref) : bool, int, float
        Whether the column is a wall's first column, its break row ``h``
        (8: none) and its reference (bottom) reading.
    """
    ref = math.nan
    off = _offs(col, tol, f32)
    for i in range(7, -1, -1):
        v = col[i]
        if not math.isfinite(v):
            return (False, 8, ref) if math.isnan(ref) or i == 1 else (True, i, ref)
        if math.isnan(ref):
            ref = float(v)
        elif off(i, ref):
            return (False, 8, ref) if i == 1 else (True, i, ref)
    return True, 8, ref


def next_column(col, h: int, tol: float, f32: bool = False) -> tuple[bool, float]:
    """Step 2: the second column breaks within one row of ``h`` (or never).
    Returns (passed, its bottom reading)."""
    ref = math.nan
    off = _offs(col, tol, f32)
    for i in range(7, -1, -1):
        v = col[i]
        if not math.isfinite(v):
            return (not math.isnan(ref) and h - 1 <= i <= h + 1), ref
        if math.isnan(ref):
            ref = float(v)
        elif off(i, ref):
            return h - 1 <= i <= h + 1, ref
    return True, ref


_SIN32, _COS32 = np.sin(np.float32(ZONE)), np.cos(np.float32(ZONE))


def approach_angle_c(ref1: float, ref2: float, f32: bool = False) -> float | None:
    """Eq. 4.5 as the C computes it (acos form, ``a = 0.0982``): the angle
    between the first ray and the wall normal (rad), None when undefined.

    ``f32``: in float32 as the STM32 (helper.c computeAproachingAngle). The
    test ``|sin a / sqrt(...)| < 1`` is always true in exact arithmetic except
    at ``ref1 = ref2 cos a``; around it float32 rounding fails it over a window
    of about 3e-5 in ``ref1 / ref2``, which millimetre readings hit
    (tests/test_policy_thesis_c.py)."""
    if ref2 == 0:  # the C's 0 division gives inf, then NaN: no angle
        return None
    if f32:
        f = np.float32
        c = f(ref1) / f(ref2)
        first = f(-2.0) * c * _COS32 + _SIN32 * _SIN32 + _COS32 * _COS32 + c * c
        if first > 0:
            second = _SIN32 / np.sqrt(first)
            if abs(second) < 1:
                return float(np.arccos(second))
        return None
    c = ref1 / ref2
    first = -2.0 * c * math.cos(ZONE) + math.sin(ZONE) ** 2 + math.cos(ZONE) ** 2 + c * c
    if first > 0:
        second = math.sin(ZONE) / math.sqrt(first)
        if abs(second) < 1:
            return math.acos(second)
    return None


def predicted_third(ref1: float, angle: float) -> float:
    """Eq. 4.7: the distance the wall predicts two zones in (m)."""
    return ref1 * math.cos(angle) / math.cos(angle + TWO_ZONES)


def third_column(col, h: int, ref3: float, tol: float, f32: bool = False) -> bool:
    """Step 4: the first break against ``ref3`` lies within one row of ``h``
    (no break: not a wall)."""
    for i in range(7, -1, -1):
        v = col[i]
        if not math.isfinite(v) or _off(v, ref3, tol, f32):
            return h - 1 <= i <= h + 1
    return False


def edge_is_wall(frame, edge, settings: HeuristicSettings) -> bool:
    """Steps 1-4 on one edge (three column indices, outermost first)."""
    f = np.asarray(frame, dtype=float)
    tol, f32 = settings.clustering.angled_wall_column_offset, settings.single_precision
    ok, h, ref1 = first_column(f[:, edge[0]], tol, f32)
    if not ok:
        return False
    ok, ref2 = next_column(f[:, edge[1]], h, tol, f32)
    if not ok:
        return False
    angle = approach_angle_c(ref1, ref2, f32)
    if angle is None:
        return False
    if settings.clustering.angled_wall_skip_third_column:
        return True
    return third_column(f[:, edge[2]], h, predicted_third(ref1, angle), tol, f32)


def edge_columns_wall(frame, closest_col: int, settings: HeuristicSettings) -> bool:
    """The C's detect_wall: with the closest zone in an edge column, the left
    edge and then the right edge.

    Parameters
    ----------
    frame : array_like, shape (8, 8)
        One sensor's distances (m), NaN invalid.
    closest_col : int
        Column of the cluster's closest zone (the C's ``closestCol``).
    settings : HeuristicSettings
        ``clustering.angled_wall_column_offset``, ``clustering.angled_wall_skip_third_column``,
        ``single_precision``.
    """
    if closest_col not in (0, 7):
        return False
    return edge_is_wall(frame, LEFT_EDGE, settings) or edge_is_wall(frame, RIGHT_EDGE, settings)
