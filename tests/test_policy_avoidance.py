"""Basic avoidance stages (thesis 4.4)."""
import numpy as np
import pytest

import catchme.policy as policy
from catchme.policy import BLIND, N_SEGMENTS, SEGMENT_ANGLES, HeuristicSettings, decide, poc, polar_segments, smooth
from catchme.policy.avoidance import COLUMN_SEGMENT, column_poc, column_stats, escape_velocity


@pytest.mark.parametrize("d, moving, expected", [
    (0.0, True, 1.0), (1.5, True, 0.75), (2.4999, True, 1 - 2.4999**2 / 9), (2.5, True, 0.0),
    (3.0, True, 0.0), (-1.5, True, 0.75),
    (0.0, False, 1.0), (1.0, False, 0.75), (1.9999, False, 1 - 1.9999**2 / 4), (2.0, False, 0.0),
    (2.4, False, 0.0), (np.nan, False, 0.0), (np.nan, True, 0.0),
])
def test_poc_corner_points(d, moving, expected):
    assert poc(d, moving) == pytest.approx(expected)


def test_poc_jump_at_2p5_as_written():
    assert poc(2.5 - 1e-9, True) == pytest.approx(1 - 6.25 / 9)  # 0.306
    assert poc(2.5, True) == 0.0


def test_poc_vectorised_broadcast():
    d = np.array([[0.5, 1.0, 2.2]])
    out = poc(d, np.array([[True], [False]]))
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out[0], 1 - d[0] ** 2 / 9)
    np.testing.assert_allclose(out[1], [1 - 0.25 / 4, 0.75, 0.0])


def test_column_poc_weighting():
    frames = np.full((4, 8, 8), np.nan)
    frames[0, :, 0] = [1.0] * 4 + [1.8] * 4  # min 1.0, mean 1.4
    cmin, cmean = column_stats(frames)
    assert cmin[0, 0] == 1.0 and cmean[0, 0] == pytest.approx(1.4)
    cp = column_poc(cmin, cmean, None)
    assert cp[0, 0] == pytest.approx(0.8 * 0.75 + 0.2 * (1 - 1.4**2 / 4))
    cp_moving = column_poc(cmin, cmean, 0)
    assert cp_moving[0, 0] == pytest.approx(0.8 * (1 - 1 / 9) + 0.2 * (1 - 1.96 / 9))
    assert cp[1, 0] == 0.0  # nothing seen: no collision


def test_segments_layout():
    # front 30, 31, 0, 1; left 6-9; back 14-17; right 22-25; 16 blind segments
    assert set(COLUMN_SEGMENT[0]) == {30, 31, 0, 1}
    assert set(COLUMN_SEGMENT[1]) == {6, 7, 8, 9}
    assert set(COLUMN_SEGMENT[2]) == {14, 15, 16, 17}
    assert set(COLUMN_SEGMENT[3]) == {22, 23, 24, 25}
    assert BLIND.sum() == 16 and BLIND[2:6].all() and BLIND[26:30].all()
    # column 0 (leftmost) of the front sensor is CCW of the front: segment 1
    assert COLUMN_SEGMENT[0, 0] == 1 and COLUMN_SEGMENT[0, 7] == 30
    assert SEGMENT_ANGLES[0] == pytest.approx(np.radians(5.625))


def test_polar_segments_max_of_columns_and_blind():
    cp = np.zeros((4, 8))
    cp[0, 3], cp[0, 2] = 0.2, 0.6  # both in segment 0
    seg = polar_segments(cp)
    assert seg[0] == 0.6 and np.all(seg[BLIND] == 1.0)


def test_smoothing_thesis_example():
    seg = np.array([0.3, 0.85, 0.74, 0.5, 0.2])  # position 2: own 0.74, window max 0.85
    assert smooth(seg, 5)[2] == pytest.approx(0.795)


def test_smoothing_circular_and_window():
    seg = np.zeros(N_SEGMENTS)
    seg[0] = 1.0
    out = smooth(seg, 5)
    np.testing.assert_allclose(out[[30, 31, 1, 2]], 0.5)  # wraps around
    assert out[3] == 0.0 and out[29] == 0.0 and out[0] == 1.0
    np.testing.assert_allclose(smooth(seg, 3)[[31, 1]], 0.5)
    assert smooth(seg, 3)[2] == 0.0


def test_smoothing_blind_mask_reading():
    seg = polar_segments(np.zeros((4, 8)))
    literal = smooth(seg, 5)
    assert literal[0] == 0.5 and literal[31] == 0.5  # a blind 1.0 pins the neighbours
    ours = smooth(seg, 5, blind=BLIND)
    assert np.all(ours[~BLIND] == 0.0) and np.all(ours[BLIND] == 1.0)


def hist(values):
    s = polar_segments(np.zeros((4, 8)))
    for k, v in values.items():
        s[k] = v
    return smooth(s, 5, blind=BLIND)


def test_decide_below_threshold_hovers():
    d = decide(hist({0: 0.4}), None)
    assert not d.avoiding and d.segment is None and d.max_poc == pytest.approx(0.4)
    assert escape_velocity(d.segment, 1.0) == (0.0, 0.0)


def test_decide_flies_away_from_threat():
    d = decide(hist({0: 0.9, 31: 0.8}), None)
    assert d.avoiding and d.max_poc == pytest.approx(0.9)
    # ties at 0 everywhere else: the one most nearly opposite the front
    assert d.segment in (15, 16)
    vx, vy = escape_velocity(d.segment, 1.0)
    assert vx < -0.99 and abs(vy) < 0.1


def test_blind_segments_never_chosen_or_max():
    d = decide(hist({}), None)
    assert d.max_poc == 0.0 and not d.avoiding  # blind 1.0 is not "an object"
    s = HeuristicSettings(decision={"blind_in_max": True})
    assert decide(hist({}), None, s).max_poc == 1.0
    d = decide(hist({k: 0.9 for k in np.flatnonzero(~BLIND)}), None)
    assert not BLIND[d.min_segment]


@pytest.mark.parametrize("prev_poc, keeps", [(0.05, True), (0.1, True), (0.15, False), (0.3, False)])
def test_regularisation_margin(prev_poc, keeps):
    h = hist({0: 0.9, 8: prev_poc, 16: 0.0})
    assert h[8] == prev_poc and h.min() == 0.0
    d = decide(h, previous=8)  # margin 0.1: keep 8 unless the minimum is better by more
    assert d.min_segment != 8
    assert (d.segment == 8) == keeps


def test_free_distance_is_the_nearer_column_per_segment():
    from catchme.policy.perception import histogram
    frames = np.full((4, 8, 8), np.nan)
    frames[0, :, 3] = 1.2  # segment 0
    frames[0, :, 2] = 2.0  # segment 0 too: the nearer counts
    frames[1, 4, 0] = 0.8  # left sensor, column 0 -> segment 9
    free = histogram(frames, None, HeuristicSettings())[-1]
    assert free[0] == 1.2 and free[9] == 0.8
    assert free[1] == np.inf  # seen, nothing in range
    assert np.isnan(free[BLIND]).all()
