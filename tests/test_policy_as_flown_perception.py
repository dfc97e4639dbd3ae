"""The C app's perception rules behind HeuristicSettings.as_flown() (policy/
clustering, edge_wall, detector, focus, perception): each rule on hand-made
inputs whose answer follows from the C source (cited per test), and as_written
left as it was."""
import math

import numpy as np
import pytest

from catchme.eval.studies.synthetic import render
from catchme.policy import HeuristicPolicy, HeuristicSettings, Label, State, Variant, sanitize
from catchme.policy.clustering import center_index, cluster_c, cluster_features, first_run_center
from catchme.policy.detector import RangeQueueDetector, range_score
from catchme.policy.edge_wall import edge_columns_wall
from catchme.policy.focus import FocusPID, focus_error, pid_step
from catchme.policy.perception import Perceiver
from catchme.policy.settings import CenterRule, DetectorKind, FocusExit
from catchme.policy.frames import FRAME_PERIOD
from catchme.eval.studies.scenes import PERSON_R

FLOWN = HeuristicSettings.as_flown()
WRITTEN = HeuristicSettings.as_written()
DT = FRAME_PERIOD
DRONE = np.array([3.5, 3.5])


# --- clustering (c-app/objects.c label_nearest_object, recursive_cluster; helper.c minimum)

def reference_cluster(flat, margin=0.3):
    """The C's rules, written out independently: invalid -> 3 in a copy, the
    first zone below 3 (else zone 32 at 3) seeds, recursion on index +-1 and +-8."""
    m = [3.0 if not math.isfinite(v) else float(v) for v in flat]
    best, seed = 3.0, 32
    for i, v in enumerate(flat):
        if math.isfinite(v) and v < best:
            best, seed = float(v), i
    obj = [0] * 64

    def rec(i):
        if 0 <= i < 64 and not obj[i] and m[i] < best + margin:
            obj[i] = 1
            for j in (i - 1, i + 1, i - 8, i + 8):
                rec(j)
    rec(seed)
    return np.array(obj, bool), seed, best


@pytest.mark.parametrize("seed", range(8))
def test_c_cluster_matches_the_c_rules_on_random_frames(seed):
    rng = np.random.default_rng(seed)
    frames = rng.uniform(0.3, 3.6, (50, 64))
    frames[rng.random((50, 64)) < 0.25] = np.nan
    frames[rng.random(50) < 0.2] += 2.0  # some frames with nothing under 3 m
    s = HeuristicSettings.as_flown(single_precision=False)
    bits, seeds, closest, _ = cluster_c(frames, s)
    for k in range(len(frames)):
        mask, sd, best = reference_cluster(frames[k])
        got = np.array([(bits[k] >> i) & 1 for i in range(64)], bool)
        assert (got == mask).all() and seeds[k] == sd and closest[k] == pytest.approx(best)


@pytest.mark.parametrize("settings, joined", [(FLOWN, True), (WRITTEN, False)])
def test_row_end_neighbours_the_next_row_start(settings, joined):
    f = np.full((8, 8), np.nan)
    f[3, 7], f[4, 0] = 1.0, 1.1  # zone 31 and zone 32: adjacent indices, opposite edges
    assert cluster_features(f, settings).mask[4, 0] == joined


def test_nothing_under_3m_seeds_zone_32_and_invalid_zones_join():
    f = np.full((8, 8), np.nan)
    f[0, :] = 3.2  # valid but never a seed; joins (3.2 < 3 + 0.3)
    f[7, :] = 3.4  # too far to join
    feat = cluster_features(f, FLOWN)
    assert feat.seed == (4, 0) and feat.min_distance == 3.0
    assert feat.size == 56 and not feat.mask[7].any()
    assert cluster_features(f, WRITTEN).seed == (0, 0)


