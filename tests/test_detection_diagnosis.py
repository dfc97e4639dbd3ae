"""The detection-diagnosis study's functions on synthetic inputs with known
answers, its bad-input errors, and one smoke run on the real recordings."""
import math

import numpy as np
import pytest

from catchme.eval.data import recordings as R
from catchme.eval.studies import detection_diagnosis as dd
from catchme.policy import HeuristicSettings
from catchme.policy.clustering import ClusterFeatures, Label
from catchme.policy.detector import range_score

ROOT = R.data_root()
needs_data = pytest.mark.skipif(
    ROOT is None,
    reason="real recordings not found: set CATCHME_SHARED (data/matrix-tof-flights) to run the smoke test",
)


# (speed m/s, range_score of a 20-entry walker queue at 15 Hz, fires above 1.5)
# 18 inner pairs of 2vT plus two wrap pairs of 18vT (dropped from 0.5 m on),
# over 19 * 0.05: 5.05 v while kept (v < 0.4167), 2.53 v once dropped.
SMOOTH = [
    (0.20, 4.8 * 0.20 / 0.95, False),
    (0.30, 4.8 * 0.30 / 0.95, True),
    (0.40, 4.8 * 0.40 / 0.95, True),
    (0.45, 2.4 * 0.45 / 0.95, False),
    (0.55, 2.4 * 0.55 / 0.95, False),
    (0.60, 2.4 * 0.60 / 0.95, True),
    (0.80, 2.4 * 0.80 / 0.95, True),
]


@pytest.mark.parametrize("speed, score, fires", SMOOTH)
def test_smooth_walker_score(speed, score, fires):
    q = dd.walker_queue(speed)
    assert range_score(q, 2, 0.5, 0.05) == pytest.approx(score, rel=1e-9)
    assert dd.score_closed_form(speed) == pytest.approx(score, rel=1e-9)
    row = next(r for r in dd.speed_table([speed]))
    assert row["fires"] is fires or bool(row["fires"]) == fires


def test_speed_table_matches_closed_form():
    for r in dd.speed_table():
        assert r["score"] == pytest.approx(r["closed"], rel=1e-5)  # float32 as the STM32


def test_firing_band():
    lo, drop, hi = dd.firing_band(HeuristicSettings.as_flown())
    assert (lo, drop, hi) == pytest.approx((0.296875, 0.5 / 1.2, 0.59375))


@pytest.mark.parametrize("series, sd, ac1", [
    (2.0 - 0.03 * np.arange(30), 0.0, 0.0),  # a straight line leaves no residual
    (np.full(20, 1.0), 0.0, 0.0),
])
def test_jitter_stats_lines(series, sd, ac1):
    st = dd.jitter_stats(series)
    assert st["sd"] == pytest.approx(sd, abs=1e-12)
    assert st["ac1"] == pytest.approx(ac1, abs=1e-12)


def test_jitter_stats_alternating():
    # +-e: a 7-window holds 3 of the centre's sign and 4 of the other, so the
    # residual is +-8e/7, alternating (ac1 = -1), and the slope is 0
    x = 1.5 + 0.01 * (-1.0) ** np.arange(40)
    st = dd.jitter_stats(x)
    assert st["ac1"] == pytest.approx(-1.0)
    assert st["sd"] == pytest.approx(0.01 * 8 / 7)
    assert st["speed"] == pytest.approx(0.0, abs=1e-12)
    assert st["sd_diff"] == pytest.approx(0.02, rel=1e-3)  # differences +-2e about a zero mean


def test_jitter_stats_speed_of_a_walk():
    assert dd.jitter_stats(2.0 - 0.04 * np.arange(15))["speed"] == pytest.approx(0.04)


@pytest.mark.parametrize("bad, msg", [
    ([], "at least"),
    ([1.0, np.nan] * 10, "NaN"),
    ([1.0] * 5, "at least"),
])
def test_bad_series(bad, msg):
    with pytest.raises(ValueError, match=msg):
        dd.jitter_stats(bad)


def test_bad_inputs_one_line():
    for call in (lambda: dd.check_series([np.inf]), lambda: dd.walker_queue(0.3, n=1),
                 lambda: dd.pooled_jitter([]), lambda: dd.sim_approach(0.0, dd.Factor("x"), 0)):
        with pytest.raises(ValueError) as e:
            call()
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("values, lengths", [
    ([1, 2, np.nan, 3] + [1.0] * 9, [10]),
    ([np.nan] * 4, []),
    ([1.0] * 10 + [np.nan] + [2.0] * 9, [10, 9]),
])
def test_object_segments(values, lengths):
    assert [len(s) for s in dd.object_segments(values)] == lengths


