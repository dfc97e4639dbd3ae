"""PoC histogram and decision stages as flown (issue 11): the C app's and the
Python controller's rules, the prose reading kept bit for bit, and the
PoCStorage.csv -> Velocity.csv fixture of the Python controller's logs."""
from __future__ import annotations

import math

import numpy as np
import pytest

from catchme.policy import avoidance as av
from catchme.policy import decision as dec
from catchme.policy import poc_histogram as ph
from catchme.policy.heuristic import HeuristicPolicy
from catchme.policy.settings import HeuristicSettings, RegularisationMemory
from catchme.policy.frames import FRAME_PERIOD

import thesis_c as T  # tests/ has no __init__.py: pytest puts it on sys.path

WRITTEN = HeuristicSettings.as_written()
FLOWN = HeuristicSettings.as_flown()
PYCTL = HeuristicSettings.as_python_controller()


def random_frames(rng, n):
    f = rng.uniform(0.05, 3.5, size=(n, 4, 8, 8))
    f[rng.random(f.shape) < 0.3] = np.nan
    f[rng.random(n) < 0.1] = np.nan  # some all-invalid frame sets
    return f


# --- the prose reading is unchanged -------------------------------------------------

def test_written_histogram_is_the_old_pipeline():
    rng = np.random.default_rng(0)
    for frames in random_frames(rng, 200):
        moving = int(rng.integers(-1, 4))
        moving = None if moving < 0 else moving
        h = ph.histogram(frames, moving, WRITTEN)
        cmin, cmean = av.column_stats(frames)
        cpoc = av.column_poc(cmin, cmean, moving)
        seg = av.polar_segments(cpoc)
        np.testing.assert_array_equal(h.column_poc, cpoc)
        np.testing.assert_array_equal(h.segments, seg)
        np.testing.assert_array_equal(h.smoothed, av.smooth(seg, 5, av.BLIND))
        assert h.blind is av.BLIND


def test_written_decider_is_decide_then_escape_velocity():
    rng = np.random.default_rng(1)
    d, prev = dec.Decider(WRITTEN), None
    for _ in range(3000):
        sm = np.where(av.BLIND, 1.0, rng.choice([0.0, 0.3, 0.55, 0.6, 0.9], size=32) * rng.random())
        got = d.step(sm, av.BLIND)
        ref = av.decide(sm, prev, WRITTEN)
        prev = ref.segment
        assert (got.segment, got.avoiding, got.min_segment) == (ref.segment, ref.avoiding, ref.min_segment)
        assert (got.vx, got.vy) == av.escape_velocity(ref.segment, WRITTEN.velocity.escape_speed)


# --- histogram as flown ------------------------------------------------------------

@pytest.mark.parametrize("settings, segments", [
    (FLOWN, {0: {30, 31, 0, 1, 2}, 1: {6, 7, 8, 9, 10}, 2: {14, 15, 16, 17, 18}, 3: {22, 23, 24, 25, 26}}),
    (PYCTL, {0: {30, 31, 0, 1}, 1: {6, 7, 8, 9}, 2: {14, 15, 16, 17}, 3: {22, 23, 24, 25}}),
])
def test_segment_map(settings, segments):
    seg, blind = ph.segment_map(settings)
    for s, want in segments.items():
        assert set(seg[s]) == want
    assert blind.sum() == 32 - sum(len(v) for v in segments.values())


@pytest.mark.parametrize("sensor, col, segment", [
    (0, 0, 2), (0, 2, 0), (0, 3, 0), (0, 4, 31), (0, 6, 31), (0, 7, 30),  # 357 deg // 11 = 32 -> 31
    (1, 0, 10), (1, 3, 8), (2, 3, 16), (2, 4, 16), (3, 0, 26), (3, 7, 22),
])
def test_c_segment_of_column(sensor, col, segment):
    assert ph.segment_map(FLOWN)[0][sensor, col] == segment


