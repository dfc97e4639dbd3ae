"""Differential test: the as-flown Python stages against the thesis author's C app.

The C app (shared/reference/thesis-code/c-app) is compiled for the host at test
time with stub headers written by tests/thesis_c.py (nothing of it is copied into
the project) and called through ctypes. The tests skip with a message when the
shared folder or gcc is absent; CI has gcc, so they run there whenever shared/ is
present. docs/perception.md "Differential test against the C app" lists every
expected difference; each one is a named, counted case here, never a looser
tolerance.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from catchme.eval.studies.synthetic import random_sequences
from catchme.policy import edge_wall
from catchme.policy import poc_histogram as ph
from catchme.policy.clustering import Label, cluster_features_all
from catchme.policy.decision import Decider
from catchme.policy.frames import sanitize
from catchme.policy.heuristic import HeuristicPolicy
from catchme.policy.detector import RangeQueueDetector
from catchme.policy.focus import FocusPID, focus_error
from catchme.policy.perception import Perceiver
from catchme.policy.settings import HeuristicSettings
from catchme.policy.types import State
from catchme.policy.frames import FRAME_PERIOD

import thesis_c as T  # tests/ has no __init__.py: pytest puts it on sys.path

pytestmark = pytest.mark.skipif(T.skip_reason() is not None, reason=T.skip_reason() or "")

S = HeuristicSettings.as_flown()
N = 10_000  # inputs per stage and source, at least
POC_TOL = 1e-12  # PoC: both sides in double; the C's 0.111111 against 1/scale costs an ulp
VEL_TOL = 1e-6  # m/s: the C's float32 velocity; catchme rounds to float32 too (single_precision)
YAW_TOL = 1e-4  # deg/s: the C's float32 PID against catchme's float64 one
# The C's gate labels (tests/thesis_c.py LABEL_*) for catchme's labels.
C_LABEL = {Label.OBJECT: T.LABEL_OBJECT, Label.SMALL: T.LABEL_SIZE, Label.WALL: T.LABEL_SIZE,
           Label.FLOOR: T.LABEL_CEILING_OR_GROUND, Label.CEILING: T.LABEL_CEILING_OR_GROUND,
           Label.ANGLED_WALL: T.LABEL_WALL}
NO_DATA = "real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights"
NO_LOGS = ("thesis flight logs not found: set CATCHME_SHARED or provide "
           "../shared/data/thesis-flights/logs")


@pytest.fixture(scope="module")
def capp(tmp_path_factory):
    return T.ThesisC(T.build(tmp_path_factory.mktemp("thesis_c")))


@pytest.fixture(scope="module")
def recorded_raw():
    fr = T.recorded_frames()
    if fr is None:
        pytest.skip(NO_DATA)
    return fr


def as_flown_sanitized(frames) -> np.ndarray:
    """What as_flown's perception does to single-sensor frames before any
    stage (catchme.policy.frames.sanitize with its max_range and zero_is_valid)."""
    f = np.asarray(frames, dtype=float)
    pad = (-len(f)) % 4
    sets = np.concatenate([f, np.full((pad, 8, 8), np.nan)]).reshape(-1, 4, 8, 8)
    out = np.stack([sanitize(x, S.inputs.max_range, S.inputs.zero_is_valid) for x in sets]).reshape(-1, 8, 8)
    return out[:len(f)]


@pytest.fixture(scope="module")
def recorded(recorded_raw):
    # The stages see the loader's frames (NaN = a status the C marks -1) on both sides.
    return recorded_raw


def _frames(source, recorded_fixture) -> np.ndarray:
    if source == "random":
        return T.random_frames(np.random.default_rng(0), N)
    return recorded_fixture


def _recorded_sequences(frames, length: int = 60) -> list[np.ndarray]:
    """Four-sensor sequences from the one-sensor recordings: the front sensor
    plays every frame in order, the others stretches from random times."""
    rng = np.random.default_rng(2)
    out = []
    for k in range(0, len(frames) - length, length):
        starts = rng.integers(0, len(frames) - length, 4)
        starts[0] = k
        out.append(np.stack([frames[s:s + length] for s in starts], axis=1))
    return out


def _sequences(source, recorded_fixture) -> list[np.ndarray]:
    if source == "random":
        return random_sequences(np.random.default_rng(1), N)
    return _recorded_sequences(recorded_fixture)


# --- the harness itself: hand-computed values of the app's rules ----------------

@pytest.mark.parametrize("fn, d, expected", [
    ("distance2PoC4", 1.0, 0.75),  # 1 - d^2/4
    ("distance2PoC4", 2.0, 0.0),  # d <= 2 still inside: 1 - 4/4
    ("distance2PoC4", 2.01, 0.0),
    ("distance2PoC9", 1.0, 1.05 - 0.111111),  # with the app's 0.05 offset
    ("distance2PoC9", 0.1, 1.0),  # the offset is capped at 1
    ("distance2PoC9", 2.5, 1.05 - 0.111111 * 6.25),
    ("distance2PoC9", 2.51, 0.0),
])
def test_poc_curves(capp, fn, d, expected):
    assert getattr(capp.lib, fn)(d) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("area, degree", [(0, -5), (1, 5), (16, 174), (31, 343)])
def test_segment_direction_truncates(capp, area, degree):
    assert capp.lib.convert_area_in_degree(area) == degree  # (int)(11.25 a - 5.625)


def test_queue_pairs_two_apart_and_skips_big_steps(capp):
    # Entries 1.0, 1.1, ..., 2.9: the app pairs each slot with the one two ahead
    # (circularly): 18 steps of 0.2 count, the two wrap pairs (1.8 m) do not.
    q = 1.0 + 0.1 * np.arange(20)
    assert capp.mean_speed(q) == pytest.approx(18 * 0.2 / (19 * 0.05), rel=1e-5)


@pytest.mark.parametrize("block, size, row, col, is_object, label", [
    ((slice(2, 5), slice(2, 5)), 9, 3, 3, True, T.LABEL_OBJECT),
    ((slice(2, 4), slice(2, 4)), 4, 3, 3, False, T.LABEL_SIZE),  # size must exceed 4
    ((slice(5, 8), slice(2, 5)), 9, 6, 3, True, T.LABEL_OBJECT),
    # The floor: rows 6-7 reach the last row (centre 7); no column holds 3
    # zones, so the column run defaults to 0..7 (centre 3).
    ((slice(6, 8), slice(0, 8)), 16, 7, 3, False, T.LABEL_CEILING_OR_GROUND),
])
def test_objects_on_blocks(capp, block, size, row, col, is_object, label):
    f = np.full((8, 8), np.nan)
    f[block] = 1.0
    out = capp.objects(f)
    assert out["size"] == size and out["mask"].sum() == size
    assert (out["center_row"], out["center_col"]) == (row, col)
    assert out["is_object"] is is_object
    assert out["label"] == label


def test_poc_histogram_hand_computed(capp):
    # Front driver row 3 (the app's "column" 3, +3 deg -> segment 0) at 0.5 m,
    # everything else 2.5 m (PoC 0): segment 0 averages rows 2 (10 deg) and 3.
    fr = np.full((4, 8, 8), 2.5)
    fr[0, 3, :] = 0.5
    raw, smoothed = capp.poc(fr, None)
    assert raw[0] == pytest.approx(0.9375 / 2)
    assert list(np.flatnonzero(raw == -1)) == [3, 4, 5, 11, 12, 13, 19, 20, 21, 27, 28, 29]
    # (x + 2 max over segments k-4..k+3) / 3
    assert smoothed[0] == pytest.approx(0.46875)
    assert smoothed[1] == smoothed[2] == smoothed[30] == smoothed[31] == pytest.approx(0.3125)
    assert smoothed[6] == 0.0  # segment 6's window is 2..9: segment 2 is 0 here


# --- clustering and features (objects.c objects_main) -------------------------

def _cluster_differences(capp, frames, c_frames=None) -> dict[str, list[int]]:
    """Frame indices where catchme's as-flown clustering and the C disagree, per field."""
    c_frames = frames if c_frames is None else c_frames
    out: dict[str, list[int]] = {}
    for k, (f, cf, p) in enumerate(zip(frames, c_frames, cluster_features_all(frames, S))):
        c = capp.objects(cf)
        if p is None:  # catchme: no cluster; the C: a fill that found nothing
            got, want = {"size": 0}, {"size": c["size"]}
        else:
            got = {"size": p.size, "mask": p.mask.tobytes(), "center_col": p.center_col,
                   "center_row": p.center_row, "distance": np.float32(p.min_distance),
                   "closest_col": p.seed[1], "label": C_LABEL[p.label], "is_object": p.is_object}
            want = {"size": c["size"], "mask": c["mask"].tobytes(), "center_col": c["center_col"],
                    "center_row": c["center_row"], "distance": np.float32(c["distance"]),
                    "closest_col": c["closest_col"], "label": c["label"], "is_object": c["is_object"]}
        for key in want:
            if got[key] != want[key]:
                out.setdefault(key, []).append(k)
    return out