@pytest.mark.parametrize("mask, runs", [
    ([0, 1, 1, 0, 1], [2, 1]),
    ([1, 1, 1], [3]),
    ([0, 0], []),
])
def test_run_lengths(mask, runs):
    assert dd.run_lengths(mask).tolist() == runs


def test_episodes_bridge_short_gaps():
    m = np.zeros(30, bool)
    m[2:5] = m[8:10] = m[20:22] = True
    assert dd.episodes(m, merge=3) == [(2, 9), (20, 21)]
    assert dd.episodes(np.zeros(4, bool)) == []


def _obj(d):
    return ClusterFeatures(mask=np.ones((8, 8), bool), size=20, center_col=3, center_row=3,
                           min_distance=d, mean_distance=d, seed=(3, 3), label=Label.OBJECT)


def test_hit_anatomy_jump_after_padding():
    # Object at 1.3 m, one non-object frame pads 9 copies, then the object
    # reappears 0.4 m nearer: the wrap pairs carry half the score.
    feats = [_obj(1.3)] * 9 + [None] + [_obj(0.9)] * 3
    hits = dd.hit_anatomy(feats)
    assert len(hits) == 1
    h = hits[0]
    assert h["kind"] == "jump" and h["net"] == pytest.approx(-0.4)
    assert h["wrap_share"] == pytest.approx(0.5)
    assert h["score"] == pytest.approx(4 * 0.4 / 0.95, rel=1e-5)


def test_hit_anatomy_smooth_walker_at_045_never_fires():
    feats = [_obj(2.0 - 0.45 / 15 * k) for k in range(40)]
    assert dd.hit_anatomy(feats) == []


def test_factor_defaults_are_off():
    f = dd.Factor("x")
    assert all(getattr(f, k) in (0.0, 1.0, None) for k in f.__dataclass_fields__ if k not in ("name", "body"))
    assert f.body == "cylinder"  # the simulator's default person


@pytest.mark.slow
@needs_data
def test_smoke_on_real_data():
    real = dd.real_figures()
    assert real.frame_dt["median"] == pytest.approx(0.066, abs=0.002)
    assert 0 < real.non_object_share < 1
    assert real.hits and all(h["score"] > 1.5 for h in real.hits)
    assert real.rotate_minutes > 0
    # the rotation phase is part of the runs; every detection has its height
    assert 0 < real.rotate_phase_minutes < real.rotate_minutes
    assert real.rotate_phase_hits <= real.rotate_hits == len(real.rotate_hit_heights)
    r = dd.sim_approach(0.3, dd.Factor("baseline"), seed=0)
    assert r["detected"] and math.isfinite(r["non_object"])


class _Track:
    def __init__(self, t, z):
        self.t = t
        self.pos = np.column_stack([np.zeros_like(t), np.zeros_like(t), z])
        self.quat = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))


class _Rec:
    def __init__(self, z):
        self.t = np.arange(z.size) / 15.0
        self.vicon = {"Drone": _Track(self.t, z)}


@pytest.mark.parametrize("z, phase", [
    # on the ground, climb, hover at 0.5 m, land: only the hover is the rotation phase
    (np.r_[np.full(5, 0.03), np.linspace(0.05, 0.5, 5), np.full(20, 0.5), np.linspace(0.5, 0.05, 5)],
     np.r_[np.zeros(9, bool), np.ones(22, bool), np.zeros(4, bool)]),
    (np.full(10, 0.03), np.zeros(10, bool)),  # never airborne: no phase
])
def test_rotation_phase(z, phase):
    got, height = dd.rotation_phase(_Rec(z))
    assert np.array_equal(got, phase)
    assert np.allclose(height, z)


def test_walker_factor_casts_the_limbed_body():
    """The walker factor casts torso, legs and arms: another scene than the
    cylinder's, and still a person the clustering sees."""
    s = HeuristicSettings.as_flown()
    feats = {}
    for body in ("cylinder", "walker"):
        sc = dd._Scene(dd.Factor(body, body=body), np.random.default_rng(0), s)
        feats[body] = [sc.frame(0.0, (1.2 - 0.05 * k, 0.0)) for k in range(6)]
    assert all(f is not None for fs in feats.values() for f in fs)
    assert [f.mask.sum() for f in feats["cylinder"]] != [f.mask.sum() for f in feats["walker"]]
    with pytest.raises(ValueError):
        dd.sim_approach(0.0, dd.Factor("walker", body="walker"), 0)
