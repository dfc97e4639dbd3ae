"""The MPC's safety layer (mpc/safety.py; issue 13 item 1): the braking law,
the memory, garbage in, the C twin, and the layer in the MPC's closed loop."""
from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from catchme.codegen import step
from catchme.mpc.safety import LOOKED, MAX_FRAMES, MAX_PROJECTIONS, TOLERANCE, SafetyLayer, SafetyMemory, SafetySettings, allowed_speed, body_velocity, constraints, look_ahead, safe_command, seen_free, sweep, update_memory
from catchme.policy.avoidance import BLIND, N_SEGMENTS, SEGMENT_ANGLES
from catchme.policy.frames import FRAME_PERIOD

ROOT = Path(__file__).resolve().parent.parent
S = SafetySettings()
DT = FRAME_PERIOD


def _wall_ahead(d: float, yaw_off: float = 0.0) -> np.ndarray:
    """Free distances of a flat wall at perpendicular distance d, its normal at
    body angle ``yaw_off``: d / cos(angle off the normal) on the seen segments
    facing it, nothing in range elsewhere, NaN on the blind ones."""
    off = np.angle(np.exp(1j * (SEGMENT_ANGLES - yaw_off)))
    with np.errstate(divide="ignore"):
        f = np.where(np.abs(off) < math.radians(80), d / np.cos(off), np.inf)
    f = np.where(f > S.range_cap, np.inf, f)
    return np.where(BLIND, np.nan, f)


def _filtered(cmd, free, yaw=0.0, settings=S, memory=None):
    mem = update_memory(memory or SafetyMemory.empty(settings), free, yaw, (0.0, 0.0), DT, settings)
    return safe_command(cmd, free, mem, yaw, settings)


# ------------------------------------------------------------------ braking law


@pytest.mark.parametrize("d", [0.2, 0.3, 0.5, 0.8, 1.2, 2.0])
@pytest.mark.parametrize("angle_deg", [0.0, 10.0, -15.0])
def test_speed_toward_a_wall_is_bounded_by_the_braking_law(d, angle_deg):
    free = _wall_ahead(d)
    a = math.radians(angle_deg)
    out, _ = _filtered([1.5 * math.cos(a), 1.5 * math.sin(a), 0.0], free)
    # toward every point of the wall (its seen segments) at most v_allow of that point
    seen = np.isfinite(free)
    along = out[0] * np.cos(SEGMENT_ANGLES[seen]) + out[1] * np.sin(SEGMENT_ANGLES[seen])
    assert np.all(along <= allowed_speed(free[seen], S) + TOLERANCE)
    # and so straight at it, to within the half segment between its normal and the nearest point's
    assert out[0] * math.cos(math.pi / N_SEGMENTS) <= allowed_speed(d / math.cos(math.pi / N_SEGMENTS), S) + 1e-9
    if d <= S.margin:
        assert out[0] <= 1e-9


@pytest.mark.parametrize("d,v_now,want", [
    (0.6, 0.0, None), (0.6, 0.5, None),  # slower than the law: the law
    (0.6, 0.8, "lower"), (0.6, 1.5, "zero"), (1.5, 1.5, None),  # faster: brake harder
])
def test_a_drone_faster_than_the_law_is_made_to_brake_harder(d, v_now, want):
    law = allowed_speed(d, S)
    mem = update_memory(SafetyMemory.empty(S), _wall_ahead(d), 0.0, (0, 0), DT, S)
    out, _ = safe_command([1.5, 0.0, 0.0], _wall_ahead(d), mem, 0.0, S, v_body=[v_now, 0.0])
    half = math.cos(math.pi / N_SEGMENTS)
    if want is None:
        assert out[0] == pytest.approx(min(1.5, allowed_speed(d / half, S) / half), abs=0.02)
    elif want == "lower":
        # the nearest points' bound: v_allow - k (v . n - v_allow)
        b = allowed_speed(d / half, S) - S.velocity_gain * (v_now * half - allowed_speed(d / half, S))
        assert 0.2 < out[0] <= b / half + 1e-6 < law - 0.2
    else:
        assert -0.1 < out[0] <= 1e-6  # no speed toward the wall (the projections may leave a little away)


@pytest.mark.parametrize("v", [0.25, 0.5, 1.0, 1.5])
@pytest.mark.parametrize("tau_att,drag", [(0.11, 0.2), (0.21, 0.07), (0.21, 0.2)])
def test_braking_law_covers_the_flight_model(v, tau_att, drag):
    """From speed v, one frame latency at that speed, then command 0: the
    flight model (slowest attitude lag and least drag the simulator draws)
    stops within v T + v^2 / (2 a), so v_allow(d) brakes in time."""
    from catchme.eval.sim import flight as fm

    p = replace(fm.FlightParams(), tau_att=tau_att, drag=drag)
    s = fm.initial_state(0.0, 0.0, 1.0)
    for _ in range(400):
        s = fm.step(s, p, (v, 0.0, 0.0), True)
    x0 = s.x
    for _ in range(int(round(S.latency / p.dt))):
        s = fm.step(s, p, (v, 0.0, 0.0), True)
    far = s.x
    for _ in range(300):
        s = fm.step(s, p, (0.0, 0.0, 0.0), True)
        far = max(far, s.x)
    bound = v * S.reaction_time + v * v / (2 * S.brake_accel)
    assert far - x0 <= bound
    assert allowed_speed(bound + S.margin, S) == pytest.approx(v)


@pytest.mark.parametrize("d,v", [(1.0, 1.0), (1.0, -1.0), (0.8, 1.2), (1.5, -1.5)])
def test_motion_along_a_wall_is_left_alone(d, v):
    """(Faster than 1.39 m/s toward a blind wedge its cap applies, wall or no wall.)"""
    out, active = _filtered([0.0, v, 0.0], _wall_ahead(d))
    np.testing.assert_allclose(out, [0.0, v, 0.0], atol=1e-12)
    assert not active


@pytest.mark.parametrize("cmd", [[-1.5, 0.0, 0.0], [-1.0, 0.3, 0.5], [0.0, 0.0, 0.0]])
def test_motion_away_from_a_wall_is_left_alone(cmd):
    out, active = _filtered(cmd, _wall_ahead(0.3))
    np.testing.assert_allclose(out, cmd, atol=1e-12)
    assert not active


