"""Property tests: any input gives a finite, bounded command and no exception."""
import math

import numpy as np
import pytest
from hypothesis import given, settings as hsettings, strategies as st
from hypothesis.extra.numpy import arrays

from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant, sanitize
from catchme.policy.frames import FRAME_PERIOD

S = HeuristicSettings()
PRESETS = {"as_written": HeuristicSettings.as_written(), "as_flown": HeuristicSettings.as_flown()}
zone = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([np.nan, -1.0, 0.0, 1e300, -1e300, np.inf, -np.inf]),
    st.floats(0.05, 4.0),
)
frame_sets = arrays(np.float64, (4, 8, 8), elements=zone)
times = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(0, 1e6))


def assert_bounded(cmd, s=S):
    assert all(math.isfinite(x) for x in (cmd.vx, cmd.vy, cmd.yaw_rate))
    assert math.hypot(cmd.vx, cmd.vy) <= s.limits.max_speed + 1e-12
    assert abs(cmd.yaw_rate) <= s.limits.max_yaw_rate + 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("variant", list(Variant))
@hsettings(max_examples=60, deadline=None)
@given(seq=st.lists(st.tuples(frame_sets, times, times), min_size=1, max_size=6))
def test_any_frames_give_bounded_command(preset, variant, seq):
    s = PRESETS[preset]
    pol = HeuristicPolicy(s, variant=variant)
    for frames, yaw, t in seq:
        assert_bounded(pol.step(frames, yaw, t), s)


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("variant", list(Variant))
@hsettings(max_examples=30, deadline=None)
@given(near=st.lists(st.tuples(st.floats(0.05, 4.0), st.integers(0, 3)), min_size=1, max_size=40))
def test_valid_frame_sequences_give_bounded_command(preset, variant, near):
    # Long runs of plausible frames reach the states random garbage does not
    # (FOCUS, a full 20-entry range queue, the PID's later steps).
    s = PRESETS[preset]
    pol = HeuristicPolicy(s, variant=variant)
    base = np.full((4, 8, 8), 3.5)
    for k, (d, sensor) in enumerate(near):
        f = base.copy()
        f[sensor, 2:6, 2 + k % 5:4 + k % 5] = d
        assert_bounded(pol.step(f, 0.1 * k, k * FRAME_PERIOD), s)


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("variant", list(Variant))
@pytest.mark.parametrize("frames", [
    None, [], "garbage", np.zeros((4, 8)), np.full((4, 8, 8), np.nan), np.full((4, 8, 8), -1.0),
    np.full((4, 8, 8), np.inf), np.full((4, 8, 8), 1e9), np.zeros((4, 8, 8)), np.full((4, 8, 8), 0.01),
    [[["a"] * 8] * 8] * 4,
])
def test_malformed_frames(preset, variant, frames):
    s = PRESETS[preset]
    pol = HeuristicPolicy(s, variant=variant)
    for k in range(20):
        assert_bounded(pol.step(frames, 0.1 * k, k * FRAME_PERIOD), s)


def test_sanitize_makes_invalid_nan():
    f = np.full((4, 8, 8), 1.0)
    f[0, 0, :5] = [-1.0, np.inf, 0.0, 5.0, np.nan]
    out = sanitize(f)
    assert np.isnan(out[0, 0, :5]).all() and (out[0, 0, 5:] == 1.0).all() and out.shape == (4, 8, 8)
    assert np.isnan(sanitize(np.zeros((3, 8, 8)))).all()


@pytest.mark.parametrize("part, field, value, match", [
    ("histogram", "smoothing_window", 4, r"histogram\.smoothing_window: must be odd"),
    ("detector", "queue_length", 1, r"detector\.queue_length"),
    ("limits", "max_speed", -1.0, r"limits\.max_speed: must be positive"),
    ("histogram", "min_weight", 1.5, r"histogram\.min_weight"),
    ("velocity", "escape_speed", float("nan"), r"velocity\.escape_speed: must be finite"),
    ("histogram", "rows", (8,), r"histogram\.rows"),
])
def test_bad_settings_name_the_field(part, field, value, match):
    with pytest.raises(ValueError, match=match):
        HeuristicSettings(**{part: {field: value}})
    with pytest.raises(ValueError, match=match):  # the same through replace
        HeuristicSettings().replace(**{part: {field: value}})


def test_replace_changes_only_the_named_fields():
    s = HeuristicSettings.as_flown()
    t = s.replace(focus={"kp": 6.0}, single_precision=False)
    assert t.focus.kp == 6.0 and t.focus.ki == s.focus.ki and not t.single_precision
    assert t.replace(focus={"kp": s.focus.kp}, single_precision=True) == s
    assert HeuristicSettings.as_flown(focus={"kp": 6.0}, single_precision=False) == t
    assert s.replace(histogram=s.histogram) == s  # a whole part


@pytest.mark.parametrize("changes, match", [
    ({"focuss": {"kp": 1.0}}, "no part or field 'focuss'"),
    ({"focus": {"k_p": 1.0}}, r"HeuristicSettings\.focus: no field 'k_p'"),
    ({"focus_kp": 1.0}, "no part or field 'focus_kp'"),  # the flat names are gone
])
def test_replace_refuses_unknown_names(changes, match):
    with pytest.raises(ValueError, match=match):
        HeuristicSettings().replace(**changes)
