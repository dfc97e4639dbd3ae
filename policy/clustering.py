"""Object clustering and cluster features (thesis section 4.1).

One cluster per sensor: a flood fill from the closest valid zone over
4-neighbours closer than ``closest + margin``. The flood fill is the connected
component (4-connectivity) of that predicate's mask containing the seed; it is
grown here on a 64-bit mask (one bit a zone), which needs no recursion and at
most 64 cheap integer steps.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from policy.frames import COLUMN_ANGLES, N_COLS, N_ROWS, ZONE_ANGLE
from policy.settings import HeuristicSettings

_ALL = (1 << 64) - 1
_NOT_COL0 = sum(1 << (8 * r + c) for r in range(8) for c in range(1, 8))  # may receive a left shift
_NOT_COL7 = sum(1 << (8 * r + c) for r in range(8) for c in range(7))  # may receive a right shift
_COL_BITS = [sum(1 << (8 * r + c) for r in range(8)) for c in range(8)]
_ROW_BITS = [0xFF << (8 * r) for r in range(8)]
_DEFAULT = HeuristicSettings()


class Label(enum.Enum):
    """What a cluster is taken to be."""

    OBJECT = "object"
    FLOOR = "floor"
    CEILING = "ceiling"
    WALL = "wall"  # more than wall_fraction of the zones
    ANGLED_WALL = "angled_wall"  # eq. 4.5-4.7 predicts the third column


def cluster(frame, margin: float = _DEFAULT.cluster_margin) -> np.ndarray:
    """Flood-fill cluster from the closest valid zone.

    Parameters
    ----------
    frame : array_like, shape (8, 8)
        One sensor's distances (m), NaN invalid.
    margin : float
        A zone joins if its distance is below ``closest + margin`` (m).

    Returns
    -------
    numpy.ndarray of bool, shape (8, 8)
        The cluster; all False when the frame has no valid zone. Invalid zones
        never join (NaN compares False, unlike the thesis's -1 markers).
    """
    d = np.asarray(frame, dtype=float).reshape(1, N_ROWS * N_COLS)
    bits, _, _ = _cluster_bits(d, margin)
    return _from_bits(bits[0]).reshape(N_ROWS, N_COLS)


def _cluster_bits(flat: np.ndarray, margin: float):
    """Clusters of n frames at once: flat (n, 64) -> (bits per frame, seed
    index per frame, closest distance per frame); bits 0 if nothing is valid."""
    valid = np.isfinite(flat) & (flat > 0)
    dv = np.where(valid, flat, np.inf)
    seeds = dv.argmin(axis=1)
    closest = dv[np.arange(len(dv)), seeds]
    packed = np.packbits(dv < (closest + margin)[:, None], axis=1, bitorder="little")
    out = []
    for k in range(len(dv)):
        if not np.isfinite(closest[k]):
            out.append(0)
            continue
        allowed = int.from_bytes(packed[k].tobytes(), "little")
        out.append(_grow(allowed, 1 << int(seeds[k])))
    return out, seeds, closest


def _grow(allowed: int, grown: int) -> int:
    """4-connected flood fill on a 64-bit mask (bit 8 r + c is zone (r, c))."""
    while True:
        nxt = grown | (((grown << 1) & _NOT_COL0) | ((grown >> 1) & _NOT_COL7)
                       | ((grown << N_COLS) & _ALL) | (grown >> N_COLS)) & allowed
        if nxt == grown:
            return grown
        grown = nxt


def _from_bits(bits: int) -> np.ndarray:
    raw = np.frombuffer(bits.to_bytes(8, "little"), dtype=np.uint8)
    return np.unpackbits(raw, bitorder="little").astype(bool)


def outer_center(lo: int, hi: int) -> int:
    """Centre index of a span, rounded away from the matrix centre (eq. 4.1).

    ``(lo + hi) / 2`` below 4 rounds down, above 4 rounds up (0-based indices),
    so 3.5 -> 3 and 4.5 -> 5: the centre is pushed outward and the focus
    controller reacts sooner.
    """
    mid = (lo + hi) / 2.0
    return int(np.floor(mid)) if mid < 4 else int(np.ceil(mid))


def _span_center(counts: list[int], min_zones: int) -> int:
    idx = [i for i, n in enumerate(counts) if n >= min_zones]
    if not idx:  # a thin cluster: fall back to any zone (the thesis is silent)
        idx = [i for i, n in enumerate(counts) if n > 0]
    return outer_center(idx[0], idx[-1])


def approach_angle(d1, d2, a):
    """Angle between the first ray and the wall normal (eq. 4.5), rad.

    With ``c = d1 / d2`` the thesis gives
    ``b = arccos(sin a / sqrt(c^2 - 2 c cos a + 1))``, which loses the sign of
    ``b``. The signed form used here, ``b = atan2(cos a - c, sin a)`` from
    eq. 4.4, is identical for ``b >= 0`` and also right when the wall normal lies
    beyond the first ray (``b < 0``). Vectorised over all arguments.

    Parameters
    ----------
    d1, d2 : array_like
        Slant ranges along the first and second ray (m).
    a : array_like
        Angle between the rays (rad).
    """
    d1, d2, a = np.asarray(d1, float), np.asarray(d2, float), np.asarray(a, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = d1 / d2
    return np.arctan2(np.cos(a) - c, np.sin(a))


def is_angled_wall(frame: np.ndarray, seed: tuple[int, int], settings: HeuristicSettings = _DEFAULT) -> bool:
    """The angled-wall test of eq. 4.5-4.7 for a closest zone in an edge column.

    From the edge column inward, d1, d2, d3 are the seed row's first three
    distances; the wall through d1 and d2 predicts d3 = h / cos(b + 2a). A match
    within ``angled_wall_tolerance`` means a wall seen at an angle, not an
    object. Inconclusive (invalid zones, not an edge) is False.
    """
    r, c = seed
    if c not in (0, N_COLS - 1):
        return False
    step = 1 if c == 0 else -1
    cols = [c, c + step, c + 2 * step]
    d = frame[r, cols].astype(float)
    if not np.all(np.isfinite(d)):
        return False
    if settings.ranges_are_depth:  # the equations hold for slant ranges
        d = d / np.cos(COLUMN_ANGLES[cols])
    a = ZONE_ANGLE
    b = float(approach_angle(d[0], d[1], a))
    h = d[0] * np.cos(b)
    if not (-np.pi / 2 < b + 2 * a < np.pi / 2) or h <= 0:
        return False
    d3_pred = h / np.cos(b + 2 * a)
    return bool(abs(d[2] - d3_pred) <= settings.angled_wall_tolerance * d3_pred)


@dataclass(frozen=True)
class ClusterFeatures:
    """Features of one sensor's cluster (thesis sections 4.1.1-4.1.3).

    Attributes
    ----------
    mask : numpy.ndarray of bool, shape (8, 8)
    size : int
        Number of zones in the cluster.
    center_col, center_row : int
        Centre with the thesis's outward rounding.
    min_distance, mean_distance : float
        Closest and mean distance of the cluster's zones (m).
    seed : tuple of int
        (row, column) of the closest zone.
    label : Label
    """

    mask: np.ndarray
    size: int
    center_col: int
    center_row: int
    min_distance: float
    mean_distance: float
    seed: tuple[int, int]
    label: Label

    @property
    def is_object(self) -> bool:
        return self.label is Label.OBJECT


def cluster_features(frame, settings: HeuristicSettings = _DEFAULT) -> ClusterFeatures | None:
    """Cluster one sensor frame and label the cluster; None if nothing is valid."""
    d = np.asarray(frame, dtype=float).reshape(1, N_ROWS, N_COLS)
    return cluster_features_all(d, settings)[0]


def cluster_features_all(frames: np.ndarray, settings: HeuristicSettings = _DEFAULT) -> list[ClusterFeatures | None]:
    """``cluster_features`` of every sensor of a frame set (n, 8, 8) at once."""
    d = np.asarray(frames, dtype=float)
    flat = d.reshape(len(d), N_ROWS * N_COLS)
    bits, seeds, closest = _cluster_bits(flat, settings.cluster_margin)
    out: list[ClusterFeatures | None] = []
    for k, b in enumerate(bits):
        if b == 0:
            out.append(None)
            continue
        size = b.bit_count()
        col = _span_center([(b & m).bit_count() for m in _COL_BITS], settings.center_min_zones)
        row = _span_center([(b & m).bit_count() for m in _ROW_BITS], settings.center_min_zones)
        seed = divmod(int(seeds[k]), N_COLS)
        if size > settings.wall_fraction * N_ROWS * N_COLS:
            label = Label.WALL
        elif row == N_ROWS - 1:
            label = Label.FLOOR
        elif row == 0:
            label = Label.CEILING
        elif is_angled_wall(d[k], seed, settings):
            label = Label.ANGLED_WALL
        else:
            label = Label.OBJECT
        mask = _from_bits(b)
        mean = float(flat[k][mask].mean())
        out.append(ClusterFeatures(mask.reshape(N_ROWS, N_COLS), size, col, row, float(closest[k]),
                                   mean, seed, label))
    return out