@pytest.mark.parametrize("speed,limit_deg", [(0.0, 200.0), (0.5, 200.0), (0.75, 145.0), (1.0, 90.0), (1.4, 90.0)])
def test_yaw_rate_bound_falls_with_speed(speed, limit_deg):
    free = np.where(BLIND, np.nan, np.inf)
    out, _ = _filtered([0.0, speed, 10.0], free)
    assert out[2] == pytest.approx(math.radians(limit_deg))
    out, _ = _filtered([0.0, speed, -10.0], free)
    assert out[2] == pytest.approx(-math.radians(limit_deg))


def test_a_blind_direction_is_capped_until_seen():
    free = np.where(BLIND, np.nan, np.inf)
    a = SEGMENT_ANGLES[3]  # a blind segment's centre
    out, active = _filtered([1.5 * math.cos(a), 1.5 * math.sin(a), 0.0], free)
    assert active and out[0] * math.cos(a) + out[1] * math.sin(a) <= allowed_speed(S.blind_free, S) + 1e-9
    assert math.hypot(out[0], out[1]) < 1.4


# ------------------------------------------------------------ look where you go


def _at(seg: int, speed: float):
    a = SEGMENT_ANGLES[seg]
    return [speed * math.cos(a), speed * math.sin(a), 0.0]


def test_a_fast_command_into_a_blind_wedge_turns_to_the_nearest_seen_segment():
    free = np.where(BLIND, np.nan, np.inf)  # nothing in range where the sensors look
    out, active = _filtered(_at(4, 1.2), free)  # segment 4: the front-left wedge, 50.6 deg
    # segment 6 (73.1 deg, the left sensor's) is 22.5 deg away, segment 1 33.75: the projection on 6's ray
    assert active and not BLIND[6]
    assert math.degrees(math.atan2(out[1], out[0])) == pytest.approx(math.degrees(SEGMENT_ANGLES[6]), abs=1e-6)
    assert math.hypot(out[0], out[1]) == pytest.approx(1.2 * math.cos(2 * math.pi / N_SEGMENTS * 2), rel=1e-9)


@pytest.mark.parametrize("seg,speed", [(4, 0.45), (3, 0.5), (0, 1.5), (7, 1.2)])
def test_slow_or_seen_directions_are_not_turned(seg, speed):
    out, _ = _filtered(_at(seg, speed), np.where(BLIND, np.nan, np.inf))
    np.testing.assert_allclose(out[:2], _at(seg, speed)[:2], atol=1e-12)


def test_with_nothing_known_the_drone_slows_to_blind_speed():
    out, active = _filtered([1.5, 0.0, 0.0], np.full(N_SEGMENTS, np.nan))
    assert active and math.hypot(out[0], out[1]) == pytest.approx(S.blind_speed)
    assert out[0] > 0 and abs(out[1]) < 0.01  # (the virtual points' cyclic projections turn it a little)


def test_a_wedge_seen_a_frame_ago_is_not_turned_away_from():
    """Seen free (nothing in range) at yaw 0, then a 45 deg yaw turns that
    view into a wedge: the memory covers it, so the command keeps its way."""
    mem = update_memory(SafetyMemory.empty(S), np.where(BLIND, np.nan, np.inf), 0.0, (0, 0), DT, S)
    yaw = math.radians(45.0)
    now = np.where(BLIND, np.nan, np.inf)
    mem = update_memory(mem, now, yaw, (0, 0), DT, S)
    cmd = _at(4, 1.2)  # body 50.6 deg = world 95.6 deg, the left sensor's view a frame ago
    out, _ = safe_command(cmd, now, mem, yaw, S)
    np.testing.assert_allclose(out[:2], cmd[:2], atol=1e-12)


def test_look_ahead_is_the_nearer_of_slowing_and_turning():
    blind = np.ones(N_SEGMENTS, bool)
    blind[0] = False
    u = np.array([math.cos(math.radians(60)), math.sin(math.radians(60))]) * 1.0
    # turning onto segment 0 (5.6 deg) costs 1.0 sin 54.4 = 0.81 > slowing 0.5: slowed
    np.testing.assert_allclose(look_ahead(u, blind, S), u * S.blind_speed, atol=1e-12)
    u = np.array([math.cos(math.radians(20)), math.sin(math.radians(20))]) * 1.0
    a = SEGMENT_ANGLES[0]
    np.testing.assert_allclose(look_ahead(u, blind, S), math.cos(math.radians(20) - a) * np.array([math.cos(a), math.sin(a)]),
                               atol=1e-12)


def test_seen_free_puts_a_reading_where_its_zone_looks():
    from catchme.policy.avoidance import COLUMN_SEGMENT
    frames = np.full((4, 8, 8), np.nan)
    frames[1, 3, 0] = 0.8  # left sensor, column 0
    frames[1, 7, 0] = 0.3  # row 7: not an avoid row of the MPC's perception (rows 0-6)
    f = seen_free(frames, tuple(range(7)))
    j = COLUMN_SEGMENT[1, 0]
    assert f[j] == 0.8
    assert np.all(np.isnan(f[BLIND])) and np.all(np.isinf(np.delete(f, np.r_[np.where(BLIND)[0], j])))


# ----------------------------------------------------------------------- memory


def test_a_wall_that_yaws_out_of_view_is_remembered():
    """Wall 0.6 m ahead; the drone turns 45 deg so the wall's direction falls
    into a blind wedge: flying at it is still bounded by the remembered wall,
    not only by the blind cap."""
    mem = update_memory(SafetyMemory.empty(S), _wall_ahead(0.6), 0.0, (0.0, 0.0), DT, S)
    yaw = math.radians(45.0)
    now = np.where(BLIND, np.nan, np.inf)  # nothing in range seen now
    mem = update_memory(mem, now, yaw, (0.0, 0.0), DT, S)
    at_wall = -yaw  # world direction 0 in the new body frame
    cmd = [1.5 * math.cos(at_wall), 1.5 * math.sin(at_wall), 0.0]
    out, _ = safe_command(cmd, now, mem, yaw, S)
    toward = out[0] * math.cos(at_wall) + out[1] * math.sin(at_wall)
    half = math.cos(math.pi / N_SEGMENTS)  # the nearest remembered point is half a segment off
    assert toward * half <= allowed_speed(0.6 / half, S) + 1e-9 < allowed_speed(S.blind_free, S)
    fresh, _ = safe_command(cmd, now, update_memory(SafetyMemory.empty(S), now, yaw, (0, 0), DT, S), yaw, S)
    assert fresh[0] * math.cos(at_wall) + fresh[1] * math.sin(at_wall) > allowed_speed(0.6, S) + 0.3


