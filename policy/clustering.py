"""Object clustering and cluster features (thesis section 4.1).

One cluster per sensor: a flood fill from the closest valid zone over
4-neighbours closer than ``closest + margin``. The flood fill is the connected
component (4-connectivity) of that predicate's mask containing the seed; it is
grown here on a 64-bit mask (one bit a zone), which needs no recursion and at
most 64 cheap integer steps.

The C app's reading (``c-app/objects.c``; settings ``clustering.row_wrap``,
``clustering.invalid_distance``, ``clustering.seed_cap``, ``single_precision``,
``clustering.size_min/size_max``, ``clustering.center_rule``, ``clustering.angled_wall_test``) is
:func:`cluster_c` and the same ``cluster_features_all``; docs/perception.md
has the audit table.
"""
from __future__ import annotations

import enum
import functools
from dataclasses import dataclass

import numpy as np
from catchme.policy import edge_wall
from catchme.policy.frames import COLUMN_ANGLES, N_COLS, N_ROWS, ZONE_ANGLE
from catchme.policy.settings import AngledWallTest, CenterRule, HeuristicSettings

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
    SMALL = "small"  # fewer than clustering.size_min zones (noise)


def cluster(frame, margin: float = _DEFAULT.clustering.margin) -> np.ndarray:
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
    masks = _as_ints(np.packbits(dv < (closest + margin)[:, None], axis=1, bitorder="little"))
    out = [_grow(m, 1 << k) if fine else 0
           for m, k, fine in zip(masks, seeds.tolist(), np.isfinite(closest).tolist())]
    return out, seeds, closest


def _c_setting(s: HeuristicSettings) -> bool:
    """Whether the clustering follows the C app (any of its settings is on)."""
    return (s.clustering.row_wrap or s.clustering.invalid_distance is not None
            or s.clustering.seed_cap is not None or s.single_precision or s.inputs.zero_is_valid)


def cluster_c(flat, s: HeuristicSettings):
    """The C's label_nearest_object on n frames at once.

    Parameters
    ----------
    flat : numpy.ndarray, shape (n, 64)
        Distances (m), NaN invalid, driver order (zone 8 r + c).
    s : HeuristicSettings
        ``clustering.margin``, ``clustering.row_wrap``, ``clustering.invalid_distance``,
        ``clustering.seed_cap``, ``single_precision``.

    Returns
    -------
    bits : list of int
        The cluster of each frame as a 64-bit mask (0: empty).
    seeds : numpy.ndarray of int, shape (n,)
        The seed zone (C: ``closestPixel``; 32 when nothing is under the cap).
    closest : numpy.ndarray, shape (n,)
        The seed's distance (C: ``ObjectDistance``; the cap when nothing is under it).
    values : numpy.ndarray, shape (n, 64)
        The values the fill compared: invalid zones at ``clustering.invalid_distance``
        (inf when None, so they never join).
    """
    flat = np.asarray(flat, dtype=float)
    valid = np.isfinite(flat) & ((flat >= 0) if s.inputs.zero_is_valid else (flat > 0))
    fill = np.inf if s.clustering.invalid_distance is None else s.clustering.invalid_distance
    values = np.where(valid, flat, fill)
    typ = np.float32 if s.single_precision else np.float64
    v = values.astype(typ)
    cap = np.inf if s.clustering.seed_cap is None else s.clustering.seed_cap
    cand = np.where(valid & (v < typ(cap)), v, np.inf)
    seeds = cand.argmin(axis=1)
    closest = cand[np.arange(len(cand)), seeds]
    none = ~np.isfinite(closest)
    if s.clustering.seed_cap is not None:  # helper.c minimum: argmin starts at 32, min at the cap
        seeds = np.where(none, 32, seeds)
        closest = np.where(none, typ(cap), closest)
    allowed = v < (closest.astype(typ) + typ(s.clustering.margin))[:, None]
    masks = _as_ints(np.packbits(allowed, axis=1, bitorder="little"))
    ok = np.isfinite(closest).tolist()
    bits = []
    for m, k, fine in zip(masks, seeds.tolist(), ok):
        seed = (1 << k) & m
        bits.append(_grow(m, seed, s.clustering.row_wrap) if fine and seed else 0)
    return bits, seeds, closest.astype(float), values


def _as_ints(packed: np.ndarray) -> list[int]:
    """Rows of little-endian packed bits (n, 8) uint8 -> n 64-bit Python ints."""
    return np.ascontiguousarray(packed).view("<u8").ravel().tolist()


def _zones(bits: list[int]) -> np.ndarray:
    """64-bit masks -> (n, 64) uint8 of 0/1, bit 8 r + c at [:, 8 r + c]."""
    raw = np.array(bits, dtype="<u8").view(np.uint8).reshape(len(bits), 8)
    return np.unpackbits(raw, axis=1, bitorder="little")


