"""Clustering, cluster features and the angled-wall test (thesis 4.1)."""
import math

import numpy as np
import pytest

import catchme.policy as policy
from catchme.policy import HeuristicSettings, Label, approach_angle, cluster, cluster_features, outer_center
from catchme.policy.clustering import is_angled_wall
from catchme.policy.frames import COLUMN_ANGLES, ZONE_ANGLE

NaN = np.nan


def person_at_0p7():
    """A frame like the thesis's Figure 4.2: a person sitting 0.7 m in front of
    the sensor fills the middle of the matrix (32 zones, 0.68-0.95 m), the room
    behind is 2-3 m away, a few zones are invalid (NaN, the thesis's -1)."""
    f = np.full((8, 8), 2.5)
    f[:, 6:] = 2.9
    body = np.zeros((8, 8), bool)
    body[1:8, 2:6] = True  # 28 zones: torso and legs
    body[0, 3:5] = True  # head: 2 zones
    body[4, 1] = body[4, 6] = True  # arms: 2 zones -> 32
    rng = np.random.default_rng(42)
    f[body] = 0.7 + rng.uniform(-0.02, 0.25, body.sum())
    f[3, 3] = 0.68  # closest zone
    f[0, 0] = f[0, 7] = f[7, 0] = NaN  # invalid zones in the background
    return f, body


def test_person_example_clusters_the_body():
    f, body = person_at_0p7()
    mask = cluster(f)
    assert mask.dtype == bool and mask.shape == (8, 8)
    np.testing.assert_array_equal(mask, body)
    feat = cluster_features(f)
    assert feat.size == 32  # the thesis's object size for Figure 4.2
    assert feat.seed == (3, 3) and feat.min_distance == pytest.approx(0.68)
    assert feat.label is Label.OBJECT
    # columns with >= 2 zones: 2..5 -> centre 3.5 rounds outward-down to 3
    assert feat.center_col == 3


def test_invalid_zones_never_join():
    # A literal "< threshold" test would let -1 markers in; NaN must not join,
    # and must not bridge two regions either.
    f = np.full((8, 8), 3.0)
    f[:, 0] = 1.0
    f[:, 1] = NaN
    f[:, 2] = 1.0
    mask = cluster(f)
    assert mask[:, 0].all() and not mask[:, 1:].any()


@pytest.mark.parametrize("frame", [np.full((8, 8), NaN), np.full((8, 8), -1.0)])
def test_empty_cluster_for_all_invalid(frame):
    assert not cluster(policy.sanitize(np.broadcast_to(frame, (4, 8, 8)))[0]).any()
    assert cluster_features(np.full((8, 8), NaN)) is None


@pytest.mark.parametrize("lo, hi, expected", [
    (2, 5, 3),  # 3.5 -> 3 (below 4 rounds down)
    (3, 6, 5),  # 4.5 -> 5 (above 4 rounds up)
    (3, 5, 4), (2, 4, 3), (0, 7, 3), (0, 0, 0), (7, 7, 7), (5, 6, 6), (1, 2, 1),
])
def test_outer_center(lo, hi, expected):
    assert outer_center(lo, hi) == expected


def test_center_uses_columns_with_two_zones():
    f = np.full((8, 8), 3.0)
    f[2:6, 5:7] = 1.0  # a 4 x 2 object in columns 5, 6
    f[3, 7] = 1.05  # a single zone in column 7 does not move the centre
    feat = cluster_features(f)
    # rows 2..5 -> 3.5 rounds outward-down to 3
    assert feat.size == 9 and feat.center_col == 6 and feat.center_row == 3


@pytest.mark.parametrize("rows, label", [
    (slice(6, 8), Label.FLOOR),  # centre row 7 (bottom)
    (slice(0, 2), Label.CEILING),  # centre row 0 (top)
    (slice(2, 5), Label.OBJECT),
])
def test_floor_ceiling_labels(rows, label):
    f = np.full((8, 8), 3.5)
    f[rows, 2:6] = 1.0
    assert cluster_features(f).label is label


def test_wall_label_by_size():
    f = np.full((8, 8), 1.5)
    f[0, :6] = NaN  # 58 of 64 zones > 90 %
    assert cluster_features(f).label is Label.WALL
    f[0, :7] = NaN  # 57 zones: not more than 90 %
    assert cluster_features(f).label is not Label.WALL


def wall_ranges(h, b0, n=8, a=ZONE_ANGLE):
    """Slant ranges of n rays spaced a apart, the first at angle b0 from the
    normal of a wall at perpendicular distance h (independent geometry)."""
    ang = b0 + a * np.arange(n)
    return np.where(np.abs(ang) < np.pi / 2, h / np.cos(ang), np.inf)


@pytest.mark.parametrize("h", [0.4, 1.0, 2.5])
@pytest.mark.parametrize("b0_deg", [-2.0, 0.0, 10.0, 30.0, 50.0, 65.0])
def test_approach_angle_matches_geometry(h, b0_deg):
    b0 = math.radians(b0_deg)
    d = wall_ranges(h, b0)
    assert approach_angle(d[0], d[1], ZONE_ANGLE) == pytest.approx(b0, abs=1e-9)
    # eq. 4.5 as printed agrees wherever b >= 0
    c = d[0] / d[1]
    a = ZONE_ANGLE
    eq45 = math.acos(min(1.0, math.sin(a) / math.sqrt(c * c - 2 * c * math.cos(a) + 1)))
    if b0 >= 0:
        assert eq45 == pytest.approx(b0, abs=1e-9)


def test_approach_angle_is_vectorised():
    b0 = np.radians([5.0, 20.0, 40.0])
    d1 = 1.0 / np.cos(b0)
    d2 = 1.0 / np.cos(b0 + ZONE_ANGLE)
    np.testing.assert_allclose(approach_angle(d1, d2, ZONE_ANGLE), b0)


def angled_wall_frame(b0_deg, h=0.8, from_left=True):
    """A sensor frame of a wall seen at an angle: the closest zone in an edge column."""
    d = wall_ranges(h, math.radians(b0_deg))
    row = d if from_left else d[::-1]
    f = np.tile(np.minimum(row, 5.0), (8, 1))
    return np.where(f <= 4.0, f, NaN)


@pytest.mark.parametrize("from_left", [True, False])
@pytest.mark.parametrize("b0_deg", [15.0, 35.0, 50.0])
def test_angled_wall_detected(b0_deg, from_left):
    f = angled_wall_frame(b0_deg, from_left=from_left)
    feat = cluster_features(f)
    assert feat.seed[1] == (0 if from_left else 7)
    assert is_angled_wall(f, feat.seed)
    assert feat.label in (Label.ANGLED_WALL, Label.WALL)


def test_object_at_edge_is_not_a_wall():
    f = np.full((8, 8), 3.0)
    f[2:6, 0:2] = 0.8  # a person at the left edge: d3 (3 m) is far from the wall prediction
    feat = cluster_features(f)
    assert feat.seed[1] == 0 and not is_angled_wall(f, feat.seed)
    assert feat.label is Label.OBJECT


def test_depth_readings_converted_for_wall_test():
    d = wall_ranges(0.8, math.radians(35.0))
    depth = d * np.cos(COLUMN_ANGLES)  # the sensor reports depth along its axis
    f = np.tile(depth, (8, 1))
    seed = (3, 0)
    assert is_angled_wall(f, seed, HeuristicSettings(clustering={"ranges_are_depth": True}))
