"""The MPC's escape choice (``mpc.packing.escape_weights``): walls and pursuers.

Scenes are body-frame 32-segment histograms. Seen segments: 30, 31, 0, 1
(front), 6-9 (left), 14-17 (back), 22-25 (right); ``BLIND`` marks the rest.
"""
from dataclasses import replace

import numpy as np
import pytest

from mpc.packing import escape_weights, segment_closing, ttc_threat
from mpc.qp import SEGMENT_ANGLES
from mpc.settings import MpcSettings
from policy.avoidance import BLIND, poc

S = MpcSettings()
# The single-threat rule of the first comparison (walls and pursuers alike).
S_OLD = replace(S, escape_static_threshold=S.escape_threshold, escape_threat_moving=False, escape_closing=0.0)
FRONT, LEFT, BACK, RIGHT = [30, 31, 0, 1], [6, 7, 8, 9], [14, 15, 16, 17], [22, 23, 24, 25]


def scene(walls=(), person=None):
    """(smoothed PoC, free, closing) for side walls at 0.6 m and a person.

    walls: iterable of segment lists at 0.6 m; person: (segments, distance,
    own closing speed m/s) or None.
    """
    free = np.full(32, np.inf)
    closing = np.zeros(32)
    for segs in walls:
        free[segs] = 0.6
    if person is not None:
        segs, d, c = person
        free[segs] = d
        closing[segs] = c
    sm = np.where(np.isfinite(free), poc(free, False), 0.0)
    sm[BLIND] = 1.0
    free[BLIND] = np.nan
    return sm, free, closing


def _angle(seg):
    return float(np.degrees((SEGMENT_ANGLES[seg] + np.pi) % (2 * np.pi) - np.pi))


def _escape(settings, sm, free, closing, previous=None, v=(0.0, 0.0)):
    extra = ttc_threat(free, closing, settings, v)
    return escape_weights(sm, free, previous, settings, extra, closing)


def test_corridor_walls_alone_pull_no_escape():
    """Side walls at 0.6 m (PoC 0.91): the obstacle rows keep the margin; no escape
    cost (the old rule escaped along the corridor in every frame)."""
    sm, free, closing = scene([LEFT, RIGHT])
    w, seg, threat = _escape(S, sm, free, closing)
    assert seg == -1 and not w.any() and threat == pytest.approx(poc(0.6, False))
    w_old, seg_old, _ = _escape(S_OLD, sm, free, closing)
    assert seg_old in FRONT + BACK and w_old.max() > 0.8


def test_a_very_near_wall_still_pulls():
    sm, free, closing = scene()
    free[LEFT] = 0.15  # PoC 0.994, above the static threshold 0.95
    sm[LEFT] = poc(0.15, False)
    w, seg, _ = _escape(S, sm, free, closing)
    assert seg >= 0 and seg not in LEFT and w.max() > 0  # away or sideways (lateral preference), never at it


@pytest.mark.parametrize("previous", [None, 0, 31, 8])
def test_pursuer_ahead_in_a_corridor_is_escaped_away_not_toward(previous):
    """A person 1.2 m ahead closing at 2 m/s between corridor walls: leave back,
    whatever the held direction (pointing at the person voids the hysteresis)."""
    sm, free, closing = scene([LEFT, RIGHT], ([31, 0], 1.2, 2.0))
    w, seg, _ = _escape(S, sm, free, closing, previous)
    assert seg in BACK, _angle(seg)
    assert w.max() > 0.3
    # g = sum c_j n_j points away from the escape: its pull is along +x of the escape (backwards)
    g = np.array([np.cos(SEGMENT_ANGLES) @ w, np.sin(SEGMENT_ANGLES) @ w])
    assert g[0] > 0  # the linear cost g . p is lowest toward -x


def test_old_rule_holds_a_direction_at_the_pursuer():
    """The first comparison's failure (maze diagnosis): with the single-threat rule
    a held escape toward a closing person 1.5 m ahead is kept."""
    sm, free, closing = scene([LEFT, RIGHT], ([31, 0], 1.5, 1.5))
    _, seg_old, _ = _escape(S_OLD, sm, free, closing, previous=0)
    assert seg_old in FRONT
    _, seg, _ = _escape(S, sm, free, closing, previous=0)
    assert seg in BACK


def test_open_room_pursuer_is_escaped_sideways():
    """No walls: the lateral preference, taken from the pursuer, favours leaving
    at right angles over straight back."""
    sm, free, closing = scene((), ([31, 0], 1.2, 2.0))
    _, seg, _ = _escape(S, sm, free, closing)
    assert seg in LEFT + RIGHT


def test_static_person_below_threshold_pulls_nothing():
    """A person standing 1.5 m ahead (not closing) is a static threat (PoC 0.44)."""
    sm, free, closing = scene((), ([31, 0], 1.5, 0.0))
    _, seg, _ = _escape(S, sm, free, closing)
    assert seg == -1


@pytest.mark.parametrize("head_on,expected", [(False, 1 - (1.5 / 1.0) / 1.5), (True, 1 - (1.5 / 2.0) / 1.5)])
def test_ttc_head_on_adds_own_speed(head_on, expected):
    free = np.full(32, np.inf)
    free[0] = 1.5
    closing = np.zeros(32)
    closing[0] = 1.0
    t = ttc_threat(free, closing, replace(S, ttc_head_on=head_on), v_body=[1.0 / np.cos(SEGMENT_ANGLES[0]), 0.0])
    assert t[0] == pytest.approx(expected) and not t[1:].any()


def test_segment_closing_removes_own_motion():
    """Flying at 1.5 m/s: a wall ahead approaching at that speed does not close;
    a person behind keeping its distance follows at 1.5 m/s and does."""
    dt = 1 / 15
    free_prev = np.full(32, 2.0)
    free = free_prev.copy()
    free[0] -= 1.5 * np.cos(SEGMENT_ANGLES[0]) * dt
    c = segment_closing(free, free_prev, [1.5, 0.0], dt, None, replace(S, closing_filter=1.0))
    assert c[0] == pytest.approx(0.0, abs=1e-9)
    assert c[16] == pytest.approx(-1.5 * np.cos(SEGMENT_ANGLES[16]))


@pytest.mark.parametrize("rate", [0.0, 1.05])
def test_avoid_variant_yaw_follows_avoid_yaw_rate(rate):
    """Nothing in view: the avoid variant holds its heading, or sweeps at avoid_yaw_rate."""
    from mpc.policy import MpcPolicy

    pol = MpcPolicy(replace(S, avoid_yaw_rate=rate), variant="avoid")
    frames = np.full((4, 8, 8), np.nan)
    cmds = [pol.step(frames, 0.0, k / 15) for k in range(30)]
    assert abs(cmds[-1].yaw_rate - rate) < 0.05 * max(rate, 1.0)
    assert all(abs(c.vx) < 1e-3 and abs(c.vy) < 1e-3 for c in cmds)