def test_memory_shifts_with_the_drone_and_forgets():
    mem = update_memory(SafetyMemory.empty(S), _wall_ahead(1.0), 0.0, (0.0, 0.0), DT, S)
    mem = update_memory(mem, np.where(BLIND, np.nan, np.inf), 0.0, (0.3, 0.0), DT, S)
    seg0 = np.isfinite(mem.age) & (mem.age > 0)
    k, j = np.argwhere(seg0)[0]
    assert mem.relative()[k, 0, 0] == pytest.approx(1.0 - 0.3)  # segment 0 of the wall, 0.7 m ahead now
    for _ in range(int(S.memory_time / DT) + 1):
        mem = update_memory(mem, np.full(N_SEGMENTS, np.nan), 0.0, (0.0, 0.0), DT, S)
    assert not np.isfinite(mem.age).any()


def test_the_current_reading_outranks_the_memory():
    """A person 0.5 m ahead who walked away: this frame sees the front free,
    so the remembered points in the seen segments do not bound the command."""
    mem = update_memory(SafetyMemory.empty(S), _wall_ahead(0.5), 0.0, (0.0, 0.0), DT, S)
    clear = np.where(BLIND, np.nan, np.inf)
    mem = update_memory(mem, clear, 0.0, (0.0, 0.0), DT, S)
    out, active = safe_command([1.2, 0.0, 0.0], clear, mem, 0.0, S)
    assert not active and out[0] == pytest.approx(1.2)


def test_a_reading_on_a_segment_the_prose_calls_blind_counts():
    """The as-flown perception (11 deg segments) sees segments 2, 10, 18, 26,
    which the prose's geometry calls blind: its readings there bound the
    command (the first version dropped them and flew into a pillar)."""
    from catchme.policy.poc_histogram import segment_map
    from catchme.policy.settings import HeuristicSettings

    _, blind = segment_map(HeuristicSettings.as_flown())
    assert not blind[2] and BLIND[2]
    free = np.where(blind, np.nan, np.inf)
    free[2] = 0.5
    a = SEGMENT_ANGLES[2]
    out, active = _filtered([1.5 * math.cos(a), 1.5 * math.sin(a), 0.0], free)
    assert active and out[0] * math.cos(a) + out[1] * math.sin(a) <= allowed_speed(0.5, S) + TOLERANCE


# ---------------------------------------------------------------- garbage in


@pytest.mark.parametrize("free", [
    np.full(32, np.nan), np.full(32, np.inf), np.full(32, -np.inf), np.full(32, -1.0), np.zeros(32),
    np.full(31, 1.0), np.array([]), np.full(32, 1e300), None,
    np.where(np.arange(32) % 3 == 0, np.nan, np.where(np.arange(32) % 3 == 1, -np.inf, 0.3)),
])
@pytest.mark.parametrize("cmd", [[1.5, -1.5, 3.0], [np.nan, np.inf, -np.inf], [0.0, 0.0, 0.0]])
def test_garbage_never_gives_a_non_finite_command(free, cmd):
    layer = SafetyLayer()
    for yaw, v, el in [(0.0, (1.0, 0.0), DT), (np.nan, (np.nan, np.inf), np.nan), (1e6, (1e9, -1e9), -1.0)]:
        out = layer.filter(cmd, free, yaw, v, el)
        assert out.shape == (3,) and np.all(np.isfinite(out))
        assert math.hypot(out[0], out[1]) <= math.hypot(1.5, 1.5) + 1e-9
        assert abs(out[2]) <= S.yaw_rate_max + 1e-12


@pytest.mark.parametrize("field,value,match", [
    ("margin", -0.1, "margin: must be >= 0"), ("brake_accel", 0.0, "brake_accel: must be positive"),
    ("memory_frames", MAX_FRAMES + 1, "memory_frames: 1..16"), ("sweeps", 0, "sweeps: 1..16"),
    ("projections", 0, "projections: 1.."), ("projections", MAX_PROJECTIONS + 1, "projections: 1.."),
    ("latency", math.nan, "latency: must be finite"), ("yaw_fast_speed", 0.5, "yaw_slow_speed"),
])
def test_settings_are_checked(field, value, match):
    with pytest.raises(ValueError, match=match):
        SafetySettings(**{field: value})


def test_every_bound_holds_on_random_inputs():
    """Whatever the command, memory and readings: the output meets every
    half-plane (the final scaling), and it never goes faster than asked."""
    rng = np.random.default_rng(5)
    layer = SafetyLayer()
    for _ in range(300):
        free = np.where(rng.random(32) < 0.2, np.inf, rng.uniform(0.0, 4.5, 32))
        yaw = rng.uniform(-4, 4)
        cmd = rng.uniform(-1.5, 1.5, 3) * [1, 1, 3.5]
        v = rng.uniform(-1.5, 1.5, 2)
        out = layer.filter(cmd, free, yaw, v, DT)
        n, b = constraints(free, layer.memory, yaw, S, body_velocity(v, yaw))
        assert np.all(n @ out[:2] <= b + TOLERANCE + 1e-12)
        assert math.hypot(out[0], out[1]) <= math.hypot(cmd[0], cmd[1]) + 1e-9


# ------------------------------------------------------- the bound on the work