@pytest.mark.parametrize("d, moving, expected", [
    (0.0, True, 1.0), (0.5, True, 1.0), (1.0, True, 1.05 - 1 / 9.000009), (2.5, True, 1.05 - 6.25 / 9.000009),
    (2.5001, True, 0.0), (1.0, False, 0.75), (2.0, False, 0.0), (np.nan, True, 0.0),
])
def test_flown_poc_curve(d, moving, expected):
    assert ph.poc_curve(d, moving, FLOWN) == pytest.approx(expected, abs=1e-9)


def test_python_controller_moving_curve():
    assert ph.poc_curve(1.5, True, PYCTL) == pytest.approx(1.15 - 2.25 / 9)
    assert ph.poc_curve(2.0, True, PYCTL) == pytest.approx(1.15 - 4 / 9)
    assert ph.poc_curve(2.01, True, PYCTL) == 0.0


def test_column_over_driver_row_and_default_poc():
    frames = np.full((4, 8, 8), np.nan)
    frames[0, 2, :] = 1.0  # driver row 2: the C's "column" 2 -> segment 0
    frames[0, :, 5] = 0.5  # a true column 5: one zone in each C "column"
    cmin, cmean, n = ph.column_stats(frames, FLOWN)
    assert n[0, 2] == 8 and cmin[0, 2] == 0.5 and cmean[0, 2] == pytest.approx((7 + 0.5) / 8)
    assert n[0, 0] == 1  # only the zone of true column 5
    cp = ph.column_poc(cmin, cmean, n, None, FLOWN)
    assert cp[0, 0] == 0.4  # DEFAULT_POC_VALUE: at most one valid zone
    assert cp[0, 2] == pytest.approx(0.9 * (1 - 0.25 / 4) + 0.1 * (1 - (7.5 / 8) ** 2 / 4))
    assert ph.column_stats(frames, WRITTEN)[2][0, 5] == 8  # the prose: true columns


def test_running_mean_of_columns_sharing_a_segment():
    cp = np.zeros((4, 8))
    cp[0, 4], cp[0, 5], cp[0, 6] = 0.2, 0.6, 0.9  # all in segment 31
    seg = ph.polar_segments(cp, FLOWN)
    assert seg[31] == pytest.approx(((0.2 + 0.6) / 2 + 0.9) / 2)
    blind = ph.segment_map(FLOWN)[1]
    assert blind.sum() == 12 and np.all(seg[blind] == 1.0)
    assert ph.polar_segments(cp, WRITTEN)[31] == 0.6  # the prose: the larger of columns 4, 5


def test_c_smoothing_window_is_four_before_three_after():
    _, blind = ph.segment_map(FLOWN)
    x = np.where(blind, 1.0, 0.0)
    x[6], x[2] = 0.9, 0.5
    out, b = ph.smooth(x, blind, FLOWN)
    assert b is blind and np.all(out[blind] == 1.0)  # blind segments stay, never enter a window
    assert out[6] == pytest.approx(0.9) and out[2] == pytest.approx(0.5)
    assert out[10] == pytest.approx(0.6) and out[14] == 0.0  # 6 is 4 before 10, 5 before 11
    assert out[31] == pytest.approx(1 / 3) and out[30] == 0.0  # 2 is 3 after 31, 4 after 30


def test_python_smoothing_marks_all_zero_windows_blind():
    _, blind = ph.segment_map(PYCTL)
    x = np.where(blind, 1.0, 0.0)
    x[0] = 0.6  # in the windows (k-6..k+5) of 27..6
    out, b = ph.smooth(x, blind, PYCTL)
    assert not b[0] and out[31] == pytest.approx(0.4) and out[6] == pytest.approx(0.4)
    assert b[7] and b[14] and b[24] and np.all(out[b] == 1.0)  # windows of only zeros: -1 in the logs


# --- decision as flown -------------------------------------------------------------

def smoothed_with(settings, values, fill=0.0):
    _, blind = ph.segment_map(settings)
    x = np.where(blind, 1.0, fill)
    for k, v in values.items():
        x[k] = v
    return x, blind