# The C's own counts on these seeded inputs (catchme must match them, so they
# pin the inputs, not catchme): docs/perception.md quotes them.
C_LABELS = {"random": [1712, 6366, 855, 1067], "recorded": [3379, 4546, 6077, 1841]}


@pytest.mark.slow
@pytest.mark.parametrize("source", ["random", "recorded"])
def test_clustering_and_features_match_the_c(capp, source, request):
    frames = _frames(source, request.getfixturevalue("recorded") if source == "recorded" else None)
    assert len(frames) >= N
    # object, size gate, floor/ceiling, wall: every gate of the C is exercised
    assert list(np.bincount([capp.objects(f)["label"] for f in frames], minlength=4)) == C_LABELS[source]
    assert _cluster_differences(capp, frames) == {}


@pytest.mark.slow
def test_readings_beyond_4_m_are_kept_as_in_the_c(capp, recorded_raw):
    # The C keeps every reading with a valid status (test_tof.c appMain), and
    # so does as_flown (max_range 32.767 m, the driver's int16 mm): two zones of
    # the recordings read 4.001 m, and the clustering agrees on them too.
    clean = as_flown_sanitized(recorded_raw)
    assert (recorded_raw > 4.0).sum() == 2 and np.array_equal(np.isfinite(clean), np.isfinite(recorded_raw))
    assert _cluster_differences(capp, clean, c_frames=recorded_raw) == {}


