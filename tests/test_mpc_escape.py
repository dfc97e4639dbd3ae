"""The MPC's escape rule (``catchme.mpc.escape``): walls and pursuers.

Scenes are body-frame 32-segment histograms. Seen segments: 30, 31, 0, 1
(front), 6-9 (left), 14-17 (back), 22-25 (right); ``BLIND`` marks the rest.
"""
from dataclasses import replace

import numpy as np
import pytest

from catchme.mpc.escape import escape_weights, segment_closing, ttc_threat
from catchme.mpc.qp import SEGMENT_ANGLES
from catchme.mpc.settings import MpcSettings
from catchme.policy.avoidance import BLIND, poc
from catchme.policy.frames import FRAME_PERIOD

S = MpcSettings()
E = S.escape
# The single-threat rule of the first comparison (walls and pursuers alike).
S_OLD = S.replace(escape={"static_threshold": E.threshold, "threat_moving": False, "closing_penalty": 0.0})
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
    e, c = settings.escape, settings.constraints
    extra = ttc_threat(free, closing, e, v)
    return escape_weights(sm, free, previous, e, extra, closing, range_cap=c.range_cap, moving_sector=c.moving_sector)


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
    t = ttc_threat(free, closing, replace(E, ttc_head_on=head_on), v_body=[1.0 / np.cos(SEGMENT_ANGLES[0]), 0.0])
    assert t[0] == pytest.approx(expected) and not t[1:].any()


def test_segment_closing_removes_own_motion():
    """Flying at 1.5 m/s: a wall ahead approaching at that speed does not close;
    a person behind keeping its distance follows at 1.5 m/s and does."""
    dt = FRAME_PERIOD
    free_prev = np.full(32, 2.0)
    free = free_prev.copy()
    free[0] -= 1.5 * np.cos(SEGMENT_ANGLES[0]) * dt
    c = segment_closing(free, free_prev, [1.5, 0.0], dt, None, replace(E, closing_filter=1.0))
    assert c[0] == pytest.approx(0.0, abs=1e-9)
    assert c[16] == pytest.approx(-1.5 * np.cos(SEGMENT_ANGLES[16]))


@pytest.mark.parametrize("rate", [0.0, 1.05])
def test_avoid_variant_yaw_follows_avoid_yaw_rate(rate):
    """Nothing in view: the avoid variant holds its heading, or sweeps at avoid_yaw_rate."""
    from catchme.mpc.policy import MpcPolicy

    pol = MpcPolicy(S.replace(yaw={"avoid_yaw_rate": rate}), variant="avoid")
    frames = np.full((4, 8, 8), np.nan)
    cmds = [pol.step(frames, 0.0, k * FRAME_PERIOD) for k in range(30)]
    assert abs(cmds[-1].yaw_rate - rate) < 0.05 * max(rate, 1.0)
    assert all(abs(c.vx) < 1e-3 and abs(c.vy) < 1e-3 for c in cmds)


def _near_wall():
    sm, free, closing = scene()
    free[LEFT] = 0.15  # PoC 0.994: above the static threshold
    sm[LEFT] = poc(0.15, False)
    return sm, free, closing


PURSUER = ((), ([31, 0], 1.2, 2.0))  # a person 1.2 m ahead closing at 2 m/s, open room


@pytest.mark.parametrize("scene_args, escape, pulls, where", [
    (PURSUER, {}, True, LEFT + RIGHT),
    (PURSUER, {"threshold": 0.99}, False, None),             # the moving threat stays below the threshold
    (PURSUER, {"lateral": 0.0, "free": 0.0}, True, LEFT + BACK + RIGHT),  # still never toward it
    (([LEFT, RIGHT],), {}, False, None),                      # corridor walls alone
    (([LEFT, RIGHT],), {"static_threshold": 0.3}, True, FRONT + BACK),  # the old rule: escape along it
    ("near-wall", {}, True, None),
    ("near-wall", {"static_gain": 0.0}, False, None),         # walls never pull
])
def test_escape_rule_settings(scene_args, escape, pulls, where):
    """Each setting of the rule moves the decision the way its docstring says."""
    sm, free, closing = _near_wall() if scene_args == "near-wall" else scene(*scene_args)
    w, seg, _ = _escape(S.replace(escape=escape), sm, free, closing)
    assert (seg >= 0) == pulls and bool(w.any()) == pulls
    if where is not None:
        assert seg in where, _angle(seg)


@pytest.mark.parametrize("width", [1, 2, 4, 8])
def test_escape_width_sets_the_weighted_segments(width):
    sm, free, closing = scene(*PURSUER)
    w, seg, _ = _escape(S.replace(escape={"width": width}), sm, free, closing)
    on = np.flatnonzero(w)
    assert on.size == width and np.allclose(w[on], w.max())
    opp = (seg + 16) % 32  # centred opposite the escape segment
    assert opp in on


@pytest.mark.parametrize("ttc_horizon, closing_min, expect_any", [
    (1.5, 0.5, True), (0.0, 0.5, False), (1.5, 2.5, False)])
def test_ttc_threat_switches(ttc_horizon, closing_min, expect_any):
    _, free, closing = scene(*PURSUER)
    t = ttc_threat(free, closing, replace(E, ttc_horizon=ttc_horizon, closing_min=closing_min))
    assert bool(t.any()) == expect_any and np.all((t >= 0) & (t <= 1))


def test_escape_rule_needs_its_geometry():
    sm, free, closing = scene(*PURSUER)
    with pytest.raises(TypeError, match="range_cap"):
        escape_weights(sm, free, None, E, None, closing)


@pytest.mark.parametrize("values, tol, want", [
    ([3.0, 1.0, 1.0 + 5e-6, 2.0], 1e-5, 1),   # a near-tie: the lower index
    ([3.0, 1.0 + 5e-6, 1.0, 2.0], 1e-5, 1),   # either order: float64 and float32 agree
    ([3.0, 1.0 + 5e-6, 1.0, 2.0], 0.0, 2),    # no tolerance: the exact minimum
    ([2.0, 1.0, 1.0 + 2e-5, 0.5], 1e-5, 3),
    ([np.inf, np.inf, 0.2], 1e-5, 2),          # blind (inf) never wins over a seen segment
])
def test_tie_rule_takes_the_lowest_index_within_the_tolerance(values, tol, want):
    from catchme.mpc.escape import first_best
    assert first_best(np.array(values), tol) == want