@pytest.mark.parametrize("values, fill, active", [
    ({0: 0.85}, 0.5, True), ({0: 0.8}, 0.5, False),  # highestPoC > 0.8, strictly
    ({0: 0.99}, 0.985, False),  # smallestPoC < 0.98 fails; the opposite (0.985) is not < 0.7
    ({0: 0.99, 16: 0.6}, 0.985, True),  # the opposite rule sets the minimum to 0.4
])
def test_c_activation(values, fill, active):
    x, blind = smoothed_with(FLOWN, values, fill)
    d, _ = dec.decide(x, blind, dec.initial_state(FLOWN), FLOWN)
    assert d.avoiding is active


@pytest.mark.parametrize("opposite_poc, segment, opposite", [(0.69, 16, True), (0.7, 9, False)])
def test_c_opposite_rule(opposite_poc, segment, opposite):
    x, blind = smoothed_with(FLOWN, {0: 0.95, 16: opposite_poc, 9: 0.3}, fill=0.9)
    d, _ = dec.decide(x, blind, dec.initial_state(FLOWN), FLOWN)
    assert (d.segment, d.opposite) == (segment, opposite)
    assert d.min_poc == (0.4 if opposite else 0.3)


@pytest.mark.parametrize("min_poc, max_poc, thr", [
    (0.5, 0.9, 0.35), (0.75, 0.9, 0.3), (0.9, 0.9, 0.21), (0.97, 0.9, 0.1), (0.99, 0.9, 0.075),
    (1.0, 0.9, 0.075), (0.9, 0.86, 0.35),
])
def test_c_regularisation_table(min_poc, max_poc, thr):
    assert dec.regularisation_threshold(min_poc, max_poc, FLOWN) == thr


@pytest.mark.parametrize("min_poc, max_poc, thr", [
    (0.5, 0.9, 0.3), (0.65, 0.9, 0.25), (0.85, 0.9, 0.225), (0.99, 0.9, 0.1), (1.0, 0.9, 4.0), (1.0, 0.8, 0.35),
])
def test_python_regularisation_table(min_poc, max_poc, thr):
    assert dec.regularisation_threshold(min_poc, max_poc, PYCTL) == thr


@pytest.mark.parametrize("settings, max_poc, min_poc, speed", [
    (FLOWN, 0.9, 0.5, 0.8), (FLOWN, 0.9, 0.86, 0.3), (FLOWN, 0.79, 0.5, 0.6), (PYCTL, 0.75, 0.9, 0.3),
    (WRITTEN, 0.9, 0.9, 1.0),
])
def test_speed_levels(settings, max_poc, min_poc, speed):
    assert dec.speed_level(max_poc, min_poc, settings) == speed


@pytest.mark.parametrize("settings, segment, degrees", [
    (FLOWN, 0, 355), (FLOWN, 1, 5), (FLOWN, 2, 16), (FLOWN, 16, 174), (PYCTL, 0, 354.375),
    (PYCTL, 16, 174.375), (WRITTEN, 0, 5.625),
])
def test_segment_direction(settings, segment, degrees):
    pi = 3.14159 if settings.velocity.direction_c_degrees else math.pi
    assert dec.direction(segment, settings) == pytest.approx(degrees * pi / 180, abs=1e-12)


def test_c_velocity_zeroes_small_components_in_float32():
    vx, vy = dec.velocity(8, 0.8, FLOWN)  # int(84.375) = 84 deg: vx = 0.8 cos 84 = 0.084
    assert vx == 0.0 and vy == float(np.float32(0.8) * np.float32(math.sin(84 * 3.14159 / 180)))


def test_c_memory_every_frame():
    """The C's regularisation skips only the very first frame and remembers
    every frame's choice, quiet ones and idle (SEARCH) periods included."""
    d = dec.Decider(FLOWN)
    x, blind = smoothed_with(FLOWN, {0: 0.95, 16: 0.9, 8: 0.5}, fill=0.9)
    assert d.step(x, blind).segment == 8 and d.state == dec.RegularisationState(0, True)  # last stays 0
    assert d.step(x, blind).segment == 8 and d.state.previous == 8  # |PoC(0) - 0.5| >= 0.35
    quiet, _ = smoothed_with(FLOWN, {0: 0.78}, fill=0.75)
    r = d.step(quiet, blind)  # minimum 1 at 0.75 = PoC(8): keep 8
    assert not r.avoiding and r.segment is None and d.state.previous == 8
    quiet, _ = smoothed_with(FLOWN, {0: 0.78, 24: 0.1}, fill=0.75)
    assert not d.step(quiet, blind).avoiding and d.state.previous == 24  # remembered while quiet
    d.idle()
    assert d.state.previous == 24
    d2 = dec.Decider(WRITTEN)
    d2.step(x, blind)
    d2.idle()
    assert d2.state.previous is None