def test_single_precision_ties_as_the_stm32():
    # 0.803 - 0.503 is 0.3 in decimal; in float32, 0.503f + 0.3f > 0.803f, so the
    # zone joins on the STM32 and (in float64) not. Readings in whole millimetres
    # tie like this often (about one pair in five 300 mm apart).
    f = np.full((8, 8), 2.9)
    f[2:6, 3] = 0.503
    f[2:6, 4] = 0.803
    f32 = np.float32
    assert f32(0.803) < f32(0.503) + f32(0.3) and not 0.803 < 0.503 + 0.3
    assert cluster_features(f, FLOWN).size == 8
    assert cluster_features(f, HeuristicSettings.as_flown(single_precision=False)).size == 4


# --- gating and centre (objects.c objects_main, getCenter, detect_ceiling_or_floor)

@pytest.mark.parametrize("zones, label", [
    (4, Label.SMALL), (5, Label.OBJECT), (54, Label.OBJECT), (55, Label.WALL)])
def test_size_gate_between_4_and_55(zones, label):
    # zones from (1, 0) on in index order, closest zone in column 4 (no edge test)
    f = np.full(64, 2.9)
    f[8:8 + zones] = 1.0
    f[8 + min(zones, 5) - 1] = 0.9
    feat = cluster_features(f.reshape(8, 8), FLOWN)
    assert feat.size == zones and feat.label is label


@pytest.mark.parametrize("counts, first_run, span", [
    ([0, 3, 3, 0, 3, 3, 3, 0], 1, 3),  # the first run 1..2; the span 1..6
    ([0, 0, 0, 0, 0, 3, 3, 3], 6, 6),  # a run to the edge: 5..7 -> 6
    ([2, 2, 2, 2, 2, 2, 2, 2], 3, 3),  # no column of 3: 0..7 -> 3 (span: any zone, 0..7 -> 3)
    ([0, 0, 0, 3, 3, 0, 0, 0], 3, 3),  # 3.5 rounds down
    ([0, 0, 0, 0, 3, 3, 0, 0], 5, 5),  # 4.5 rounds up
])
def test_centre_rules(counts, first_run, span):
    assert first_run_center(counts, 3) == first_run
    assert center_index(counts, FLOWN) == first_run
    span_rule = HeuristicSettings(clustering={"center_min_zones": 3, "center_rule": CenterRule.SPAN})
    assert center_index(counts, span_rule) == span


def test_no_qualifying_row_is_row_3_not_floor():
    # a post in column 3 (rows 3-7) with a foot in column 4 (rows 6-7): no row
    # holds 3 zones, so the C's rows span 0..7 (centre 3); the prose reading's
    # rows of two zones are 6 and 7 (centre 7, the floor)
    f = np.full((8, 8), 2.9)
    f[3:8, 3] = 1.0
    f[6:8, 4] = 1.0
    assert cluster_features(f, FLOWN).center_row == 3
    assert cluster_features(f, FLOWN).label is Label.OBJECT
    assert cluster_features(f, WRITTEN).label is Label.FLOOR


# --- the angled-wall test on the edge columns (objects.c detect_wall .. check_third_Col)

def edge_frame(col_values, top=3, closest_col=0):
    """Left-edge columns 0, 1, 2 uniform from the bottom up to row ``top``
    (invalid above), a far background elsewhere; the closest zone in the edge."""
    f = np.full((8, 8), 2.9)
    f[7, 7] = np.nan  # the right edge fails at once (invalid bottom zone)
    for c, v in enumerate(col_values):
        f[:top, c] = np.nan
        f[top:, c] = v
    f[7, closest_col] = min(col_values) - 0.2
    return f


def wall_third(ref1, ref2):
    """Eq. 4.7's third-column distance from the first two."""
    a = 0.0982
    c = ref1 / ref2
    b = math.acos(math.sin(a) / math.sqrt(c * c - 2 * c * math.cos(a) + 1))
    return ref1 * math.cos(b) / math.cos(b + 0.1963)


