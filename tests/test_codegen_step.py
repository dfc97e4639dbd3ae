"""The whole heuristic step in C (codegen/c/step, codegen/step.py): generated
constants, warning-free builds under the firmware's flags, the input guard, and
step-by-step equivalence with ``HeuristicPolicy`` (as flown, and the Python
controller's rules) on random and recorded frame sequences (the inputs and replays are
``catchme.eval.studies.step_equivalence``'s, which prints the full figures)."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catchme.codegen import build, step
from catchme.eval.studies.step_equivalence import TOL, have_recordings, heuristic_replay, random_steps, recorded_steps
from catchme.mpc import MpcSettings
from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant
from catchme.policy.avoidance import N_SEGMENTS
from catchme.policy.frames import FRAME_PERIOD, SENSOR_ANGLES
from catchme.policy.settings import CenterRule, MinRule, RegularisationMemory, SmoothingKind

AS_FLOWN = HeuristicSettings.as_flown()
_GUARDED = step.CStepPolicy()  # one instance over all examples: its state carries across them


# --- generated constants -------------------------------------------------------

@pytest.mark.parametrize("part, field, value, define, text", [
    ("machine", "search_yaw_rate", math.radians(40.0), "CATCHME_SEARCH_YAW_RATE",
     repr(float(np.float32(math.radians(40))))),
    ("detector", "queue_length", 12, "CATCHME_QLEN", "12"),
    ("machine", "quiet_frames", 7, "CATCHME_QUIET_FRAMES", "7"),
    ("limits", "max_speed", 1.25, "CATCHME_MAX_SPEED", "1.25f"),
    ("clustering", "size_max", 60, "CATCHME_SIZE_NONWALL_MAX", "57"),  # wall_fraction 0.9 of 64 bounds it then
])
def test_config_follows_the_settings(part, field, value, define, text):
    h = step.config_header(AS_FLOWN.replace(**{part: {field: value}}))
    line = next(x for x in h.splitlines() if x.startswith(f"#define {define} "))
    assert line.split()[2].startswith(text)


def test_shared_constants_are_generated_not_written_in_c():
    """The segment count and the frame period have one home each
    (catchme.policy.avoidance, catchme.policy.frames): the generated headers
    carry them, and no C source under codegen/c repeats them."""
    vals = step.config_values(AS_FLOWN)
    assert vals["CATCHME_NSEG"] == str(N_SEGMENTS)
    assert vals["CATCHME_FRAME_PERIOD"] == step._f(FRAME_PERIOD)
    mpc = step.mpc_config_values(MpcSettings(), AS_FLOWN)
    assert mpc["CATCHME_MPC_NSEG"] == str(N_SEGMENTS)
    assert mpc["catchme_mpc_sensor_angle"].endswith("{" + ", ".join(step._f(a) for a in SENSOR_ANGLES) + "};")
    c_dir = Path(step.__file__).parent / "c"
    for p in sorted(c_dir.rglob("*.[ch]")):
        text = re.sub(r"/\*.*?\*/", "", p.read_text(), flags=re.S)  # code, not comments
        assert not re.search(r"#define\s+\w*(NSEG|SEGMENTS)\s+\d", text), p.name
        assert not re.search(r"\b1(000)?\.0*f?\s*/\s*15(\.0*)?f?\b", text), p.name


def test_regularisation_bound_above_one_stays_above_one():
    # as_flown's last bound is nextafter(1, 2); float32(that) is 1.0, which would turn "< bound" false at 1.0
    vals = step.config_values(AS_FLOWN)["catchme_reg_bound"]
    last = float(vals.split("{")[1].split("}")[0].split(",")[-1].strip().rstrip("f"))
    assert np.float32(last) > np.float32(1.0)


@pytest.mark.parametrize("changes, match", [
    ({"clustering": {"center_rule": CenterRule.SPAN}}, r"clustering\.center_rule.*implements <CenterRule"),
    ({"decision": {"min_rule": MinRule.OPPOSITE_THREAT}}, r"decision\.min_rule"),
    ({"histogram": {"smoothing_kind": SmoothingKind.MEAN_WITH_MAX}},
     r"histogram\.smoothing_kind.*C_APP.*or.*PYTHON_CONTROLLER"),
    ({"regularisation": {"memory": RegularisationMemory.FLOWN}}, r"regularisation\.memory"),
    ({"clustering": {"seed_cap": None}}, r"clustering\.seed_cap=None"),
])
def test_unsupported_rules_are_refused(changes, match):
    with pytest.raises(ValueError, match=match):
        step.config_header(AS_FLOWN.replace(**changes))


def test_unknown_variant_is_refused():
    with pytest.raises(ValueError, match="variant 'hover'"):
        step.config_header(AS_FLOWN, "hover")


def test_the_prose_reading_is_refused():
    with pytest.raises(ValueError, match="as_flown.*or as_python_controller"):
        step.config_header(HeuristicSettings.as_written())


@pytest.mark.parametrize("settings, blind, after", [
    (AS_FLOWN, "0", "0"),
    (HeuristicSettings.as_python_controller(), "1", "1"),
    (AS_FLOWN.replace(regularisation={"memory": RegularisationMemory.AFTER_ACTIVE}), "0", "1"),
])
def test_python_controller_rules_are_switched_in_the_config(settings, blind, after):
    v = step.config_values(settings)
    assert (v["CATCHME_EMPTY_IS_BLIND"], v["CATCHME_REG_AFTER_ACTIVE"]) == (blind, after)


# --- builds ---------------------------------------------------------------------

@pytest.mark.parametrize("arm", [False, True])
@pytest.mark.parametrize("variant", ["full", "avoid"])
def test_compiles_warning_free_with_firmware_flags(tmp_path, arm, variant):
    if arm and not build.have_arm():
        pytest.skip("arm-none-eabi-gcc not installed")
    step.write_sources(tmp_path, AS_FLOWN, variant)
    cc = build.ARM_CC if arm else "gcc"
    out = build.run([cc, *build.firmware_flags(arm=arm), "-c", "catchme_step.c", "-o", "s.o"], cwd=tmp_path)
    assert "warning" not in out


# --- input guard ------------------------------------------------------------------

GARBAGE = {
    "nan": np.full((4, 8, 8), np.nan),
    "negative": np.full((4, 8, 8), -1.0),
    "inf": np.full((4, 8, 8), np.inf),
    "huge": np.full((4, 8, 8), 1e30),
    "none": None,
    "wrong shape": np.ones((3, 8, 8)),
    "text": "frames",
}


@pytest.mark.parametrize("frames", GARBAGE.values(), ids=GARBAGE.keys())
@pytest.mark.parametrize("yaw, t", [(0.0, 1.0), (math.nan, math.nan), (math.inf, -math.inf), ("x", None)])
def test_bad_inputs_give_finite_bounded_commands(frames, yaw, t):
    c = step.CStepPolicy()
    rng = np.random.default_rng(0)
    for i in range(40):  # mixed with good frames so the machine is in every state
        f = frames if i % 2 else rng.uniform(0.2, 3.0, (4, 8, 8))
        cmd = c.step(f, yaw, t)
        v = (cmd.vx, cmd.vy, cmd.yaw_rate)
        assert all(math.isfinite(x) for x in v)
        assert math.hypot(cmd.vx, cmd.vy) <= AS_FLOWN.limits.max_speed + 1e-6
        assert abs(cmd.yaw_rate) <= AS_FLOWN.limits.max_yaw_rate + 1e-6


@pytest.mark.slow
@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=256, max_size=256),
       st.floats(allow_nan=True, allow_infinity=True), st.floats(allow_nan=True, allow_infinity=True))
def test_any_floats_give_finite_bounded_commands(values, yaw, t):
    c = _GUARDED
    cmd = c.step(np.array(values).reshape(4, 8, 8), yaw, t)
    assert all(math.isfinite(x) for x in (cmd.vx, cmd.vy, cmd.yaw_rate))
    assert math.hypot(cmd.vx, cmd.vy) <= AS_FLOWN.limits.max_speed + 1e-6
    assert abs(cmd.yaw_rate) <= AS_FLOWN.limits.max_yaw_rate + 1e-6


@pytest.mark.parametrize("frames, bit", [(None, 16), (np.full((4, 8, 8), np.nan), 16)])
def test_no_frames_is_flagged(frames, bit):
    c = step.CStepPolicy()
    c.step(frames, 0.0, 0.1)
    assert c.status & bit


def test_non_increasing_time_is_flagged():
    c = step.CStepPolicy()
    c.step(np.ones((4, 8, 8)), 0.0, 1.0)
    assert not c.status & 8
    c.step(np.ones((4, 8, 8)), 0.0, 1.0)
    assert c.status & 8


def test_two_live_policies_do_not_share_state():
    seq = random_steps(seed=5, n=200)[0]
    a, b = step.CStepPolicy(), step.CStepPolicy()
    ref = [a.step(*x) for x in seq]
    a.reset()
    mixed = []
    for x in seq:  # b steps in between on other frames: a must not notice
        mixed.append(a.step(*x))
        b.step(np.full((4, 8, 8), 0.5), 0.0, x[2])
    assert ref == mixed


def test_array_frames_step_as_any_other_input():
    """The simulator's (4, 8, 8) arrays go through the policy's float32 buffer:
    the same commands and statuses as the same frames given as nested lists."""
    fast, ref = step.CStepPolicy(), step.CStepPolicy()
    got, want = [], []
    for seq in random_steps(seed=6, n=300):
        fast.reset()
        ref.reset()
        for frames, yaw, t in seq:
            a = np.asarray(frames, dtype=float) * (1 + 3e-8)  # doubles between float32s: the cast rounds
            got.append((fast.step(a, yaw, t), fast.status))
            want.append((ref.step(a.tolist(), yaw, t), ref.status))
    assert len(got) >= 300 and got == want
    assert len({c for c, _ in got}) > 10  # the sequence moves the policy


# --- equivalence with the Python policy --------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("variant", ["full", "search", "focus", "avoid"])
def test_random_sequences_match_python(variant):
    err, states = heuristic_replay(random_steps(), variant)
    within = (err.max(axis=1) <= TOL).mean()
    assert within >= 0.99, f"{within:.4f} within {TOL}"
    assert sum(p != c for p, c in states) <= 0.01 * len(states)
    if variant == "full":  # the sequences exercise both states and the avoidance
        assert 0.05 < np.mean([p == "focus" for p, _ in states]) < 0.95


@pytest.mark.slow
def test_recorded_sequences_match_python():
    if not have_recordings():
        pytest.skip("real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")
    seqs = recorded_steps()
    err, states = heuristic_replay(seqs)
    within = (err.max(axis=1) <= TOL).mean()
    assert len(err) > 1000
    assert within >= 0.99, f"{within:.4f} within {TOL}"



#: The Python controller's rules in float32 (the C's arithmetic): what the C twin must equal.
PY32 = HeuristicSettings.as_python_controller(single_precision=True)


@pytest.mark.parametrize("variant", ["full", "focus"])
def test_python_controller_rules_match_python_on_random_sequences(variant):
    err, states = heuristic_replay(random_steps(n=600), variant, PY32)
    assert (err.max(axis=1) <= TOL).all(), f"largest {err.max():.3g}"
    assert all(p == c for p, c in states)


@pytest.mark.slow
@pytest.mark.parametrize("settings", [PY32, HeuristicSettings.as_python_controller()], ids=["float32", "float64"])
def test_python_controller_rules_match_python_on_recorded_sequences(settings):
    """The rules exactly (float32 on both sides); the reading as the Python
    controller computes it (float64) within 1e-3 on 99.9 % of the steps."""
    if not have_recordings():
        pytest.skip("real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")
    err, states = heuristic_replay(recorded_steps(), "full", settings)
    within = (err.max(axis=1) <= TOL).mean()
    assert len(err) > 1000 and all(p == c for p, c in states)
    assert within == 1.0 if settings is PY32 else within >= 0.999, f"{within:.5f} within {TOL}"


def test_each_python_controller_rule_is_needed():
    """The C with only one of the two rules switched fails the twin test: neither is dead code."""
    seqs = random_steps(n=600)
    for changes in ({"regularisation": {"memory": RegularisationMemory.EVERY_FRAME}},
                    {"histogram": {"smoothing_kind": SmoothingKind.C_APP}}):
        py = HeuristicPolicy(PY32, Variant.FULL)
        c = step.CStepPolicy(PY32.replace(**changes), "full")
        worst = 0.0
        for seq in seqs:
            py.reset()
            c.reset()
            for frames, yaw, t in seq:
                a, b = py.step(frames, yaw, t), c.step(frames, yaw, t)
                worst = max(worst, abs(a.vx - b.vx), abs(a.vy - b.vy))
        assert worst > TOL, f"{changes}: the C without the rule still matches"


@pytest.mark.parametrize("settings", [AS_FLOWN, PY32], ids=["as_flown", "python_controller"])
@pytest.mark.parametrize("sensor", [0, 2])
def test_start_focus_matches_python(settings, sensor):
    py, c = HeuristicPolicy(settings, Variant.FOCUS_ONLY), step.CStepPolicy(settings, "focus")
    for seq in random_steps(n=300)[:4]:
        py.reset()
        c.reset()
        py.start_focus(sensor)
        c.start_focus(sensor)
        for i, (frames, yaw, t) in enumerate(seq):
            a, b = py.step(frames, yaw, t), c.step(frames, yaw, t)
            assert abs(a.yaw_rate - b.yaw_rate) <= TOL
            assert py.state.value == c.diagnostics()["state"]
            if i == 0:
                assert c.diagnostics()["state"] == "focus" and c.diagnostics()["moving_sensor"] == sensor


@pytest.mark.parametrize("variant, sensor, match", [("avoid", 0, "never leaves SEARCH"), ("focus", 4, "0-3")])
def test_start_focus_refuses_what_python_refuses(variant, sensor, match):
    with pytest.raises(ValueError, match=match):
        step.CStepPolicy(AS_FLOWN, variant).start_focus(sensor)


def test_as_sent_is_the_apps_setpoint_in_radians():
    """``as_sent``: the yaw rate as catchme_guard.c sends it (rad/s * RAD2DEG in
    float32), then math.radians; SEARCH's turn is then the Python policy's
    radians(25) exactly, which the step's own float32 rad/s is not."""
    text = (Path(step.__file__).parent / "c" / "app" / "catchme_guard.c").read_text()
    literal = re.search(r"#define RAD2DEG ([0-9.]+)f", text).group(1)
    assert step.APP_RAD2DEG == float(np.float32(literal))
    blind = np.full((4, 8, 8), np.nan)
    own, sent = step.CStepPolicy(), step.CStepPolicy(as_sent=True)
    a, b = own.step(blind, 0.0, 0.0), sent.step(blind, 0.0, 0.0)
    py = HeuristicPolicy(HeuristicSettings.as_flown()).step(blind, 0.0, 0.0)
    assert own.diagnostics()["state"] == "search" and b.yaw_rate == py.yaw_rate == math.radians(25.0)
    assert a.yaw_rate == float(np.float32(math.radians(25.0))) != py.yaw_rate
    assert (a.vx, a.vy) == (b.vx, b.vy)
    rng = np.random.default_rng(5)
    frames = [np.where(rng.random((4, 8, 8)) < 0.8, rng.uniform(0.2, 4.0, (4, 8, 8)), np.nan) for _ in range(300)]
    own.reset(), sent.reset()
    for k, f in enumerate(frames):
        a, b = own.step(f, 0.01 * k, k / 15), sent.step(f, 0.01 * k, k / 15)
        want = math.radians(float(np.float32(a.yaw_rate) * np.float32(step.APP_RAD2DEG)))
        assert b.yaw_rate == want and abs(b.yaw_rate - a.yaw_rate) <= 1e-6 * max(abs(a.yaw_rate), 1e-3)
