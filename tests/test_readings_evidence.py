"""catchme.eval.studies.readings_evidence: the statistics on synthetic tracks with known
answers, bad inputs, and a smoke run on the thesis's logs (skips without them)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from catchme.eval.data import flights as F
from catchme.eval.studies import readings_evidence as R

T = np.arange(0.0, 20.0 + 1e-9, 0.02)


def circle(t, radius, omega, phase=0.0):
    return np.column_stack([radius * np.cos(omega * t + phase), radius * np.sin(omega * t + phase)])


def angle(t):
    """A circling person's bearing with reversals of speed: 0.5 rad/s plus a swing."""
    return 0.5 * t + 0.8 * np.sin(0.7 * t)


def walker(t, radius=2.0):
    return radius * np.column_stack([np.cos(angle(t)), np.sin(angle(t))])


def still(t):
    return np.zeros((t.size, 2))


# (name, drone_xy, heading, person_xy, expected front_share, expected rate_corr (None: not checked), bearing deg)
FOCUS_CASES = [
    # the drone turns with the circling person, facing it: always in front, rates equal
    ("tracking", still(T), angle(T), walker(T), 1.0, 1.0, 0.0),
    # tracking 30 deg behind: still in front (|30| <= 45)
    ("lagging 30", still(T), angle(T) - math.radians(30), walker(T), 1.0, 1.0, 30.0),
    # facing away: never in front
    ("facing away", still(T), angle(T) + math.pi, walker(T), 0.0, 1.0, 180.0),
    # turning the other way: in front only when the two pass, anti-correlated
    ("counter-turning", still(T), -angle(T), walker(T), None, -1.0, None),
]


@pytest.mark.parametrize("name,drone,heading,person,share,corr,bearing", FOCUS_CASES, ids=[c[0] for c in FOCUS_CASES])
def test_focus_stats_known(name, drone, heading, person, share, corr, bearing):
    s = R.focus_stats(R.make_track(T, drone, heading, T, person))
    if share is not None:
        assert s["front_share"] == pytest.approx(share)
    assert s["rate_corr"] == pytest.approx(corr, abs=1e-6)
    if bearing is not None:
        assert s["median_abs_bearing_deg"] == pytest.approx(bearing, abs=1e-6)
    assert s["heading_rate_p50_dps"] == pytest.approx(s["bearing_rate_p50_dps"], rel=1e-9)


def test_focus_stats_still_drone_half_front():
    # a drone that never turns while the person circles once every 20 s: in front 90 of 360 deg
    s = R.focus_stats(R.make_track(T, still(T), np.zeros(T.size), T, circle(T, 2.0, 2 * math.pi / 20)))
    assert s["front_share"] == pytest.approx(0.25, abs=0.01)
    assert s["rate_corr"] is None  # a constant heading has no correlation


# (name, drone, person, speed p50, away p50 (None: never within 1 m), separation p50, close share)
CHASE_CASES = [
    # drone flies away at 0.5 m/s along x from a person standing 0.6 m behind it... who follows at 0.5 m/s
    ("fleeing", np.column_stack([0.5 * T, 0 * T]), np.column_stack([0.5 * T - 0.6, 0 * T]), 0.5, 0.5, 0.6, 0.0),
    # drone hovers, the person stands 0.4 m away: no speed, no escape, always close
    ("standing", still(T), np.column_stack([0 * T + 0.4, 0 * T]), 0.0, 0.0, 0.4, 1.0),
    # drone circles the standing person at 2 m: speed 2 * 0.3 m/s, never within 1 m
    ("circling far", circle(T, 2.0, 0.3), still(T), 0.6, None, 2.0, 0.0),
]


@pytest.mark.parametrize("name,drone,person,speed,away,sep,close", CHASE_CASES, ids=[c[0] for c in CHASE_CASES])
def test_chase_stats_known(name, drone, person, speed, away, sep, close):
    s = R.chase_stats(R.make_track(T, drone, np.zeros(T.size), T, person))
    assert s["speed"]["p50"] == pytest.approx(speed, abs=2e-3)
    if away is None:
        assert s["away_within_1m_p50"] is None
    else:
        assert s["away_within_1m_p50"] == pytest.approx(away, abs=1e-6)
    assert s["separation"]["p50"] == pytest.approx(sep, abs=1e-6)
    assert s["close_share"] == pytest.approx(close)


def test_search_signature_known():
    # 10 s hovering and turning at 25 deg/s with the person 1 m away, then 10 s fleeing at
    # 0.6 m/s without turning, the person 1 m behind
    t = T
    turn = t < 10.0
    heading = np.where(turn, np.radians(25.0) * t, np.radians(250.0))
    drone = np.column_stack([np.where(turn, 0.0, 0.6 * (t - 10.0)), 0 * t])
    person = drone - np.array([1.0, 0.0])
    s = R.search_signature(R.make_track(t, drone, heading, t, person))
    assert s["search_rate_p50"] == pytest.approx(25.0, abs=0.01)
    assert s["near_search_speed_p50"] == pytest.approx(0.0, abs=1e-9)
    assert s["near_other_speed_p50"] == pytest.approx(0.6, abs=1e-6)
    assert s["search_windows"] == pytest.approx(37, abs=1)  # windows of 1 s every 0.25 s within the first 10 s