@pytest.mark.parametrize("case, skip_third, wall", [
    ("consistent", True, True), ("consistent", False, True),
    ("third_off", True, True),  # the C's bug: the third column is never looked at
    ("third_off", False, False),
    ("second_breaks_elsewhere", True, False),
    ("bottom_invalid", True, False),
])
def test_edge_columns_wall(case, skip_third, wall):
    ref1, ref2 = 1.0, 1.12
    third = wall_third(ref1, ref2) if case != "third_off" else wall_third(ref1, ref2) + 0.4
    f = edge_frame((ref1, ref2, third))
    f[7, 0] = ref1  # keep the first column uniform
    if case == "second_breaks_elsewhere":
        f[6, 1] = ref2 + 0.3  # the second column breaks at row 6, the first at row 2
    if case == "bottom_invalid":
        f[7, 0] = np.nan
    s = HeuristicSettings.as_flown(clustering={"angled_wall_skip_third_column": skip_third})
    assert edge_columns_wall(f, 0, s) is wall


def test_edge_test_only_with_the_closest_zone_in_an_edge_column():
    f = edge_frame((1.0, 1.12, wall_third(1.0, 1.12)))
    f[7, 0] = 1.0
    assert edge_columns_wall(f, 0, FLOWN) and not edge_columns_wall(f, 3, FLOWN)


# --- the range-queue detector (mapping.c, queue_drone.c)

@pytest.mark.parametrize("queue, expected", [
    ([1.0] * 20, 0.0),
    # a ramp of 0.05 m a frame: 18 pairs of 0.1 m; the two wrapped pairs (0.9 m) dropped
    (list(1.0 + 0.05 * np.arange(20)), 1.8 / 0.95),
    # one 0.6 m jump: every pair across it is dropped
    ([1.0] * 10 + [1.6] * 10, 0.0),
    ([1.0, 1.4] * 10, 0.0),  # entries two apart are equal: a flicker scores nothing
])
def test_range_score(queue, expected):
    assert range_score(queue) == pytest.approx(expected, rel=1e-12)
    assert range_score(queue, single=True) == pytest.approx(expected, rel=1e-6)


def obj(d):
    f = np.full((8, 8), np.nan)
    f[2:6, 3:5] = d
    return cluster_features(f, FLOWN)


def test_padding_repeats_the_last_entry():
    det = RangeQueueDetector(FLOWN)
    det.push(0, obj(1.0))
    det.push(0, obj(1.2))
    det.push(0, None)
    np.testing.assert_allclose(det.queue(0), [1.0, 1.2] + [1.2] * 9)
    det.push(1, None)  # an empty queue stays empty
    assert det.queue(1).size == 0


def test_detection_needs_a_full_queue_of_approach():
    det = RangeQueueDetector(FLOWN)
    scores = [det.push(0, obj(2.5 - 0.05 * k)) for k in range(20)]
    assert scores[:19] == [None] * 19 and scores[19] == pytest.approx(1.8 / 0.95, rel=1e-5)


@pytest.mark.parametrize("priority, winner", [((0, 1, 2, 3), 1), (None, 2), ((3, 2, 1, 0), 2)])
def test_simultaneous_detections(priority, winner):
    s = HeuristicSettings.as_flown(detector={"priority": priority})
    det = RangeQueueDetector(s)
    hit = None
    for k in range(20):
        feats = [None, obj(2.5 - 0.05 * k), obj(2.0 - 0.05 * k), None]
        hit = det.update(None, 0.0, k * DT, feats)
    assert hit == winner


# --- the focus PID (focus.c PID_Controller, test_tof.c set_default_FocusData)

@pytest.mark.parametrize("col, dt, integral, expected_deg, integral_after", [
    (5, 0.05, 0.0, 5 * -1 + 1 * -1 / 0.05 + 0.3 * -0.05, -0.05),  # D on a stale lastErr of 0
    (0, 0.05, 0.0, 80.0, 0.2),  # 20 + 80 + ...: clamped at 80 deg/s
    (3, 0.05, 7.0, 0.0, 0.0),  # centre: error 0 and the integral reset
    (6, 1.0, 10.0, 5 * -2.5 + 1 * -2.5 + 0.3 * 7.5, 7.5),  # no anti-windup, dt is the gap
])
def test_pid_step_as_flown(col, dt, integral, expected_deg, integral_after):
    e = focus_error(col, FLOWN)
    u, integ = pid_step(e, dt, e, math.radians(integral), col, FLOWN)
    assert math.degrees(u) == pytest.approx(expected_deg, rel=1e-12, abs=1e-12)
    assert math.degrees(integ) == pytest.approx(integral_after, abs=1e-12)


