"""A safety layer on the final command: never drive into a static obstacle seen.

Whatever the MPC's cost weights (or its fallback) ask for, the velocity
command toward every obstacle point the drone has seen is bounded by a
braking law, so that a drone reacting one frame latency late and braking
with the measured response still stops ``margin`` short of it:

    u . n_i <= v_allow(d_i - margin),   v_allow(s) = a (sqrt(T^2 + 2 s / a) - T)

(the speed whose reaction distance ``v T + v^2 / (2 a)`` is ``s``), for each
point at distance ``d_i`` in direction ``n_i``; ``T = latency + tau_brake``.
A drone already faster toward a point than that (its open-loop velocity
estimate ``v``) is made to brake harder: the bound becomes
``v_allow - k max(0, v . n_i - v_allow)``, at least 0. Without this term a
command that follows the law lags the drone's velocity by ``tau_brake`` and
the approach is underdamped (it overshoots into the margin: seen in the
pillars room).
The points are this frame's per-segment free distances, a short memory of
the last frames' (re-expressed in the current body frame with the measured
yaw and shifted by the open-loop velocity estimate, so a wall that left the
field of view while yawing still counts), and, for a blind segment nothing
in the memory covers, a virtual point at ``blind_free``. The points are where
the zones truly look (:func:`seen_free`: two columns per 11.25 deg segment,
the 45 deg wedges between the sensors blind), whatever geometry the policy's
perception reads. The command is moved into the
intersection of these half-planes by cyclic projection (motion along a wall
is left alone; at most ``projections`` half-planes visited a step, a bound on
the work); faster than ``blind_speed`` toward a blind segment it is
turned to the nearest seen or remembered one, or slowed (:func:`look_ahead`:
a pillar that fits inside a wedge is seen only at the wedge's edge, too late
at speed); then it is scaled toward zero until every bound holds: zero is
always allowed, so the result satisfies every bound whatever came in. At
speed the yaw rate is bounded, so consecutive frames overlap and the sensors
keep looking where the drone goes. docs/mpc.md, section "Safety layer".

Pure functions (:func:`update_memory`, :func:`safe_command`) on plain
arrays, mirrored in float32 C by ``codegen/c/step/catchme_safety.c``;
:class:`SafetyLayer` keeps the memory for :class:`catchme.mpc.policy.MpcPolicy`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from catchme.policy import avoidance as av
from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES, SEGMENT_WIDTH

#: Ring slots the C twin has room for (CATCHME_SAFETY_MAX_FRAMES).
MAX_FRAMES = 16
#: The segments a zone looks into (``catchme.policy.avoidance.COLUMN_SEGMENT``;
#: :func:`seen_free` is NaN elsewhere): the memory keeps only their points, so
#: a slot holds at most ``LOOKED.sum()`` (16) and the C twin's work is bounded
#: by that (docs/codegen.md, "A bound, not a sample").
LOOKED = ~av.BLIND
#: The most half-planes the sweeps may visit a step (SafetySettings.projections):
#: 16 sweeps of the largest table (CATCHME_SAFETY_MAX_PROJECTIONS).
MAX_PROJECTIONS = 16 * (N_SEGMENTS + MAX_FRAMES * int(LOOKED.sum()))
#: m/s by which a bound may be exceeded after the projection (float32 rounding;
#: without it a command left on a zero bound by the projection scaled to zero).
TOLERANCE = 1e-4


@dataclass(frozen=True)
class SafetySettings:
    """Physical parameters of the safety layer (SI units, rad).

    Attributes
    ----------
    enabled : bool
        False passes the command through (for paired measurements only).
    margin : float
        0.25 m kept between the drone's centre and an obstacle point: the
        drone's 0.07 m radius, the ToF's range noise and the drift of the
        memory's open-loop shift.
    latency : float
        0.10 s, the longest frame latency (capture to command) the simulator
        draws (0.07-0.10 s around the fitted 0.085 s): the drone flies on at
        its speed for this long before a new command acts.
    tau_brake : float
        0.28 s, the linear part of the braking response: with command 0 from
        speed v the flight model (eval/sim/flight.py, slowest attitude lag
        0.21 s, least drag 0.07 1/s) stops within ``v tau_brake + v^2 / (2
        brake_accel)``; measured 0.07, 0.14, 0.30, 0.56, 0.89 m from 0.25,
        0.5, 1, 1.5, 2 m/s (``tests/test_mpc_safety.py`` checks the bound
        against the flight model). It equals the MPC's ``tau_v``.
    brake_accel : float
        3.0 m/s^2, the quadratic part of that bound (the tilt limit gives
        g tan 20 deg = 3.57 m/s^2 at most, less drag and the attitude lag).
    range_cap : float
        4.0 m: a segment that sees nothing in range counts as free to here
        (it is remembered as seen, so the memory covers it).
    blind_free : float
        1.1 m, the distance of the virtual point of a blind segment nothing
        in the memory covers: blind means unknown, so the speed toward it is
        at most v_allow(1.1 m) = 1.39 m/s until it has been seen (1.5 m/s
        along a sensor's axis, 28 deg from the nearest blind segment, passes).
    blind_speed : float
        0.5 m/s, the fastest command toward a blind segment (no reading
        now, nothing remembered); a faster one is turned onto the nearest
        seen or remembered segment's centre ray or slowed to this, whichever
        changes it less (:func:`look_ahead`). From 0.5 m/s the flight model
        stops within 0.14 m, and a 0.4 m pillar centred in a wedge (the
        walls protocol's) enters a sensor's view about 0.3 m away (its
        geometry: radius / sin 22.5 deg to the centre).
    memory_time : float
        0.75 s: points older than this are forgotten (the memory is not
        corrected for the open-loop estimate's drift).
    memory_frames : int
        12 frames of 32 points kept (a ring: the oldest frame is replaced;
        at most ``MAX_FRAMES``); with ``memory_time`` 0.75 s at 15 Hz, 11
        frames are in use (0.75 s lies between frame ages 11/15 and 12/15
        s, away from float32 ties with the C twin).
    sweeps : int
        4 passes of cyclic projection before the final scaling.
    projections : int
        448: the sweeps visit at most this many half-planes a step in all
        (each visit costs the same whether it moves the command or not), then
        stop: the C twin's work is bounded by it (docs/codegen.md, "A bound,
        not a sample"; 448 is two sweeps of the largest table, 32 points of
        this frame's or virtual and 12 x 16 remembered ones in reach). The final
        scaling still visits every half-plane, so every bound holds whatever
        the cap leaves unprojected: a command the sweeps did not finish is
        slowed along its direction rather than slid along a wall.
    velocity_gain : float
        3.0, k of the braking term: in the law's linear part (v_allow ~ s/T)
        a command ``(1 + k) s / T - k v`` closes the loop with time constant
        ``tau_brake / (1 + k)``; critical damping needs
        ``k >= 4 tau_brake / T - 1 = 1.9``.
    yaw_slow_speed, yaw_fast_speed : float
        0.5 and 1.0 m/s: between them the yaw-rate bound falls linearly from
        ``yaw_rate_max`` to ``yaw_rate_fast`` (speed of the safe command).
    yaw_rate_max : float
        200 deg/s, the MPC's own yaw-rate bound.
    yaw_rate_fast : float
        90 deg/s: at 15 Hz 6 deg a frame, about one zone, so consecutive
        frames overlap while the drone is fast (the MPC's 200 deg/s turn
        13 deg, more than a segment, a frame).
    """

    enabled: bool = True
    margin: float = 0.25
    latency: float = 0.10
    tau_brake: float = 0.28
    brake_accel: float = 3.0
    range_cap: float = 4.0
    blind_free: float = 1.1
    blind_speed: float = 0.5
    memory_time: float = 0.75
    memory_frames: int = 12
    sweeps: int = 4
    projections: int = 448
    velocity_gain: float = 3.0
    yaw_slow_speed: float = 0.5
    yaw_fast_speed: float = 1.0
    yaw_rate_max: float = math.radians(200.0)
    yaw_rate_fast: float = math.radians(90.0)

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"SafetySettings.{f.name}: must be finite, got {v}")
        for name in ("latency", "margin", "velocity_gain", "blind_speed"):
            if getattr(self, name) < 0:
                raise ValueError(f"SafetySettings.{name}: must be >= 0, got {getattr(self, name)}")
        for name in ("tau_brake", "brake_accel", "range_cap", "blind_free", "memory_time",
                     "yaw_rate_max", "yaw_rate_fast"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SafetySettings.{name}: must be positive, got {getattr(self, name)}")
        if not 1 <= self.memory_frames <= MAX_FRAMES:
            raise ValueError(f"SafetySettings.memory_frames: 1..{MAX_FRAMES}, got {self.memory_frames}")
        if not 1 <= self.sweeps <= 16:
            raise ValueError(f"SafetySettings.sweeps: 1..16, got {self.sweeps}")
        if not 1 <= self.projections <= MAX_PROJECTIONS:
            raise ValueError(f"SafetySettings.projections: 1..{MAX_PROJECTIONS}, got {self.projections}")
        if not 0 <= self.yaw_slow_speed < self.yaw_fast_speed:
            raise ValueError("SafetySettings.yaw_slow_speed: must be >= 0 and below yaw_fast_speed")

    @property
    def reaction_time(self) -> float:
        """T = latency + tau_brake (s)."""
        return self.latency + self.tau_brake

    def c_constants(self) -> dict:
        """The C twin's ``catchme_safety_config_t`` fields, in its order
        (codegen/c/step/catchme_safety.h): what a generator writes."""
        return {"enabled": int(self.enabled), "memory_frames": self.memory_frames, "sweeps": self.sweeps,
                "projections": self.projections,
                "margin": self.margin, "reaction_time": self.reaction_time, "brake_accel": self.brake_accel,
                "range_cap": self.range_cap, "blind_free": self.blind_free, "blind_speed": self.blind_speed,
                "memory_time": self.memory_time,
                "velocity_gain": self.velocity_gain, "yaw_slow_speed": self.yaw_slow_speed,
                "yaw_fast_speed": self.yaw_fast_speed, "yaw_rate_max": self.yaw_rate_max,
                "yaw_rate_fast": self.yaw_rate_fast, "seg_angle": [float(a) for a in SEGMENT_ANGLES]}


@dataclass(frozen=True)
class SafetyMemory:
    """Obstacle points of the last frames, world-oriented.

    Attributes
    ----------
    xy : numpy.ndarray
        Shape (memory_frames, 32, 2), m: each point relative to the drone
        where it was seen, in world axes.
    shift : numpy.ndarray
        Shape (memory_frames, 2), m: the drone's displacement since that
        slot's frame (world axes); a point is ``xy - shift`` from the drone now.
        (Kept apart from ``xy`` so that the float32 twin adds small numbers.)
    age : numpy.ndarray
        Shape (memory_frames, 32), s; ``inf`` marks an empty entry.
    """

    xy: np.ndarray
    shift: np.ndarray
    age: np.ndarray

    @classmethod
    def empty(cls, settings: SafetySettings) -> "SafetyMemory":
        k = settings.memory_frames
        return cls(np.zeros((k, N_SEGMENTS, 2)), np.zeros((k, 2)), np.full((k, N_SEGMENTS), np.inf))

    def relative(self) -> np.ndarray:
        """(memory_frames, 32, 2): each point relative to the drone now, world axes."""
        return self.xy - self.shift[:, None, :]


def allowed_speed(distance, settings: SafetySettings):
    """The braking law: the largest speed toward a point ``distance`` away (m/s, >= 0)."""
    s = np.maximum(np.asarray(distance, float) - settings.margin, 0.0)
    a, t = settings.brake_accel, settings.reaction_time
    return a * (np.sqrt(t * t + 2.0 * s / a) - t)


def seen_free(frames, rows) -> np.ndarray:
    """(32,) free distance per segment where the zones truly look.

    The nearest valid zone of ``rows`` of the segment's two columns
    (``catchme.policy.avoidance.COLUMN_SEGMENT``: each sensor's 45 deg, 5.625 deg a
    column); inf when the segment is seen but holds no valid zone (nothing
    in range, the perception's convention); NaN for the 16 segments of the
    four blind wedges. ``frames`` (4, 8, 8), sanitised (NaN invalid:
    ``Perception.frames``). The as-flown perception's segments (the C app's
    11 deg geometry) place some columns up to 8 deg off their direction;
    the layer bounds motion where the sensors looked.
    """
    col_min, _ = av.column_stats(np.asarray(frames, dtype=float), rows)
    return av.polar_segments(np.where(np.isfinite(col_min), col_min, np.inf), np.nan, np.minimum)


def _clean_free(free, settings: SafetySettings) -> np.ndarray:
    """(32,) free distances: NaN unknown, else in [0.01, range_cap] (inf -> range_cap)."""
    f = np.array(free, dtype=float, copy=True).ravel()
    if f.size != N_SEGMENTS:
        return np.full(N_SEGMENTS, np.nan)
    f = np.where(np.isposinf(f), settings.range_cap, f)
    f = np.where(np.isnan(f) | np.isneginf(f), np.nan, f)  # -inf is garbage: unknown
    # NaN is unknown (the perception's blind segments are NaN): no fixed blind mask here, the
    # as-flown perception's segments (11 deg wide) are blind elsewhere than the prose's
    return np.where(np.isnan(f), np.nan, np.clip(f, 0.01, settings.range_cap))


def update_memory(memory: SafetyMemory, free, yaw: float, shift, elapsed: float,
                  settings: SafetySettings) -> SafetyMemory:
    """Age and shift the remembered points, then add this frame's.

    Parameters
    ----------
    memory : SafetyMemory
    free : (32,) array_like
        This frame's free distance per segment (``Perception.free_distance``).
    yaw : float
        Measured yaw (rad): this frame's points are rotated into world axes.
    shift : (2,) array_like
        The drone's displacement since the last frame in world axes (m): the
        open-loop velocity estimate times ``elapsed``.
    elapsed : float
        Time since the last frame (s).
    settings : SafetySettings

    Returns
    -------
    SafetyMemory
        A new memory (the input is not modified).
    """
    s = settings
    d = np.array(shift, dtype=float).ravel()[:2]
    d = np.where(np.isfinite(d), np.clip(d, -1.0, 1.0), 0.0) if d.size == 2 else np.zeros(2)
    el = float(elapsed) if math.isfinite(elapsed) and elapsed > 0 else 0.0
    shift = memory.shift + d
    age = memory.age + el
    age = np.where(age > s.memory_time, np.inf, age)
    f = _clean_free(free, s)
    yaw = float(yaw) if math.isfinite(yaw) else 0.0
    ang = SEGMENT_ANGLES + yaw
    new = np.stack([f * np.cos(ang), f * np.sin(ang)], axis=1)
    slot = int(np.argmax(age.min(axis=1)))  # the oldest frame's slot (an empty one first: inf)
    ok = np.isfinite(f) & LOOKED  # only where a zone looks (LOOKED)
    xy = memory.xy.copy()
    xy[slot] = np.where(ok[:, None], new, 0.0)
    shift[slot] = 0.0
    age[slot] = np.where(ok, 0.0, np.inf)
    return SafetyMemory(xy, shift, age)


def _segment(x, y):
    """Segment index (int array, or int) of the body-frame direction(s) (x, y)."""
    return np.floor(np.mod(np.arctan2(y, x), 2 * np.pi) / SEGMENT_WIDTH).astype(int) % N_SEGMENTS


def reach(u, v_body, settings: SafetySettings) -> float:
    """The distance (m) from which a point cannot bind the command ``u`` (2,)
    at the velocity estimate ``v_body`` (2,; cleaned): there the law allows
    more than ``w = max(|u|, |v|)``, so the braking term is off and ``u . n
    <= |u| <= b`` (projections never lengthen the command); 1e-3 relative to
    spare for float32 rounding (the C twin's table leaves such points out)."""
    s = settings
    v = _clean_velocity(v_body)
    w = max(math.hypot(u[0], u[1]), math.hypot(v[0], v[1]))
    return 1.001 * (s.margin + w * s.reaction_time + w * w / (2.0 * s.brake_accel)) + 1e-4


def constraints(free, memory: SafetyMemory, yaw: float, settings: SafetySettings, v_body=None,
                with_blind: bool = False, within: float | None = None):
    """The half-planes ``u . n <= b`` on the body-frame velocity command.

    A segment seen in this frame is bounded by this frame's point (the
    current reading outranks the memory: a person who walked away, or the
    memory's drift). A segment unknown now (blind, or no valid reading) is
    bounded by the remembered points that fall in it, or, when there are
    none, by a virtual point at ``blind_free`` (a wall reaching into a blind
    wedge also shows in the seen segments beside it, which bound the motion
    toward the wedge by themselves). Order (the C mirrors it): this
    frame's points by segment, the virtual points by segment, then the
    memory slot by slot, segment by segment.

    ``v_body`` (2,), the body-frame velocity estimate, adds the braking
    term (module docstring); None leaves it out. ``within`` (m): only the
    remembered points nearer than it (world-axes distance, as the C twin
    tests it) are returned, the table :func:`safe_command` projects on
    (:func:`reach`; the others still cover their segments).

    Returns
    -------
    n : numpy.ndarray, shape (K, 2)
        Unit normals toward the points (body frame).
    b : numpy.ndarray, shape (K,)
        Allowed speed toward each (m/s, >= 0).
    blind : numpy.ndarray, shape (32,) bool
        With ``with_blind``: the segments unknown now that nothing in the
        memory covers (those with a virtual point).
    """
    s = settings
    f = _clean_free(free, s)
    seen = np.isfinite(f)
    yaw = float(yaw) if math.isfinite(yaw) else 0.0
    cy, sy = math.cos(yaw), math.sin(yaw)
    rel = memory.relative()
    mx, my = rel[..., 0], rel[..., 1]
    bx, by = cy * mx + sy * my, -sy * mx + cy * my  # world axes -> body
    mem_seg = _segment(bx, by)
    use = np.isfinite(memory.age) & ~seen[mem_seg]
    covered = np.zeros(N_SEGMENTS, bool)
    covered[mem_seg[use]] = True
    virt = np.full(N_SEGMENTS, np.nan)
    for j in range(N_SEGMENTS):
        if seen[j] or covered[j]:
            continue
        virt[j] = s.blind_free
    has_v = np.isfinite(virt)
    ang = np.concatenate([SEGMENT_ANGLES[seen], SEGMENT_ANGLES[has_v]])
    n = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    d = np.concatenate([f[seen], virt[has_v]])
    if within is not None:
        use = use & (mx * mx + my * my < within * within)
    dm = np.hypot(bx, by)[use]
    nm = np.stack([bx[use], by[use]], axis=1) / np.maximum(dm, 1e-9)[:, None]
    n = np.concatenate([n, nm])
    b = allowed_speed(np.concatenate([d, dm]), s)
    v = _clean_velocity(v_body)
    b = np.maximum(b - s.velocity_gain * np.maximum(n @ v - b, 0.0), 0.0)
    return (n, b, ~seen & ~covered) if with_blind else (n, b)


def look_ahead(u, blind, settings: SafetySettings) -> np.ndarray:
    """The planar command kept out of blind segments at speed.

    Faster than ``blind_speed`` toward a ``blind`` segment, ``u`` becomes the
    nearest (Euclidean) of: ``u`` slowed to ``blind_speed``, and its
    projection onto the centre ray of the first non-blind segment on either
    side within a quarter turn (ties: in that order). The projection of a
    command onto the union of the slow disc and the seen segments' rays, so
    a turn of up to 28 deg (a wedge's middle to the next sensor's outer
    segment) keeps cos 28 deg = 0.88 of the speed.

    Parameters
    ----------
    u : (2,) array_like
        Body-frame planar command (m/s).
    blind : (32,) array_like of bool
    settings : SafetySettings

    Returns
    -------
    numpy.ndarray, shape (2,)
    """
    u = np.array(u, dtype=float)
    speed = math.hypot(u[0], u[1])
    if speed <= settings.blind_speed:
        return u
    j = int(_segment(u[0], u[1]))
    if not blind[j]:
        return u
    best, best_d = u * (settings.blind_speed / speed), speed - settings.blind_speed
    for side in (1, -1):
        for step in range(1, N_SEGMENTS // 4 + 1):
            k = (j + side * step) % N_SEGMENTS
            if blind[k]:
                continue
            n = np.array([math.cos(SEGMENT_ANGLES[k]), math.sin(SEGMENT_ANGLES[k])])
            a = u[0] * n[0] + u[1] * n[1]
            if a > 0.0:
                cand = a * n
                d = math.hypot(u[0] - cand[0], u[1] - cand[1])
                if d < best_d:
                    best, best_d = cand, d
            break
    return best


def _clean_velocity(v_body) -> np.ndarray:
    """(2,) finite velocity in [-5, 5] m/s; zero for None or garbage."""
    if v_body is None:
        return np.zeros(2)
    v = np.array(v_body, dtype=float).ravel()
    return np.where(np.isfinite(v), np.clip(v, -5.0, 5.0), 0.0) if v.size == 2 else np.zeros(2)


def _table(c, free, memory, yaw, settings, v_body):
    """The half-planes :func:`safe_command` projects on (those that can bind ``c``) and the blind mask."""
    v = _clean_velocity(v_body)
    return constraints(free, memory, yaw, settings, v, with_blind=True, within=reach(c[:2], v, settings))


def sweep(u, n, b, settings: SafetySettings) -> np.ndarray:
    """Cyclic projection of ``u`` (2,) onto each violated half-plane ``n_i . u
    <= b_i`` in order, ``settings.sweeps`` times, visiting at most
    ``settings.projections`` half-planes in all (the C twin's bound)."""
    u = np.array(u, dtype=float)
    left = settings.projections
    for _ in range(settings.sweeps):
        for i in range(len(b)):
            if left == 0:
                return u
            left -= 1
            e = u[0] * n[i, 0] + u[1] * n[i, 1] - b[i]
            if e > 0.0:
                u = u - e * n[i]
    return u


def sweep_visits(cmd, free, memory: SafetyMemory, yaw: float, settings: SafetySettings, v_body=None) -> tuple:
    """(table size, visits): the half-planes :func:`safe_command` projects
    ``cmd`` on, and how many the sweeps visit without the cap until a whole
    sweep moves nothing (the C twin's early stop); the cap acts when the
    visits exceed ``settings.projections``."""
    c = np.array(cmd, dtype=float).ravel()
    c = np.where(np.isfinite(c), c, 0.0) if c.size == 3 else np.zeros(3)
    n, b, _ = _table(c, free, memory, yaw, settings, v_body)
    u, visits = c[:2].copy(), 0
    for _ in range(settings.sweeps):
        moved = False
        for i in range(len(b)):
            visits += 1
            e = u[0] * n[i, 0] + u[1] * n[i, 1] - b[i]
            if e > 0.0:
                u, moved = u - e * n[i], True
        if not moved:
            break
    return len(b), visits


def safe_command(cmd, free, memory: SafetyMemory, yaw: float, settings: SafetySettings, v_body=None):
    """The command made safe: every bound of :func:`constraints` holds.

    Parameters
    ----------
    cmd : (3,) array_like
        Proposed body-frame (vx, vy, yaw_rate); non-finite entries count as 0.
    free : (32,) array_like
        This frame's free distance per segment (m; inf nothing seen, NaN blind).
    memory : SafetyMemory
        Already updated with this frame (:func:`update_memory`).
    yaw : float
        Measured yaw (rad).
    settings : SafetySettings
    v_body : (2,) array_like, optional
        Body-frame velocity estimate (m/s) for the braking term.

    Returns
    -------
    cmd : numpy.ndarray, shape (3,)
        The safe command, finite; every bound holds to ``TOLERANCE``.
    active : bool
        Whether the layer changed the command.
    """
    c = np.array(cmd, dtype=float).ravel()
    c = np.where(np.isfinite(c), c, 0.0) if c.size == 3 else np.zeros(3)
    if not settings.enabled:
        return c, False
    n, b, blind = _table(c, free, memory, yaw, settings, v_body)
    u = sweep(c[:2], n, b, settings)  # cyclic projection onto each violated half-plane
    u = look_ahead(u, blind, settings)  # then out of the blind wedges at speed (the scaling keeps direction)
    scale = 1.0  # then shrink toward zero, which satisfies every bound
    for i in range(len(b)):  # (to TOLERANCE: a projection leaves u on a bound up to rounding)
        a = u[0] * n[i, 0] + u[1] * n[i, 1]
        if a > b[i] + TOLERANCE:  # (b + tol) / a: continuous where a crosses b + tol
            scale = min(scale, (b[i] + TOLERANCE) / a)
    u = u * scale
    s = settings
    speed = math.hypot(u[0], u[1])
    w = min(max((speed - s.yaw_slow_speed) / (s.yaw_fast_speed - s.yaw_slow_speed), 0.0), 1.0)
    r_lim = s.yaw_rate_max + w * (s.yaw_rate_fast - s.yaw_rate_max)
    r = min(max(c[2], -r_lim), r_lim)
    out = np.array([u[0], u[1], r])
    return out, bool(np.any(np.abs(out - c) > 1e-9))


#: The rules of :func:`safe_command`, as :func:`acting_rules` names them.
RULES = ("frame", "braking", "blind_point", "memory", "look_ahead", "yaw")


def acting_rules(cmd, free, memory: SafetyMemory, yaw: float, settings: SafetySettings, v_body=None,
                 tol: float = 1e-3) -> dict:
    """Which of the layer's rules act on ``cmd`` (the arguments of :func:`safe_command`).

    A half-plane rule acts when ``cmd``'s planar part exceeds one of its
    bounds by more than ``tol`` (m/s): ``frame`` this frame's points,
    ``blind_point`` the virtual points of uncovered blind segments,
    ``memory`` the remembered points, each with the braking law's bound
    alone; ``braking`` a bound exceeded only once the braking term
    (``velocity_gain``, the velocity estimate ``v_body``) lowers it.
    ``look_ahead`` acts when :func:`look_ahead` moves the projected command
    by more than ``tol``; ``yaw`` when the yaw rate is clipped by more than
    ``tol`` (rad/s). Several may act on one command; none when the layer
    leaves it alone or is disabled.

    Returns
    -------
    dict
        ``{rule: bool}`` for each of :data:`RULES`.
    """
    out = dict.fromkeys(RULES, False)
    c = np.array(cmd, dtype=float).ravel()
    c = np.where(np.isfinite(c), c, 0.0) if c.size == 3 else np.zeros(3)
    if not settings.enabled:
        return out
    n, b_brake, blind = constraints(free, memory, yaw, settings, v_body, with_blind=True)
    _, b_law = constraints(free, memory, yaw, settings, None)
    n_frame = int(np.isfinite(_clean_free(free, settings)).sum())
    n_virtual = int(blind.sum())
    group = np.array(["frame"] * n_frame + ["blind_point"] * n_virtual
                     + ["memory"] * (len(b_law) - n_frame - n_virtual))
    a = n @ c[:2]
    over_law = a > b_law + tol
    for g in ("frame", "blind_point", "memory"):
        out[g] = bool(np.any(over_law[group == g]))
    out["braking"] = bool(np.any((a > b_brake + tol) & ~over_law))
    full, _ = safe_command(c, free, memory, yaw, settings, v_body)
    nt, bt, _ = _table(c, free, memory, yaw, settings, v_body)
    u = sweep(c[:2], nt, bt, settings)  # safe_command's projection, then its look-ahead
    out["look_ahead"] = bool(np.hypot(*(look_ahead(u, blind, settings) - u)) > tol)
    out["yaw"] = bool(abs(full[2] - c[2]) > tol)
    return out


def wedge_cuts(j: int, want, blind, near: int) -> list:
    """The rows (segment indices) that cut the uncovered blind runs near ``want``.

    ``want`` (2,) is in segment ``j``. A run of contiguous ``blind``
    segments within ``near`` segments of ``j`` is cut from ``want``'s side:
    the seen centre ray beside it on that side is kept, and the row whose
    normal is that ray turned a quarter turn toward the run is returned. When
    ``j`` is in the run, the side is :func:`look_ahead`'s: the seen ray with
    the larger projection of ``want`` (the first seen segment either way).
    """
    q = N_SEGMENTS // 4
    cuts = []
    for side in (1, -1):  # the run beside j (or holding it) on each side
        if blind[j]:
            continue
        for step in range(1, near + 1):
            k = (j + side * step) % N_SEGMENTS
            if blind[k]:  # the run starts here: keep the seen ray next to it on j's side
                ray = (k - side) % N_SEGMENTS
                cuts.append((ray + side * q) % N_SEGMENTS)
                break
    if blind[j]:
        best = None
        for side in (1, -1):
            for step in range(1, q + 1):
                k = (j + side * step) % N_SEGMENTS
                if blind[k]:
                    continue
                a = want[0] * math.cos(SEGMENT_ANGLES[k]) + want[1] * math.sin(SEGMENT_ANGLES[k])
                if best is None or a > best[0]:
                    best = (a, k, side)
                break
        if best is not None:
            _, k, side = best
            cuts.append((k - side * q) % N_SEGMENTS)
    return cuts


def qp_bounds(free, memory: SafetyMemory, yaw: float, settings: SafetySettings, v_body=None, want=None,
              speed: float = 0.0, tighten: float = 0.01, cap: float = 3.0, near: int = 3,
              near_speed: float = 0.8):
    """The layer's rules as bounds of the MPC's QP on its first command.

    The QP has one row per segment direction, ``n_j . u <= c_j`` (``n_j``
    at ``SEGMENT_ANGLES[j]``), and a bound on ``|yaw rate|``. Every
    half-plane of :func:`constraints` (braking term included) is implied by
    these rows: a point on a segment's centre ray bounds that row by its
    ``b``; a point between two centre rays ``n_k``, ``n_k+1`` (a remembered
    one) bounds both by ``b / (alpha + beta)``, where ``n = alpha n_k + beta
    n_k+1`` (alpha, beta >= 0; so ``u . n <= (alpha + beta) c <= b``).
    :func:`look_ahead` is not convex (the slow disc or the seen rays): when
    ``want`` (the command the MPC is expected to ask for, body frame) is
    faster than ``near_speed blind_speed`` toward an uncovered blind segment
    or within ``near`` segments of one, the blind run is cut from want's side
    (:func:`wedge_cuts`): the seen centre ray beside it is kept and the row
    whose normal is that ray turned a quarter turn toward the run is bounded
    by ``blind_speed sin(half a segment)``, so a command in the run is at
    most ``blind_speed`` and one on the ray is free (the half-plane beyond
    the ray is given up: the price of a convex set). The yaw bound is the
    layer's at ``speed`` (the planar speed expected). Each velocity bound is
    ``tighten`` below the layer's (at least 0), at most ``cap``.

    Returns
    -------
    vel_bound : numpy.ndarray, shape (32,)
    yaw_lim : float
    """
    st = settings
    c = np.full(N_SEGMENTS, float(cap))
    if not st.enabled:
        return c, st.yaw_rate_max
    n, b, blind = constraints(free, memory, yaw, st, v_body, with_blind=True)
    n_exact = int(np.isfinite(_clean_free(free, st)).sum() + blind.sum())  # this frame's and the virtual points
    ang = np.mod(np.arctan2(n[:n_exact, 1], n[:n_exact, 0]), 2 * np.pi)
    np.minimum.at(c, np.floor(ang / SEGMENT_WIDTH).astype(int) % N_SEGMENTS, b[:n_exact])
    cs, sn = np.cos(SEGMENT_ANGLES), np.sin(SEGMENT_ANGLES)
    sin_w = math.sin(SEGMENT_WIDTH)
    nx, ny, bm = n[n_exact:, 0], n[n_exact:, 1], b[n_exact:]  # remembered points: the two centre rays about each
    seg = _segment(nx, ny)
    k0 = np.where(cs[seg] * ny - sn[seg] * nx >= 0.0, seg, (seg - 1) % N_SEGMENTS)
    k1 = (k0 + 1) % N_SEGMENTS
    ab = ((nx * sn[k1] - ny * cs[k1]) + (cs[k0] * ny - sn[k0] * nx)) / sin_w  # alpha + beta
    bb = bm / np.maximum(ab, 1.0)
    np.minimum.at(c, k0, bb)
    np.minimum.at(c, k1, bb)
    wv = _clean_velocity(want)
    if math.hypot(*wv) > near_speed * st.blind_speed and blind.any() and not blind.all():
        for m in wedge_cuts(int(_segment(wv[0], wv[1])), wv, blind, near):
            c[m] = min(c[m], st.blind_speed * math.sin(SEGMENT_WIDTH / 2))
    c = np.clip(c - tighten, 0.0, cap)
    sp = float(speed) if math.isfinite(speed) else 0.0
    wy = min(max((sp - st.yaw_slow_speed) / (st.yaw_fast_speed - st.yaw_slow_speed), 0.0), 1.0)
    return c, st.yaw_rate_max + wy * (st.yaw_rate_fast - st.yaw_rate_max)


def body_velocity(v_world, yaw: float) -> np.ndarray:
    """World-axes velocity -> body frame at ``yaw`` (garbage -> 0)."""
    v = _clean_velocity(v_world)
    y = float(yaw) if math.isfinite(yaw) else 0.0
    c, s = math.cos(y), math.sin(y)
    return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])


class SafetyLayer:
    """The layer with its memory, for a policy: one :meth:`filter` call a frame.

    Parameters
    ----------
    settings : SafetySettings, optional

    Attributes
    ----------
    explain : bool
        When True (off by default; kept across :meth:`reset`), each
        :meth:`filter` sets ``rules`` to :func:`acting_rules` of its command.
    """

    def __init__(self, settings: SafetySettings | None = None):
        self.settings = settings or SafetySettings()
        self.explain = False
        self.reset()

    def reset(self) -> None:
        self.memory = SafetyMemory.empty(self.settings)
        self.active = False
        self.activations = 0
        self.rules: dict | None = None

    def filter(self, cmd, free, yaw: float, v_world, elapsed: float):
        """Remember this frame, then return the safe command (numpy (3,)).

        ``v_world`` is the open-loop world velocity estimate (m/s) the drone
        flew at since the last frame, ``elapsed`` that time (s).
        """
        self.remember(free, yaw, v_world, elapsed)
        return self.command(cmd, free, yaw, v_world)

    def remember(self, free, yaw: float, v_world, elapsed: float) -> None:
        """:func:`update_memory` with this frame (the first half of :meth:`filter`)."""
        v = np.array(v_world, dtype=float).ravel()[:2]
        el = float(elapsed) if math.isfinite(elapsed) and elapsed > 0 else 0.0
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite shifts count as 0 (update_memory)
            shift = v * el if v.size == 2 else np.zeros(2)
        self.memory = update_memory(self.memory, free, yaw, shift, el, self.settings)

    def command(self, cmd, free, yaw: float, v_world):
        """The safe command on the memory as :meth:`remember` left it (the second half of :meth:`filter`)."""
        v = np.array(v_world, dtype=float).ravel()[:2]
        vb = body_velocity(v, yaw)
        out, self.active = safe_command(cmd, free, self.memory, yaw, self.settings, vb)
        self.activations += int(self.active)
        if self.explain:  # which rules acted (acting_rules): for the studies, off in flight
            self.rules = (acting_rules(cmd, free, self.memory, yaw, self.settings, vb) if self.active
                          else dict.fromkeys(RULES, False))
        return out