@pytest.mark.parametrize("ref1, ref2, c_angle", [
    (1.94066608, 1.94992149, False),  # a random frame's bottom edge readings
    (1.048, 1.053, False),  # float32 fails |sin a / sqrt(..)| < 1 here, float64 passes
    (1.941, 1.95, True),
    (1.0, 1.0, True),
    (1.0, 2.0, True),
])
def test_approach_angle_in_float32_as_the_c(capp, ref1, ref2, c_angle):
    # The bug this test found in the port (fixed in policy/edge_wall.py): the
    # angle was computed in float64, so edge columns near ref1 = ref2 cos(a)
    # made an angled wall where the C, in float32, saw none.
    import ctypes
    fn = capp.lib.computeAproachingAngle
    fn.argtypes, fn.restype = [ctypes.c_float, ctypes.c_float], ctypes.c_float
    assert (fn(ref1, ref2) != -1) is c_angle
    assert (edge_wall.approach_angle_c(float(np.float32(ref1)), float(np.float32(ref2)), True)
            is not None) is c_angle


# --- detector queue (mapping.c mapObjectMovement, queue_drone.c) ---------------

@pytest.mark.slow
@pytest.mark.parametrize("source, c_detections", [("random", 401), ("recorded", 97)])
def test_detector_queue_matches_the_c(capp, source, c_detections, request):
    seqs = _sequences(source, request.getfixturevalue("recorded") if source == "recorded" else None)
    n = detections = 0
    for seq in seqs:
        capp.mapping_reset()
        py = RangeQueueDetector(S)
        for t, fs in enumerate(seq):
            n += 1
            focus, c_sensor = capp.mapping_step(fs)
            assert py.update(fs, 0.0, t * FRAME_PERIOD) == (c_sensor if focus else None), (n, t)
            for s in range(4):  # the queues themselves, entry by entry
                assert np.array_equal(np.float32(py.queue(s)), np.float32(capp.mapping_queue(s))), (n, t, s)
            if focus:  # FOCUS: the C's next call empties its queues; back to SEARCH
                detections += 1
                capp.mapping_step(fs)
                capp.set_state(focus=False)
                py.reset()
    assert n >= N and detections == c_detections