def test_pid_first_step_ever_only_stores_its_time():
    pid = FocusPID(FLOWN)
    assert pid.update(focus_error(0, FLOWN), 1.0, 0) == 0.0
    assert math.degrees(pid.update(focus_error(5, FLOWN), 1.05, 5)) == pytest.approx(-5 - 20 - 0.015)


def test_written_pid_unchanged():
    pid = FocusPID(WRITTEN)
    e = focus_error(0, WRITTEN)
    assert pid.update(e, 0.0) == pytest.approx(WRITTEN.focus.kp * e)


# --- SEARCH/FOCUS (avoidance.c closest_area_avoidance: AbortCounter)

def focused_perceiver(settings):
    p = Perceiver(settings)
    p.state, p.moving_sensor = State.FOCUS, 0
    return p


def test_focus_ends_on_the_201st_quiet_frame_cumulatively():
    p = focused_perceiver(FLOWN)
    for k in range(300):  # avoiding frames in between do not reset the count
        p.end_frame(avoiding=(k % 3 == 0))
    assert p.state is State.FOCUS and p.quiet == 200
    p.end_frame(avoiding=True)
    assert p.state is State.FOCUS
    p.end_frame(avoiding=False)
    assert p.state is State.SEARCH and p.moving_sensor is None and p.quiet == 0


def test_losing_the_object_does_not_end_focus_as_flown():
    p = focused_perceiver(FLOWN)
    empty = np.full((4, 8, 8), np.nan)
    for k in range(50):
        p.update(empty, 0.0, k * DT)
    assert p.state is State.FOCUS
    w = focused_perceiver(WRITTEN)
    for k in range(WRITTEN.machine.lost_frames):
        w.update(empty, 0.0, k * DT)
    assert w.state is State.SEARCH


def approach_then_leave(settings, variant, n_leave=260):
    """A person walks at the drone, then vanishes; the drone holds yaw 0 (the
    command's yaw rate is not integrated), so the person stays in view."""
    pol = HeuristicPolicy(settings, variant)
    states = []
    for k in range(40 + n_leave):
        t = k * DT
        people = [(DRONE[0] + max(3.0 - 1.0 * t, 0.8), DRONE[1], PERSON_R)] if k < 40 else []
        pol.step(render(DRONE, 0.0, people=people), 0.0, t)
        states.append(pol.state)
    return states


@pytest.mark.parametrize("variant", [Variant.FULL, Variant.FOCUS_ONLY, Variant.SEARCH_ONLY])
def test_focus_lasts_201_quiet_frames_in_every_variant(variant):
    states = approach_then_leave(FLOWN, variant)
    first = states.index(State.FOCUS)
    last = len(states) - 1 - states[::-1].index(State.FOCUS)
    assert first < 40 and all(s is State.FOCUS for s in states[first:last + 1])
    assert last + 1 < len(states) and last - first + 1 >= 201


def test_as_written_leaves_focus_after_lost_frames():
    states = approach_then_leave(WRITTEN, Variant.FULL, n_leave=30)
    assert states[40 + WRITTEN.machine.lost_frames - 1] is State.SEARCH


@pytest.mark.parametrize("part, field, value, match", [
    ("clustering", "size_min", 0, r"clustering\.size_max"),
    ("detector", "range_pair_gap", 20, r"detector\.range_pair_gap"),
    ("detector", "priority", (0, 1, 2), r"detector\.priority"),
    ("focus", "error_table", (0.0,) * 7, r"focus\.error_table"),
    ("detector", "kind", "range", r"detector\.kind: must be a DetectorKind"),
    ("machine", "focus_exit", FocusExit.QUIET_FRAMES.value, r"machine\.focus_exit"),
    ("clustering", "seed_cap", -1.0, r"clustering\.seed_cap"),
    ("detector", "range_padding", -1, r"detector\.range_padding"),
])
def test_bad_as_flown_settings_name_the_field(part, field, value, match):
    with pytest.raises(ValueError, match=match):
        HeuristicSettings.as_flown(**{part: {field: value}})