#: Zone -> its column's count (0-7) and its row's (8-15): ``zones @ _COUNT``
#: is each cluster's zones per column, then per row.
_COUNT = np.zeros((N_ROWS * N_COLS, N_COLS + N_ROWS), dtype=np.uint8)
for _z in range(N_ROWS * N_COLS):
    _COUNT[_z, _z % N_COLS] = _COUNT[_z, N_COLS + _z // N_COLS] = 1


def _grow(allowed: int, grown: int, wrap: bool = False) -> int:
    """4-connected flood fill on a 64-bit mask (bit 8 r + c is zone (r, c)).
    ``wrap``: index +-1 crosses row ends, as the C's recursion does."""
    if wrap:
        while True:
            nxt = grown | (((grown << 1) & _ALL) | (grown >> 1)
                           | ((grown << N_COLS) & _ALL) | (grown >> N_COLS)) & allowed
            if nxt == grown:
                return grown
            grown = nxt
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


def first_run_center(counts, min_zones: int) -> int:
    """The C's getCenter (``c-app/objects.c``), also the Python controller's
    getCenterCol (``python-controller/focus.py``): the first contiguous run of
    columns (rows) with at least ``min_zones`` zones bounds the centre, rounded
    outward; with no such column the span is 0..7 (centre 3).

    Parameters
    ----------
    counts : sequence of int, length 8
        Cluster zones per column (or row).
    """
    lo, hi, started = 0, len(counts) - 1, False
    for i, n in enumerate(counts):
        if n >= min_zones and not started:
            lo, started = i, True
        elif n < min_zones and started:
            hi = i - 1
            break
    return outer_center(lo, hi)


def center_index(counts, settings: HeuristicSettings = _DEFAULT) -> int:
    """Centre column (row) of a cluster from its per-column (per-row) zone
    counts, shape (8,), by ``settings.clustering.center_rule``."""
    counts = [int(n) for n in counts]
    if settings.clustering.center_rule is CenterRule.FIRST_RUN:
        return first_run_center(counts, settings.clustering.center_min_zones)
    return _span_center(counts, settings.clustering.center_min_zones)


def label_of(size: int, center_row: int, frame, seed: tuple[int, int],
             settings: HeuristicSettings = _DEFAULT) -> "Label":
    """Gate a cluster: size, centre row (floor/ceiling), then the angled-wall test.

    Parameters
    ----------
    size : int
        Zones in the cluster.
    center_row : int
    frame : numpy.ndarray, shape (8, 8)
        The sensor's distances (m), NaN invalid (the wall tests read it).
    seed : (int, int)
        Row and column of the closest zone.
    """
    s = settings
    if size < s.clustering.size_min:
        return Label.SMALL
    if size > s.clustering.size_max or size > s.clustering.wall_fraction * N_ROWS * N_COLS:
        return Label.WALL
    if center_row == N_ROWS - 1:
        return Label.FLOOR
    if center_row == 0:
        return Label.CEILING
    if s.clustering.angled_wall_test is AngledWallTest.EDGE_COLUMNS:
        wall = edge_wall.edge_columns_wall(frame, seed[1], s)
    else:
        wall = is_angled_wall(frame, seed, s)
    return Label.ANGLED_WALL if wall else Label.OBJECT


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
    within ``clustering.angled_wall_tolerance`` means a wall seen at an angle, not an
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
    if settings.clustering.ranges_are_depth:  # the equations hold for slant ranges
        d = d / np.cos(COLUMN_ANGLES[cols])
    a = ZONE_ANGLE
    b = float(approach_angle(d[0], d[1], a))
    h = d[0] * np.cos(b)
    if not (-np.pi / 2 < b + 2 * a < np.pi / 2) or h <= 0:
        return False
    d3_pred = h / np.cos(b + 2 * a)
    return bool(abs(d[2] - d3_pred) <= settings.clustering.angled_wall_tolerance * d3_pred)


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
    if _c_setting(settings):
        bits, seeds, closest, values = cluster_c(flat, settings)
    else:
        (bits, seeds, closest), values = _cluster_bits(flat, settings.clustering.margin), flat
    out: list[ClusterFeatures | None] = []
    if not any(bits):
        return [None] * len(bits)
    zones = _zones(bits)
    masks = zones.view(bool)
    cols, rows = _centers(zones @ _COUNT, settings)
    seeds = seeds.tolist()
    closest = closest.tolist()
    for k, b in enumerate(bits):
        if b == 0:
            out.append(None)
            continue
        size = b.bit_count()
        seed = divmod(seeds[k], N_COLS)
        label = label_of(size, rows[k], d[k], seed, settings)
        mask = masks[k]
        # C: invalid zones in it count at their fill value; mean() is add.reduce / count
        mean = float(np.add.reduce(values[k][mask])) / size
        out.append(ClusterFeatures(mask.reshape(N_ROWS, N_COLS), size, cols[k], rows[k], float(closest[k]),
                                   mean, seed, label))
    return out


def _centers(counts: np.ndarray, settings: HeuristicSettings) -> tuple[list[int], list[int]]:
    """:func:`center_index` of each cluster's column and row counts ``counts``
    (n, 16: per column, then per row), by table: a centre depends only on which
    counts reach ``center_min_zones`` (and, for the span rule, which are non-zero)."""
    c = settings.clustering
    ge = np.packbits(counts >= c.center_min_zones, axis=1, bitorder="little").tolist()
    if c.center_rule is CenterRule.FIRST_RUN:
        table = _first_run_table(c.center_min_zones)
        return [table[g[0]] for g in ge], [table[g[1]] for g in ge]
    pos = np.packbits(counts > 0, axis=1, bitorder="little").tolist()
    return ([_span_from_patterns(g[0], p[0]) for g, p in zip(ge, pos)],
            [_span_from_patterns(g[1], p[1]) for g, p in zip(ge, pos)])


@functools.lru_cache(maxsize=8)
def _first_run_table(min_zones: int) -> tuple[int, ...]:
    return tuple(first_run_center([min_zones if (g >> i) & 1 else 0 for i in range(N_COLS)], min_zones)
                 for g in range(256))


@functools.lru_cache(maxsize=4096)
def _span_from_patterns(ge: int, pos: int) -> int:
    idx = [i for i in range(N_COLS) if (ge >> i) & 1] or [i for i in range(N_COLS) if (pos >> i) & 1]
    return outer_center(idx[0], idx[-1]) if idx else outer_center(0, 0)