# --- PoC histogram and smoothing (avoidance.c fill_sensor_data, smooth_array) --

@pytest.mark.slow
@pytest.mark.parametrize("source", ["random", "recorded"])
def test_poc_histogram_and_smoothing_match_the_c(capp, source, request):
    rng = np.random.default_rng(3)
    if source == "random":
        sets = T.random_frames(rng, 4 * N).reshape(N, 4, 8, 8)
    else:
        sets = T.frame_sets(request.getfixturevalue("recorded"), rng, N)
    for k, fs in enumerate(sets):
        moving = [None, 0, 1, 2, 3][k % 5]
        raw, smoothed = capp.poc(fs, moving)
        h = ph.histogram(fs, moving, S)
        blind = raw == -1
        assert np.array_equal(blind, h.blind) and np.array_equal(smoothed == -1, blind), k
        assert np.abs(raw[~blind] - h.segments[~blind]).max() <= POC_TOL, k
        assert np.abs(smoothed[~blind] - h.smoothed[~blind]).max() <= POC_TOL, k


# --- decision, regularisation, speed (avoidance.c avoidance_main) --------------

def _decide_both(capp, steps) -> tuple[int, int, int]:
    """Run the C and catchme through ``steps`` (each (frames, smoothed or None,
    moving sensor)) in one FOCUS; a return to SEARCH re-enters FOCUS at once,
    memories kept (the C's AvoidanceData persists). Returns (steps, avoiding
    steps, FOCUS exits)."""
    capp.avoidance_reset()
    dec, per = Decider(S), Perceiver(S)
    per.state = State.FOCUS
    n = active = exits = 0
    for frames, smoothed, moving in steps:
        c = capp.avoidance_step(frames=frames, poc=smoothed, moving_sensor=moving)
        if smoothed is None:
            h = ph.histogram(frames, moving, S)
            d = dec.step(h.smoothed, h.blind)
        else:
            blind = smoothed == -1
            d = dec.step(np.where(blind, S.histogram.blind_poc, smoothed), blind)
        per.end_frame(d.avoiding)
        assert abs(c["vx"] - d.vx) <= VEL_TOL and abs(c["vy"] - d.vy) <= VEL_TOL, (n, c, d)
        assert c["last_area"] == dec.state.previous, n
        assert (per.state is State.SEARCH) is (not c["focus"]), n
        n, active = n + 1, active + d.avoiding
        if not c["focus"]:
            exits += 1
            per.state = State.FOCUS
    return n, active, exits


@pytest.mark.slow
def test_decision_on_random_poc_arrays_matches_the_c(capp):
    rows = T.random_poc_sequences(np.random.default_rng(4), N)
    n, active, exits = _decide_both(capp, ((None, r, None) for seq in rows for r in seq))
    assert (n, active, exits) == (10060, 5508, 22) and n >= N