@pytest.mark.parametrize("values, expected", [
    ({}, (0, 1.0)),  # helper.c min_max: min starts at 1, argmin at 0
    ({8: 0.99, 24: 0.99}, (8, 0.99)),  # first of ties
    ({3: 0.1}, (0, 1.0)),  # blind segments never count (3 is blind)
])
def test_c_min_rule(values, expected):
    x, blind = smoothed_with(FLOWN, values, fill=1.0)
    assert dec.features(x, blind, FLOWN)[2:] == expected


@pytest.mark.parametrize("kw, match", [
    (dict(histogram=dict(column_angles_deg=(1.0, 2.0))), "histogram.column_angles_deg"),
    (dict(histogram=dict(smoothing_reach=0)), "histogram.smoothing_reach"),
    (dict(regularisation=dict(table=((0.5,),))), "regularisation.table"),
    (dict(decision=dict(min_rule="c_app")), "decision.min_rule"),
    (dict(histogram=dict(mean_weight=1.5)), "histogram.mean_weight"),
])
def test_settings_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        HeuristicSettings(**kw)


@pytest.mark.parametrize("preset", [FLOWN, PYCTL])
def test_policy_runs_with_flown_decision(preset):
    rng = np.random.default_rng(3)
    pol = HeuristicPolicy(preset, variant="avoid")
    speeds = set()
    for i, frames in enumerate(random_frames(rng, 150)):
        c = pol.step(frames * 0.5, 0.0, i * FRAME_PERIOD)
        speeds.add(round(math.hypot(c.vx, c.vy), 1))
    assert speeds <= {0.0, 0.3, 0.6, 0.8} and len(speeds) > 1


# --- fixture: the Python controller's logs -------------------------------------------

def logs_dir():
    root = T.shared_root()
    d = None if root is None else root / "data" / "thesis-flights" / "logs"
    ok = d is not None and (d / "PoCStorage.csv").is_file() and (d / "Velocity.csv").is_file()
    return d if ok else None


needs_logs = pytest.mark.skipif(
    logs_dir() is None,
    reason="thesis flight logs not found: set CATCHME_SHARED to the shared folder holding "
           "data/thesis-flights/logs (PoCStorage.csv, Velocity.csv)")


def load_logs():
    d = logs_dir()
    poc = np.loadtxt(d / "PoCStorage.csv", delimiter=",", skiprows=1)[:, 1:]
    vel = np.loadtxt(d / "Velocity.csv", delimiter=",", skiprows=1)[:, 1:]
    return poc, vel


def replay(rows, settings):
    """Decision, regularisation and speed over logged smoothed rows (-1 =
    blind or empty window), state carried from row to row -> (n, 2) velocities."""
    d = dec.Decider(settings)
    out = np.empty((len(rows), 2))
    for i, row in enumerate(rows):
        blind = row == -1
        r = d.step(np.where(blind, settings.histogram.blind_poc, row), blind)
        out[i] = r.vx, r.vy
    return out


@needs_logs
def test_pocstorage_to_velocity():
    poc, vel = load_logs()
    assert poc.shape == (8282, 32) and vel.shape == (8282, 2)
    match = np.all(np.abs(replay(poc, PYCTL) - vel) <= 1e-12, axis=1)
    bad = np.flatnonzero(~match)
    print(f"PoCStorage -> Velocity: {match.sum()} of {match.size} rows match; differing rows: {bad.tolist()}")
    assert match.mean() >= 0.999, f"{match.mean():.4%} match; first rows that differ: {bad[:10]}"