def test_the_memory_keeps_only_points_where_a_zone_looks():
    """A reading in a segment no zone looks into (seen_free never gives one)
    bounds this frame's command but is not remembered: a slot holds at most
    LOOKED.sum() = 16 points, the C twin's bound."""
    assert LOOKED.sum() == 16 and np.array_equal(LOOKED, ~BLIND)
    free = np.full(N_SEGMENTS, 0.6)
    mem = update_memory(SafetyMemory.empty(S), free, 0.0, (0.0, 0.0), DT, S)
    assert np.array_equal(np.isfinite(mem.age).any(axis=0), LOOKED)
    j = int(np.flatnonzero(~LOOKED)[0])
    a = SEGMENT_ANGLES[j]
    out, active = safe_command([1.5 * math.cos(a), 1.5 * math.sin(a), 0.0], free, mem, 0.0, S)
    assert active and out[0] * math.cos(a) + out[1] * math.sin(a) <= allowed_speed(0.6, S) + TOLERANCE


def _half_planes(k, seed=3):
    rng = np.random.default_rng(seed)
    ang = rng.uniform(-0.6, 0.6, k)
    return np.stack([np.cos(ang), np.sin(ang)], axis=1), rng.uniform(0.0, 0.6, k)


@pytest.mark.parametrize("cap", [1, 7, 39, 40, 41, 100, 159, 160, 1000])
def test_the_sweeps_visit_at_most_projections_half_planes(cap):
    """SafetySettings.projections caps the half-planes the sweeps visit a
    step: the result is that of cyclic projection over the first ``cap``
    entries of sweeps x the table, in order."""
    n, b = _half_planes(40)
    u0 = np.array([2.0, 0.4])
    order = [i for _ in range(S.sweeps) for i in range(len(b))][:cap]
    u = u0.copy()
    for i in order:
        e = u @ n[i] - b[i]
        if e > 0.0:
            u = u - e * n[i]
    np.testing.assert_allclose(sweep(u0, n, b, replace(S, projections=cap)), u, atol=1e-15)


def test_sweep_visits_counts_until_a_sweep_moves_nothing():
    """mpc.safety.sweep_visits (the study of how much of the cap flights use):
    a command into a wall ahead moves in the first sweep and not in the
    second, so the sweeps visit the table twice; a command away from it once."""
    from catchme.mpc.safety import sweep_visits
    free = _wall_ahead(0.5)
    mem = update_memory(SafetyMemory.empty(S), free, 0.0, (0.0, 0.0), DT, S)
    size, visits = sweep_visits([1.5, 0.0, 0.0], free, mem, 0.0, S)
    assert size == N_SEGMENTS  # 16 seen segments and 16 virtual points; the remembered ones lie in seen segments
    assert visits == 2 * size
    _, away = sweep_visits([-0.3, 0.0, 0.0], free, mem, 0.0, S)
    assert away == size


def test_a_cut_sweep_changes_the_command_and_every_bound_still_holds():
    """With the sweeps cut short (projections 1) the command differs from the
    uncut one on some random steps (the cap acts), and the final scaling
    still meets every half-plane of constraints on every step: what the cap
    leaves unprojected is slowed along its direction, never let through."""
    rng = np.random.default_rng(8)
    cut, full = SafetyLayer(replace(S, projections=1)), SafetyLayer(replace(S, projections=MAX_PROJECTIONS))
    differ = 0
    for _ in range(300):
        free = np.where(rng.random(32) < 0.2, np.inf, rng.uniform(0.0, 2.0, 32))
        free[rng.random(32) < 0.3] = np.nan
        yaw = rng.uniform(-4, 4)
        cmd = rng.uniform(-2.0, 2.0, 3) * [1, 1, 3.5]
        v = rng.uniform(-1.5, 1.5, 2)
        out, ref = cut.filter(cmd, free, yaw, v, DT), full.filter(cmd, free, yaw, v, DT)
        n, b = constraints(free, cut.memory, yaw, cut.settings, body_velocity(v, yaw))
        assert np.all(n @ out[:2] <= b + TOLERANCE + 1e-12)
        assert math.hypot(out[0], out[1]) <= math.hypot(cmd[0], cmd[1]) + 1e-9
        differ += not np.allclose(out, ref, atol=1e-6)
    assert differ > 10


# ------------------------------------------------------------------ the C twin


class _Cfg(ctypes.Structure):
    _fields_ = [("enabled", ctypes.c_int32), ("memory_frames", ctypes.c_int32), ("sweeps", ctypes.c_int32),
                ("projections", ctypes.c_int32),
                *[(k, ctypes.c_float) for k in ("margin", "reaction_time", "brake_accel", "range_cap",
                                                 "blind_free", "blind_speed", "memory_time", "velocity_gain", "yaw_slow_speed",
                                                 "yaw_fast_speed", "yaw_rate_max", "yaw_rate_fast")],
                ("seg_angle", ctypes.c_float * N_SEGMENTS)]


class _Mem(ctypes.Structure):
    _fields_ = [("x", (ctypes.c_float * N_SEGMENTS) * MAX_FRAMES), ("y", (ctypes.c_float * N_SEGMENTS) * MAX_FRAMES),
                ("sx", ctypes.c_float * MAX_FRAMES), ("sy", ctypes.c_float * MAX_FRAMES),
                ("age", ctypes.c_float * MAX_FRAMES), ("seen", ctypes.c_uint32 * MAX_FRAMES)]


F32 = ctypes.POINTER(ctypes.c_float)
CFLAGS = ["-O2", "-std=gnu11", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wmissing-prototypes",
          "-Wmissing-declarations", "-fno-math-errno"]