def test_track_uses_only_the_common_span_and_never_bridges_gaps():
    pt = T[T >= 5.0]
    tr = R.make_track(T, still(T), np.zeros(T.size), pt, circle(pt, 1.0, 0.1))
    assert tr.t[0] == pytest.approx(5.0)
    t = np.concatenate([T[T < 8], T[T > 9]])  # a 1 s gap in the drone track
    tr = R.make_track(t, still(t), np.zeros(t.size), T, circle(T, 1.0, 0.1))
    inside = (tr.t > 7.99) & (tr.t < 9.01)  # between the last sample before and the first after
    assert np.isnan(tr.drone[inside]).all() and np.isfinite(tr.drone[~inside]).all()


def test_heading_is_unwrapped_before_resampling():
    h = np.angle(np.exp(1j * 2.0 * T))  # wraps every pi s
    tr = R.make_track(T, still(T), h, T, circle(T, 2.0, 2.0))
    assert np.nanmax(np.abs(np.diff(tr.heading))) < 2.0 * R.GRID + 1e-9


@pytest.mark.parametrize("t,person_t,msg", [
    (np.arange(0, 1.0, 0.02), np.arange(0, 1.0, 0.02), "track too short"),
    (np.array([0.0, np.nan, 0.04]), T, "non-finite sample times"),
    (np.array([0.0]), T, "at least 2 samples"),
    (np.array([0.0, 0.02, 0.02, 0.04]), T, "increase strictly"),
])
def test_bad_tracks_raise_one_line(t, person_t, msg):
    with pytest.raises(R.EvidenceError, match=msg) as e:
        R.make_track(t, still(t), np.zeros(t.size), person_t, still(person_t))
    assert "\n" not in str(e.value)


def test_all_nan_positions_raise():
    nan = np.full((T.size, 2), np.nan)
    with pytest.raises(R.EvidenceError, match="no sample where both"):
        R.make_track(T, nan, np.zeros(T.size), T, still(T))


def test_verdict_envelopes():
    v = R.verdict(0.5, {"a": [0.4, 0.6], "b": [0.9, 1.0], "c": [None]})
    assert v["match"] == ["a"] and v["nearest"] == "a"
    v = R.verdict(2.0, {"a": [0.4, 0.6], "b": [0.9, 1.0]})
    assert v["match"] == [] and v["nearest"] == "b"


@pytest.mark.slow
@pytest.mark.skipif(F.data_root() is None, reason="the thesis's Vicon logs are absent "
                    "(shared/data/thesis-flights; set CATCHME_SHARED or CATCHME_FLIGHTS)")
def test_smoke_on_real_data(tmp_path):
    real = R.real_rows()
    # the numbers: 83-94 % in front, correlation 0.65-0.79
    for n in R.FOCUS_LOGS:
        assert 0.8 <= real[n]["focus"]["front_share"] <= 0.95
        assert 0.6 <= real[n]["focus"]["rate_corr"] <= 0.8
    for n in ("general1", "test2"):
        assert 0.15 <= real[n]["chase"]["away_within_1m_p50"] <= 0.4
    # test1's person is within 1 m only in the last 3 s, the landing by hand (LANDING_S)
    assert real["test1"]["chase"]["away_within_1m_p50"] is None
    assert R.main(["--runs", "1", "--avoid-runs", "1", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "evidence.md").read_text()
    assert "focus yaw1 (replayed)" in text and "avoid-through" in text


@pytest.mark.parametrize("sep, approaches, share, per_min", [
    ([2.0] * 10, 0, None, 0.0),
    ([2.0, 0.9, 0.5, 1.2, 0.9, 0.2, 0.1, 0.9, 2.0, 2.0], 2, 0.5, 1 / (10 * 0.05 / 60)),
    ([0.9, np.nan, 0.9, 0.2], 2, 0.5, 1 / (3 * 0.05 / 60)),  # a gap ends a run
])
def test_approach_stats(sep, approaches, share, per_min):
    from catchme.eval.studies.readings_evidence import GRID, approach_stats

    assert GRID == 0.05
    out = approach_stats(np.array(sep, float))
    assert out["approaches"] == approaches
    assert out["contact_share"] == share
    assert out["contacts_per_min"] == pytest.approx(per_min)


@pytest.mark.skipif(F.data_root() is None, reason="thesis flight logs not found (set CATCHME_SHARED)")
def test_the_landing_by_hand_is_not_a_chase_contact():
    """test2 ends with the person taking the drone by hand: a contact in the
    last 3 s of flight, left out of the chase statistics (LANDING_S)."""
    f = F.load_run("test2")
    with_landing = R.chase_stats(R.from_flight(f))
    without = R.chase_stats(R.from_flight(f, landing_s=R.LANDING_S))
    assert with_landing["contacts_per_min"] > 0 and without["contacts_per_min"] == 0
    assert R.real_rows()["test2"]["chase"]["contacts_per_min"] == 0