def test_as_flown_perception_differs_only_where_the_table_says():
    from catchme.policy.settings import AS_FLOWN_PERCEPTION
    assert FLOWN.detector.kind is DetectorKind.RANGE_QUEUE
    for part, v in AS_FLOWN_PERCEPTION.items():
        if isinstance(v, dict):
            for k, x in v.items():
                assert getattr(getattr(FLOWN, part), k) == x, (part, k)
        else:
            assert getattr(FLOWN, part) == v
    assert WRITTEN == HeuristicSettings()


def test_as_flown_runs_on_sanitised_synthetic_frames():
    frames = sanitize(render(DRONE, 0.0, people=[(4.8, 3.5, PERSON_R)]))
    assert cluster_features(frames[0], FLOWN).label is Label.OBJECT


# --- recorded frames (shared/data/matrix-tof-flights; skipped without them)

def _recorded_runs():
    from catchme.eval.data import recordings as R
    root = R.data_root()
    if root is None:
        return []
    names = R.list_runs(root)
    firsts = {}
    for n in names:  # the first run of each group, whatever the folder holds
        firsts.setdefault(n[0], n)
    return list(firsts.values())


@pytest.mark.slow
@pytest.mark.skipif(not _recorded_runs(), reason="recordings not found (set CATCHME_DATA)")
@pytest.mark.parametrize("preset", ["as_flown", "as_written"])
@pytest.mark.parametrize("variant", list(Variant))
def test_every_variant_runs_on_recorded_frames(preset, variant):
    from catchme.eval.data import recordings as R
    s = getattr(HeuristicSettings, preset)()
    lim_v, lim_w = s.limits.max_speed + 1e-12, s.limits.max_yaw_rate + 1e-12
    for name in _recorded_runs():
        rec = R.load_run(name)
        yaw = rec.yaw_at(rec.t)
        pol = HeuristicPolicy(s, variant)
        for k in range(0, min(len(rec.t), 900)):
            f = np.full((4, 8, 8), np.nan)
            f[0] = rec.frames[k]
            f[2] = rec.frames[max(k - 40, 0)]  # a second, delayed view behind
            cmd = pol.step(f, yaw[k], rec.t[k])
            assert all(math.isfinite(x) for x in (cmd.vx, cmd.vy, cmd.yaw_rate))
            assert math.hypot(cmd.vx, cmd.vy) <= lim_v and abs(cmd.yaw_rate) <= lim_w


@pytest.mark.parametrize("distance", [1.5, 2.0])
def test_a_person_in_the_edge_column_is_a_wall_as_flown(distance):
    # Yaw 20 deg puts the synthetic person's closest zone in column 7; its
    # columns are uniform from the bottom up (a vertical cylinder), and so are
    # the far background's columns 0-2: both edges pass the C's test.
    f = sanitize(render(DRONE, math.radians(20), people=[(DRONE[0] + distance, DRONE[1], PERSON_R)]))
    flown, written = cluster_features(f[0], FLOWN), cluster_features(f[0], WRITTEN)
    assert flown.seed[1] == 7 and flown.label is Label.ANGLED_WALL
    assert written.label is Label.OBJECT


@pytest.mark.parametrize("settings, closest", [(FLOWN, 0.0), (WRITTEN, 1.0)])
def test_a_zero_reading_is_valid_as_flown(settings, closest):
    # test_tof.c keeps every status-5/9 reading: 0 mm is a 0 m zone there
    f = np.full((4, 8, 8), 2.5)
    f[0, 2:6, 3:5] = 1.0
    f[0, 4, 4] = 0.0
    p = Perceiver(settings)
    p.update(f, 0.0, 0.0)
    out = sanitize(f, settings.inputs.max_range, settings.inputs.zero_is_valid)
    assert cluster_features(out[0], settings).min_distance == closest