@pytest.fixture(scope="module")
def clib(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("no gcc")
    src = ROOT / "codegen" / "c" / "step" / "catchme_safety.c"
    so = tmp_path_factory.mktemp("safety") / "libsafety.so"
    # the segment count and the looked-into segments come from Python, as the step's generated header has them
    looked = [re.sub(r"#define (\w+) (\S+).*", r"-D\1=\2", line) for line in step.looked_defines()]
    subprocess.run(["gcc", *CFLAGS, f"-DCATCHME_SAFETY_SEGMENTS={N_SEGMENTS}", *looked, "-shared", "-fPIC", str(src),
                    "-o", str(so), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    lib.catchme_safety_update.argtypes = [ctypes.POINTER(_Cfg), ctypes.POINTER(_Mem), F32] + [ctypes.c_float] * 4
    lib.catchme_safety_command.argtypes = [ctypes.POINTER(_Cfg), ctypes.POINTER(_Mem), F32, ctypes.c_float,
                                           F32, F32, F32]
    return lib


def _cfg(settings: SafetySettings) -> _Cfg:
    c = settings.c_constants()
    cfg = _Cfg()
    for k, v in c.items():
        if isinstance(v, list):
            getattr(cfg, k)[:] = v
        else:
            setattr(cfg, k, v)
    return cfg


def _f32(a) -> ctypes.Array:
    return (ctypes.c_float * len(a))(*np.asarray(a, np.float32).tolist())


def _run_both(lib, steps, settings=S):
    """Feed (free, yaw, v_world, elapsed, cmd) steps to the Python layer and the
    C twin; the largest difference of their commands and memories."""
    layer, cfg, mem = SafetyLayer(settings), _cfg(settings), _Mem()
    lib.catchme_safety_reset(ctypes.byref(mem))
    worst = 0.0
    for free, yaw, v, el, cmd in steps:
        # the C takes float32: give the Python the same rounded inputs
        free32 = np.asarray(free, np.float32).astype(float)
        yaw32, el32 = float(np.float32(yaw)), float(np.float32(el))
        v32 = np.asarray(v, np.float32).astype(float)
        cmd32 = np.asarray(cmd, np.float32).astype(float)
        py = layer.filter(cmd32, free32, yaw32, v32, el32)
        shift = (v32 * el32).astype(np.float32)
        lib.catchme_safety_update(ctypes.byref(cfg), ctypes.byref(mem), _f32(free32), yaw32,
                                  float(shift[0]), float(shift[1]), el32)
        out = (ctypes.c_float * 3)()
        vb = body_velocity(v32, yaw32)
        lib.catchme_safety_command(ctypes.byref(cfg), ctypes.byref(mem), _f32(free32), yaw32, _f32(vb), _f32(cmd32),
                                   out)
        worst = max(worst, float(np.max(np.abs(np.array(out[:]) - py))))
        k = settings.memory_frames
        seen = (np.array(mem.seen, np.uint64)[:k, None] >> np.arange(32, dtype=np.uint64)) & 1
        live = np.isfinite(np.array(mem.age)[:k])[:, None] & (seen == 1)  # a point's age is its slot's
        assert np.array_equal(live, np.isfinite(layer.memory.age))
        c_age = np.broadcast_to(np.array(mem.age)[:k, None], live.shape)
        worst = max(worst, float(np.max(np.abs(c_age[live] - layer.memory.age[live]), initial=0.0)))
        rel = layer.memory.relative()
        for i, (name, sh) in enumerate((("x", "sx"), ("y", "sy"))):
            c_rel = np.array(getattr(mem, name))[:k] - np.array(getattr(mem, sh))[:k, None]
            worst = max(worst, float(np.max(np.abs(c_rel[live] - rel[..., i][live]), initial=0.0)))
    return worst


@pytest.mark.slow
def test_c_twin_equals_the_python_on_random_inputs(clib):
    rng = np.random.default_rng(11)
    steps, yaw = [], 0.0
    for _ in range(400):
        free = rng.uniform(0.0, 4.5, 32)
        free[rng.random(32) < 0.15] = np.inf
        free[rng.random(32) < 0.05] = np.nan
        yaw += rng.uniform(-0.25, 0.25)
        steps.append((free, yaw, rng.uniform(-1.5, 1.5, 2), DT * rng.uniform(0.8, 1.2),
                      rng.uniform(-1.5, 1.5, 3) * [1, 1, 3.5]))
    assert _run_both(clib, steps) < 1e-5


@pytest.mark.slow
def test_c_twin_equals_the_python_on_recorded_inputs(clib):
    """The layer's inputs as the MPC fed them in a closed loop (a pillars-room
    chase, 4 s at 15 Hz: 60 frames), replayed through both."""
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness import simhook
    from catchme.eval.sim import run_episode
    from catchme.mpc import MpcPolicy

    cell = next(c for c in PROTOCOLS["walls"].make_cells("mpc") if c.cell == "pillars-lead")
    sc = simhook.scenario_for(replace(cell, params={**cell.params, "duration": 4.0}))
    pol, steps, seen = MpcPolicy(), [], []
    remember, command = pol.safety.remember, pol.safety.command

    def recording_remember(free, yaw, v_world, elapsed):  # the policy remembers before its solve
        seen.append((np.array(free, float), float(yaw), np.array(v_world, float), float(elapsed)))
        return remember(free, yaw, v_world, elapsed)

    def recording_command(cmd, free, yaw, v_world):  # ... and asks for the command after it
        steps.append((*seen[-1], np.array(cmd, float)))
        return command(cmd, free, yaw, v_world)

    pol.safety.remember, pol.safety.command = recording_remember, recording_command
    run_episode(sc, pol, seed=7, log_frames=False)
    assert len(steps) > 50 and any(np.isfinite(f).sum() > 8 for f, *_ in steps)
    assert _run_both(clib, steps) < 1e-5


def test_c_twin_respects_the_projections_cap(clib):
    """The C twin with the sweeps capped at 5 half-planes equals the Python
    with the same cap, and on these steps the cap acts (the Python without
    it differs), so a C that ignored the cap would fail here."""
    rng = np.random.default_rng(12)
    steps, yaw = [], 0.0
    for _ in range(80):
        free = rng.uniform(0.0, 2.0, 32)
        free[rng.random(32) < 0.15] = np.inf
        free[BLIND] = np.nan
        yaw += rng.uniform(-0.4, 0.4)
        steps.append((free, yaw, rng.uniform(-1.5, 1.5, 2), DT, rng.uniform(-2.0, 2.0, 3) * [1, 1, 3.5]))
    capped = replace(S, projections=5)
    assert _run_both(clib, steps, capped) < 1e-5
    a, b = SafetyLayer(capped), SafetyLayer(S)
    assert any(not np.allclose(a.filter(c, f, y, v, e), b.filter(c, f, y, v, e), atol=1e-4)
               for f, y, v, e, c in steps)


def test_c_twin_tolerance_is_the_python_one():
    h = (ROOT / "codegen" / "c" / "step" / "catchme_safety.h").read_text()
    tol = re.search(r"#define CATCHME_SAFETY_TOLERANCE ([0-9.e+-]+)f", h)
    assert tol and float(tol.group(1)) == TOLERANCE
    assert f"#define CATCHME_SAFETY_MAX_FRAMES {MAX_FRAMES}" in h


def test_c_twin_garbage_and_disabled(clib):
    g = [np.nan, np.inf, -np.inf, -3.0, 0.0, 1e30]
    steps = [(np.resize(np.roll(g, k), 32), yaw, v, e, [np.nan, 1.0, -np.inf])
             for k, (yaw, v, e) in enumerate([(0.0, (0.5, 0.2), DT), (np.nan, (np.nan, 1e9), np.nan),
                                              (3.0, (np.inf, 0.0), -1.0), (-3.0, (0.0, 0.0), 0.0)])]
    assert _run_both(clib, steps) < 1e-5
    assert _run_both(clib, steps, replace(S, enabled=False)) < 1e-5
    # a yaw far from [-pi, pi) (float32 resolves it to 1e-3 rad there): finite, bounded
    cfg, mem, out = _cfg(S), _Mem(), (ctypes.c_float * 3)()
    clib.catchme_safety_reset(ctypes.byref(mem))
    for yaw in (1e4, -1e7, 3e38):
        clib.catchme_safety_update(ctypes.byref(cfg), ctypes.byref(mem), _f32(np.full(32, 0.3)), yaw, 0.0, 0.0, DT)
        clib.catchme_safety_command(ctypes.byref(cfg), ctypes.byref(mem), _f32(np.full(32, 0.3)), yaw,
                                    _f32([1.0, 0.0]), _f32([1.5, 1.5, 9.0]), out)
        assert np.all(np.isfinite(out[:])) and abs(out[2]) <= S.yaw_rate_max + 1e-6


# -------------------------------------------------------------- the rooms


@pytest.mark.parametrize("room", ["l-room", "pillars", "dead-end", "doorway"])
def test_walls_rooms_leading_chaser_is_the_calibrated_chaser(room):
    """The leading chaser's reaction, lunge and standoff are written out in the
    rooms (calibration.apply covers the shipped ``chase`` only): they must be
    the calibrated chaser's."""
    from catchme.eval.sim.calibration import values
    from catchme.eval.sim import load

    cal = values()
    lead = [p for p in load(room).people if p.behaviour.endswith("LeadChaser")]
    assert len(lead) == 1
    assert lead[0].params.reaction == cal["chaser_reaction"]
    assert lead[0].options["commit_distance"] == cal["chaser_commit_distance"]
    assert lead[0].options["standoff"] == cal["chaser_standoff"]
    data = tomllib.loads((ROOT / "eval" / "scenarios" / f"{room}.toml").read_text())
    assert [p["behaviour"] for p in data["people"]] == ["chase", "catchme.eval.sim.lead:LeadChaser", "approach"]


# ------------------------------------------------------------ in the MPC's loop


class _AtTheWall:
    """A solver whose plan is always full speed straight ahead (the direction
    the drone starts facing a wall in), whatever the weights would say."""

    def __init__(self, speed=1.5):
        self.speed = speed

    def solve(self, params):
        from catchme.mpc.solver import SolveResult

        z = np.zeros(32)
        z[0] = self.speed
        return SolveResult(z, np.zeros(98), "solved", True, 1, 0.0)


def _corridor(duration=4.0):
    from catchme.eval.sim.scenario import parse

    return parse({"name": "wall-ahead", "duration": duration,
                  "room": {"rectangle": [0.0, 0.0, 6.0, 3.0]},
                  "drone": {"start": [1.0, 1.5], "yaw_deg": 0.0, "height": 1.0}})


@pytest.mark.parametrize("variant", ["full", "avoid"])
@pytest.mark.parametrize("safe", [True, False])
def test_no_plan_drives_the_mpc_into_a_wall_it_sees(variant, safe):
    """The QP's answer (here: full speed at the wall 5 m ahead, every frame;
    with ``w_poc`` 1e4 for good measure) is filtered: with the layer the drone
    stops short of the wall, without it it hits the wall."""
    from catchme.eval.sim import run_episode
    from catchme.mpc import MpcPolicy
    from catchme.mpc.settings import MpcSettings

    s = MpcSettings().replace(cost={"w_poc": 1e4}, safety={"enabled": safe})
    pol = MpcPolicy(s, variant=variant, solver=_AtTheWall())
    tr = run_episode(_corridor(6.0), pol, seed=3, log_frames=False)
    if safe:
        assert tr.outcome == "survived"
        assert tr.pose[:, 0].max() < 6.0 - 0.07 - 0.05  # short of the wall, not grazing it
        assert any(d["safety_active"] for d in tr.diagnostics)
    else:
        assert tr.outcome == "crash_wall"


def test_the_fallback_is_filtered_too():
    """A raising solver: every step falls back to the heuristic's velocity,
    and the layer still bounds it (diagnostics report it)."""
    from catchme.mpc import MpcPolicy

    class Raises:
        def solve(self, params):
            raise RuntimeError("no")

    pol = MpcPolicy(variant="avoid", solver=Raises())
    frames = np.full((4, 8, 8), np.nan)
    frames[2] = 0.25  # something 0.25 m behind: the heuristic escapes forward ...
    frames[0] = 0.3  # ... into a wall 0.3 m ahead
    for k in range(5):
        cmd = pol.step(frames, 0.0, k * DT)
    d = pol.diagnostics()
    assert d["fallback"]
    assert cmd.vx <= allowed_speed(0.3, S) + TOLERANCE


@pytest.mark.slow
def test_the_mpc_without_the_layer_hits_a_wall_in_a_room_and_with_it_does_not():
    """A seed of the walls protocol (pillars-chase, the harness's run 3: the
    first of its seeds where the MPC without the layer flies into a wall
    within 4 s, at 3.07 s) where the MPC with it does not."""
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness import simhook
    from catchme.eval.sim import run_episode
    from catchme.mpc import MpcPolicy
    from catchme.mpc.settings import MpcSettings

    cell = next(c for c in PROTOCOLS["walls"].make_cells("mpc") if c.cell == "pillars-chase")
    cell = replace(cell, params={**cell.params, "duration": 4.0})
    sc = simhook.scenario_for(cell)
    seed = 5113513437702790844
    off = run_episode(sc, MpcPolicy(MpcSettings().replace(safety={"enabled": False})), seed, log_frames=False)
    on = run_episode(sc, MpcPolicy(), seed, log_frames=False)
    assert off.outcome == "crash_wall"
    assert on.outcome != "crash_wall"


@pytest.mark.parametrize("cls,variant", [("FullWithoutLayer", "full"), ("AvoidWithoutLayer", "avoid")])
def test_the_paired_baselines_are_the_mpc_without_the_layer(cls, variant):
    from catchme.mpc import variants
    from catchme.eval.harness.policies import as_entry
    from catchme.mpc import MpcPolicy

    pol = as_entry(getattr(variants, cls)).build(None)  # as --policy LABEL=catchme.mpc.variants:Class builds it
    assert isinstance(pol, MpcPolicy) and pol.variant == variant and not pol.settings.safety.enabled


@pytest.mark.slow
@pytest.mark.parametrize("cell_id,seed", [
    ("pillars-lead", 986370862878364986),  # walls run 18 at 8e51845: into a pillar hidden in a wedge at 2.15 s
    ("pillars-walk", 5802569851558725926),  # walls run 17: at 2.69 s
])
def test_pillars_the_layer_once_flew_into_are_avoided(cell_id, seed):
    """Two walls-protocol runs whose MPC, with the layer on the perception's
    segments (up to 8 deg off their zones) and without look_ahead, flew at
    1.1 m/s into a pillar no sensor had seen (docs/mpc.md section 11)."""
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness import simhook
    from catchme.eval.sim import run_episode
    from catchme.mpc import MpcPolicy

    cell = next(c for c in PROTOCOLS["walls"].make_cells("mpc") if c.cell == cell_id)
    cell = replace(cell, params={**cell.params, "duration": 5.0})
    tr = run_episode(simhook.scenario_for(cell), MpcPolicy(), seed, log_frames=False)
    assert tr.outcome != "crash_wall"


# --- acting_rules: which rule acts ------------------------------------------------------

def _rules_case(free, cmd, v_body=None, memory=None):
    from catchme.mpc import safety as sf
    st = sf.SafetySettings()
    mem = memory if memory is not None else sf.update_memory(sf.SafetyMemory.empty(st), free, 0.0, (0, 0), 1 / 15, st)
    return sf.acting_rules(cmd, free, mem, 0.0, st, v_body)


def _free_all(d):
    f = np.full(32, float(d))
    return f


def test_acting_rules_none_when_command_is_safe():
    r = _rules_case(_free_all(4.0), (0.3, 0.0, 0.5))
    assert not any(r.values())


def test_acting_rules_frame_point():
    f = _free_all(4.0)
    f[0] = 0.5  # a wall 0.5 m ahead: allowed speed toward it ~0.5 m/s
    r = _rules_case(f, (1.2, 0.0, 0.0))
    assert r["frame"] and not r["memory"] and not r["blind_point"] and not r["yaw"]


def test_acting_rules_braking_term_only():
    from catchme.mpc import safety as sf
    f = _free_all(4.0)
    f[0] = 1.0
    b = float(sf.allowed_speed(1.0, sf.SafetySettings()))
    # a command just under the law's bound, the drone already much faster toward the wall
    r = _rules_case(f, (b - 0.01, 0.0, 0.0), v_body=(b + 0.5, 0.0))
    assert r["braking"] and not r["frame"]
    assert not _rules_case(f, (b - 0.01, 0.0, 0.0))["braking"]


def test_acting_rules_blind_point_and_look_ahead():
    f = _free_all(4.0)
    f[4] = np.nan  # segment 4 (45-56 deg) blind, nothing remembered there
    from catchme.mpc import safety as sf
    from catchme.policy.avoidance import SEGMENT_ANGLES
    st = sf.SafetySettings()
    mem = sf.SafetyMemory.empty(st)  # empty memory: the blind segment is uncovered
    a = SEGMENT_ANGLES[4]
    r = sf.acting_rules((1.45 * np.cos(a), 1.45 * np.sin(a), 0.0), f, mem, 0.0, st)
    assert r["blind_point"] and r["look_ahead"]
    r = sf.acting_rules((0.4 * np.cos(a), 0.4 * np.sin(a), 0.0), f, mem, 0.0, st)
    assert not r["look_ahead"] and not r["blind_point"]


def test_acting_rules_memory_point():
    from catchme.mpc import safety as sf
    st = sf.SafetySettings()
    f = _free_all(4.0)
    f[0] = 0.5
    mem = sf.update_memory(sf.SafetyMemory.empty(st), f, 0.0, (0, 0), 1 / 15, st)
    now = _free_all(4.0)
    now[0] = np.nan  # the wall ahead is remembered, not seen now
    r = sf.acting_rules((1.2, 0.0, 0.0), now, mem, 0.0, st)
    assert r["memory"] and not r["frame"] and not r["blind_point"]


def test_acting_rules_yaw_at_speed():
    r = _rules_case(_free_all(4.0), (1.2, 0.0, 3.0))
    assert r["yaw"] and not r["frame"]


def test_acting_rules_match_the_layer_changing():
    """On random cases, some rule acts whenever safe_command changes the
    command by more than the tolerance, and none when it leaves it alone."""
    from catchme.mpc import safety as sf
    st = sf.SafetySettings()
    rng = np.random.default_rng(3)
    for _ in range(200):
        f = rng.uniform(0.2, 4.0, 32)
        f[rng.random(32) < 0.2] = np.nan
        mem = sf.update_memory(sf.SafetyMemory.empty(st), rng.uniform(0.2, 4.0, 32), 0.0, (0, 0), 1 / 15, st)
        cmd = np.array([*rng.uniform(-1.5, 1.5, 2), rng.uniform(-3.5, 3.5)])
        v = rng.uniform(-1.5, 1.5, 2)
        out, _ = sf.safe_command(cmd, f, mem, 0.0, st, v)
        r = sf.acting_rules(cmd, f, mem, 0.0, st, v)
        if np.max(np.abs(out - cmd)) > 2e-3:
            assert any(r.values())
        if np.max(np.abs(out - cmd)) < 1e-9:
            assert not any(r.values())


# --- qp_bounds: the layer's rules as rows of the QP -----------------------------------------

def _qp_case(rng):
    from catchme.mpc import safety as sf
    st = sf.SafetySettings()
    mem = sf.SafetyMemory.empty(st)
    for k in range(4):  # a few remembered frames at other yaws and shifts
        f = rng.uniform(0.4, 3.0, 32)
        f[rng.random(32) < 0.3] = np.nan
        mem = sf.update_memory(mem, f, rng.uniform(-1, 1), rng.uniform(-0.05, 0.05, 2), 1 / 15, st)
    free = rng.uniform(0.4, 3.0, 32)
    free[rng.random(32) < 0.4] = np.nan
    return st, mem, free, rng.uniform(-1, 1), rng.uniform(-1.2, 1.2, 2)


def _in_rows(c, n_rows=None):
    """Random commands inside the rows n_j . u <= c_j."""
    from catchme.policy.avoidance import SEGMENT_ANGLES
    n = np.stack([np.cos(SEGMENT_ANGLES), np.sin(SEGMENT_ANGLES)], axis=1)
    u = np.random.default_rng(9).uniform(-2.2, 2.2, (4000, 2))
    a = u @ n.T
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.min(np.where(a > 0, c / a, np.inf), axis=1)
    u = u * np.minimum(scale, 1.0)[:, None]  # onto the rows' polygon (its boundary, mostly) or inside
    return u[np.all(u @ n.T <= c + 1e-12, axis=1) & (np.hypot(u[:, 0], u[:, 1]) > 0.05)]


@pytest.mark.parametrize("seed", range(6))
def test_qp_bounds_imply_every_half_plane_of_the_layer(seed):
    """A command inside the QP's rows satisfies every bound of the layer
    (constraints, braking term included): the layer's projection leaves it alone."""
    from catchme.mpc import safety as sf
    st, mem, free, yaw, v = _qp_case(np.random.default_rng(seed))
    c, _ = sf.qp_bounds(free, mem, yaw, st, v, tighten=0.0)
    n, b = sf.constraints(free, mem, yaw, st, v)
    u = _in_rows(c)
    assert len(u) > 20
    assert np.all(u @ n.T <= b + 1e-9)


def test_qp_bounds_without_memory_are_the_frame_bounds():
    from catchme.mpc import safety as sf
    st = sf.SafetySettings()
    free = np.full(32, 2.0)
    free[0] = 0.6
    c, _ = sf.qp_bounds(free, sf.SafetyMemory.empty(st), 0.0, st, None, tighten=0.01, cap=3.0)
    b = sf.allowed_speed(free, st)
    assert np.allclose(c, np.clip(b - 0.01, 0, 3.0))
    assert c[0] < c[1]


def test_qp_bounds_disabled_and_yaw_limit():
    from catchme.mpc import safety as sf
    st = sf.SafetySettings()
    mem, free = sf.SafetyMemory.empty(st), np.full(32, 0.3)
    c, y = sf.qp_bounds(free, mem, 0.0, sf.SafetySettings(enabled=False), None, cap=3.0)
    assert np.all(c == 3.0) and y == st.yaw_rate_max
    for speed, want in ((0.2, st.yaw_rate_max), (0.75, 0.5 * (st.yaw_rate_max + st.yaw_rate_fast)),
                        (1.4, st.yaw_rate_fast), (math.nan, st.yaw_rate_max)):
        assert sf.qp_bounds(free, mem, 0.0, st, None, speed=speed)[1] == pytest.approx(want)


def test_wedge_cuts_keep_the_ray_and_slow_the_wedge():
    """A fast command near an uncovered blind run: the cut row keeps the seen
    ray beside the run free and holds the run to blind_speed (look_ahead
    then leaves a command inside the rows alone)."""
    from catchme.mpc import safety as sf
    from catchme.policy.avoidance import SEGMENT_ANGLES
    st = sf.SafetySettings()
    free = np.full(32, 4.0)
    free[2:6] = np.nan  # a blind run 22.5-67.5 deg, nothing remembered
    mem = sf.SafetyMemory.empty(st)
    a = SEGMENT_ANGLES[1]  # want along the seen segment just below the run
    want = 1.2 * np.array([math.cos(a), math.sin(a)])
    c, _ = sf.qp_bounds(free, mem, 0.0, st, None, want=want, tighten=0.0)
    assert sf.wedge_cuts(1, want, ~np.isfinite(free), 3) == [9]  # ray 1 turned a quarter turn toward the run
    assert c[9] == pytest.approx(st.blind_speed * math.sin(math.pi / 32))
    u = _in_rows(c)
    _, _, blind = sf.constraints(free, mem, 0.0, st, None, with_blind=True)
    assert len(u) > 20
    for x in u:
        assert np.allclose(sf.look_ahead(x, blind, st), x)
    assert np.all(np.cos(SEGMENT_ANGLES[1]) * 1.2 * np.array([1.0]) <= c[1])  # the ray itself is free at 1.2 m/s
    # slow, or far from the run: no cut
    c0, _ = sf.qp_bounds(free, mem, 0.0, st, None, want=0.3 * want / 1.2, tighten=0.0)
    assert c0[9] > 1.0
    b = SEGMENT_ANGLES[16]
    assert sf.wedge_cuts(16, 1.2 * np.array([math.cos(b), math.sin(b)]), ~np.isfinite(free), 3) == []


def test_wedge_cuts_inside_the_run_take_look_aheads_side():
    from catchme.mpc import safety as sf
    from catchme.policy.avoidance import SEGMENT_ANGLES
    blind = np.zeros(32, bool)
    blind[2:6] = True
    for j, ray, side in ((2, 1, -1), (5, 6, 1)):  # nearer edge's ray
        a = SEGMENT_ANGLES[j]
        cuts = sf.wedge_cuts(j, np.array([math.cos(a), math.sin(a)]), blind, 3)
        assert cuts == [(ray - side * 8) % 32]