def test_decision_on_poc_storage_matches_the_c(capp):
    rows = T.poc_storage()
    if rows is None:
        pytest.skip(NO_LOGS)
    n, active, exits = _decide_both(capp, ((None, r, None) for r in rows))
    assert (n, active, exits) == (8282, 7459, 4)


@pytest.mark.slow
def test_decision_on_recorded_frames_matches_the_c(capp, recorded):
    # The whole avoidance stage: frames -> histogram -> smoothing -> decision.
    seqs = _recorded_sequences(recorded)
    moving = [None, 0, 1, 2, 3]
    steps = ((fs, None, moving[i % 5]) for i, seq in enumerate(seqs) for fs in seq)
    n, active, exits = _decide_both(capp, steps)
    assert (n, active, exits) == (15840, 15565, 1) and n >= N


# --- focus yaw PID (focus.c focus_main) ----------------------------------------

@pytest.mark.slow
def test_focus_pid_matches_the_c(capp):
    rng = np.random.default_rng(5)
    capp.focus_reset()
    pid, tick, yaw_c, n, moved = FocusPID(S), 1000, 0.0, 0, 0
    for seq in random_sequences(rng, N):
        m = int(rng.integers(0, 4))
        for fs in seq:
            tick += int(rng.choice([66, 67, 67, 133]))  # 15 Hz, a dropped frame now and then
            yaw_c = capp.focus_step(fs, m, tick, yaw_c)
            f = cluster_features_all(fs[m][None], S)[0]
            if f is not None and f.is_object:
                pid.update(focus_error(f.center_col, S), tick / 1000, f.center_col)
            assert abs(yaw_c - math.degrees(pid.output)) <= YAW_TOL, n
            n, moved = n + 1, moved + (yaw_c != 0)
    assert n == 10047 and moved >= N // 2


# --- the whole loop (test_tof.c: mapping_main, focus_main, avoidance_main) -----

@pytest.mark.slow
@pytest.mark.parametrize("source, c_detections, c_moving", [("random", 22, 4907), ("recorded", 2, 15537)])
def test_whole_loop_matches_the_c(capp, source, c_detections, c_moving, request):
    # One continuous flight (no resets): SEARCH, detections, FOCUS with the yaw
    # PID and avoidance, exits after 200 quiet frames. Both sides get the same
    # frames (as_flown's sanitize applied: see the input-difference test).
    if source == "random":
        stream = np.concatenate(random_sequences(np.random.default_rng(1), N))
    else:
        seqs = _recorded_sequences(request.getfixturevalue("recorded"))
        stream = as_flown_sanitized(np.concatenate(seqs).reshape(-1, 8, 8)).reshape(-1, 4, 8, 8)
    rng = np.random.default_rng(6)
    capp.loop_reset()
    pol = HeuristicPolicy(S)
    tick, yaw, detections, moved, was_focus = 1000, 0.0, 0, 0, False
    for k, fs in enumerate(stream):
        tick += int(rng.choice([66, 67, 67, 133]))
        yaw += rng.normal(0, 2)  # deg; only the C's always-true position gate reads it
        c = capp.loop_step(fs, yaw, tick)
        cmd = pol.step(fs, math.radians(yaw), tick / 1000)
        assert abs(c["vx"] - cmd.vx) <= VEL_TOL and abs(c["vy"] - cmd.vy) <= VEL_TOL, (k, c, cmd)
        assert abs(c["yaw_rate"] - math.degrees(cmd.yaw_rate)) <= YAW_TOL, (k, c, cmd)
        assert (pol.state is State.FOCUS) is c["focus"], k
        if c["focus"]:
            assert pol.perceiver.moving_sensor == c["moving_sensor"], k
        detections += c["focus"] and not was_focus
        moved += c["vx"] != 0 or c["vy"] != 0
        was_focus = c["focus"]
    assert len(stream) >= N and (detections, moved) == (c_detections, c_moving)