@needs_logs
def test_logged_geometry_is_the_python_controllers():
    poc, _ = load_logs()
    ever_seen = np.flatnonzero((poc != -1).any(axis=0))
    assert set(ever_seen) == set(np.flatnonzero(~ph.segment_map(PYCTL)[1]))


@needs_logs
@pytest.mark.parametrize("kw", [
    dict(regularisation=dict(memory=RegularisationMemory.EVERY_FRAME)), dict(decision=dict(threshold=0.8)),
    dict(velocity=dict(direction_previous_centre=False)), dict(velocity=dict(zero_below=0.0)),
    dict(decision=dict(opposite_below=0.7)),
])
def test_fixture_tells_the_rules_apart(kw):
    """Each Python-controller rule is needed: changing one breaks the fixture."""
    poc, vel = load_logs()
    match = np.all(np.abs(replay(poc, HeuristicSettings.as_python_controller(**kw)) - vel) <= 1e-12, axis=1)
    assert match.mean() < 0.95


# --- numbers quoted in docs/perception.md ("How the as-flown decision behaves") ---------

def front_wall(d, settings, moving):
    """Decision for a flat target at ``d`` filling the front sensor, nothing else
    in range (other sensors: no target), fresh regularisation memory."""
    f = np.full((4, 8, 8), np.nan)
    f[0] = d
    h = ph.histogram(f, 0 if moving else None, settings)
    return dec.decide(h.smoothed, h.blind, dec.initial_state(settings), settings)[0]


def activation_distance(settings, moving):
    lo, hi = 0.05, 3.9
    for _ in range(50):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if front_wall(mid, settings, moving).avoiding else (lo, mid)
    return lo


@pytest.mark.parametrize("settings, moving, metres", [
    (FLOWN, False, math.sqrt(0.8)), (FLOWN, True, 1.5),  # 1 - d^2/4 > 0.8; 1.05 - 0.111111 d^2 > 0.8
    (WRITTEN, False, math.sqrt(2)), (WRITTEN, True, math.sqrt(4.5)),  # > 0.5
    (PYCTL, False, math.sqrt(1.2)), (PYCTL, True, 2.0),  # > 0.7; 1.15 - d^2/9 at the 2 m range edge
])
def test_activation_distance(settings, moving, metres):
    assert activation_distance(settings, moving) == pytest.approx(metres, abs=1e-4)


@pytest.mark.parametrize("settings, segment, velocity", [
    (FLOWN, 16, (-0.7956, 0.0)),  # opposite rule: 174 deg, vy = 0.084 zeroed
    (WRITTEN, 16, (-0.9952, -0.0980)),  # the most open segment nearest the opposite
    (PYCTL, 8, (0.0, 0.7961)),  # first of the tied 0.4 segments: left, 84.4 deg
])
def test_escape_from_a_front_wall(settings, segment, velocity):
    d = front_wall(0.5, settings, True)
    assert d.segment == segment and (d.vx, d.vy) == pytest.approx(velocity, abs=1e-4)


@pytest.mark.parametrize("columns, flown, fixed, written", [
    (1, set(), {2}, {1}),  # the bug: each driver row holds one valid zone -> DEFAULT_POC_VALUE 0.4
    (2, {30, 31, 0, 1, 2}, {1, 2}, {1}),  # the bug: every row holds the object -> all five segments
])
def test_transposition_and_a_thin_object(columns, flown, fixed, written):
    """An object at 1 m in the front sensor's leftmost columns, nothing else in range:
    the seen segments whose raw PoC is above the 0.4 of an empty column."""
    f = np.full((4, 8, 8), np.nan)
    f[0, :, :columns] = 1.0
    def marked(s):
        h = ph.histogram(f, None, s)
        return set(np.flatnonzero(~h.blind & (h.segments > 0.5)).tolist())
    assert marked(FLOWN) == flown
    assert marked(HeuristicSettings.as_flown(histogram={"over_driver_rows": False})) == fixed
    assert marked(WRITTEN) == written
