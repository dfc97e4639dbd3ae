"""The episode runner: policy in the loop at the sensor's frame rate.

Timing (all on one fixed physics clock of ``flight.dt``):

- a frame set is captured every 1/15 s from the drone's pose at that step;
- it reaches the policy ``latency`` later (drawn per run);
- the policy's command becomes the held setpoint from the next physics step
  on (the thesis's 4-10 ms of compute fit inside one 10 ms step);
- people move every physics step; collisions are checked after each step.

Determinism: one ``numpy.random.SeedSequence(seed)`` spawns the generators of
the parameter draws, the sensor noise and the people, so a seed fixes the
whole trajectory bit for bit (for a deterministic policy).
"""
from __future__ import annotations

import ctypes
import gc
import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from catchme.eval.sim import flight as fm
from catchme.eval.sim import native as _native
from catchme.eval.sim.behaviours import behaviour_class
from catchme.eval.sim.people_native import CompiledPeople, eligible
from catchme.eval.sim.scenario import Scenario
from catchme.eval.sim.sensor import ToFDeck
from catchme.eval.sim.world import nearest_distance, segment_list
from catchme.policy.frames import SENSOR_ANGLES

OUTCOMES = ("survived", "caught", "crash_wall", "motors_stopped")


@dataclass
class Trajectory:
    """Log of one episode.

    Attributes
    ----------
    scenario, seed : str, int
        What was run.
    params : dict
        The per-run draws (flight parameters, frame latency).
    t : numpy.ndarray
        Physics times (s), shape (N,).
    pose : numpy.ndarray
        (x, y, z, yaw, tilt_x, tilt_y) per physics step, shape (N, 6).
    velocity : numpy.ndarray
        World (vx, vy) per physics step, m/s, shape (N, 2).
    people : numpy.ndarray
        Person (x, y) per physics step, shape (N, P, 2).
    frame_t : numpy.ndarray
        Times the frame sets reached the policy (s), shape (F,).
    frames : numpy.ndarray
        The frame sets (m, NaN invalid), float32, shape (F, 4, 8, 8).
    commands : numpy.ndarray
        The policy's (vx, vy, yaw_rate) answers, shape (F, 3).
    diagnostics : list of dict
        ``policy.diagnostics()`` after each step, when the policy has it.
    events : list of tuple
        (time, kind, detail): ``policy_state`` when the diagnostics' state
        changes (the first one included), then the crash if any.
    outcome : str
        One of ``OUTCOMES``.
    flight_time : float
        Time until the crash or the end (s).
    min_separation : float
        Smallest distance from the drone's centre to a person's surface (m);
        ``inf`` without people.
    crash_point : tuple or None
        Drone (x, y) at the crash.
    sensor_cast : str
        The deck's cast that ran: ``"native"`` (compiled) or ``"numpy"``
        (:mod:`catchme.eval.sim.native`; the same frames either way).
    flight_loop : str
        The physics steps that ran: ``"native"`` (``flightloop.c``) or
        ``"python"`` (:func:`catchme.eval.sim.flight.step`; the same
        trajectory either way).
    people_loop : str
        The people's steps that ran: ``"native"`` (``peoplestep.c``, with
        the compiled flight loop, for runs of the shipped chasers, walkers
        and circlers; :mod:`catchme.eval.sim.people_native`) or ``"python"``
        (their own ``step``; the same trajectory either way).
    """

    scenario: str
    seed: int
    params: dict
    t: np.ndarray
    pose: np.ndarray
    velocity: np.ndarray
    people: np.ndarray
    frame_t: np.ndarray
    frames: np.ndarray
    commands: np.ndarray
    diagnostics: list = field(default_factory=list)
    events: list = field(default_factory=list)
    outcome: str = "survived"
    flight_time: float = 0.0
    min_separation: float = math.inf
    crash_point: tuple | None = None
    sensor_cast: str = "numpy"
    flight_loop: str = "python"
    people_loop: str = "python"

    def summary(self) -> dict:
        """JSON-ready digest of the run."""
        return {
            "scenario": self.scenario, "seed": self.seed, "outcome": self.outcome,
            "flight_time": self.flight_time,
            "min_separation": self.min_separation if math.isfinite(self.min_separation) else None,
            "crash_point": self.crash_point, "params": self.params,
            "events": [list(e) for e in self.events], "n_frames": int(len(self.frame_t)),
            "sensor_cast": self.sensor_cast, "flight_loop": self.flight_loop,
            "people_loop": self.people_loop,
        }


def _as_command(c):
    """(vx, vy, yaw_rate) floats from a ``policy.Command``, a 3-sequence, or None."""
    if c is None:
        return None
    if hasattr(c, "vx"):
        return (float(c.vx), float(c.vy), float(c.yaw_rate))
    vx, vy, r = c
    return (float(vx), float(vy), float(r))


def build_people(sc: Scenario, rng: np.random.Generator):
    """Instantiate the scenario's people for one run, in file order.

    Each person's behaviour class (:func:`catchme.eval.sim.behaviours.behaviour_class`,
    looked up again here so worker processes resolve ``module:Class`` too)
    builds it from its options; ``shared`` lets the people of one run share
    things (the chasers' planner).
    """
    shared = {}
    return [behaviour_class(spec.behaviour).build(dict(spec.options), spec.params, sc, rng, shared)
            for spec in sc.people]


def facing_sensor(drone_xy, yaw: float, person_xy) -> int:
    """The sensor (0 front, 1 left, 2 back, 3 right) whose axis is nearest the
    person's bearing from the drone."""
    b = math.atan2(person_xy[1] - drone_xy[1], person_xy[0] - drone_xy[0]) - yaw
    off = [abs((b - a + math.pi) % (2 * math.pi) - math.pi) for a in SENSOR_ANGLES]
    return int(np.argmin(off))


def _start_focus(policy, sc, yaw0: float, people) -> tuple:
    """``[drone] start_state = "focus"``: the policy begins focused on the
    sensor facing the first person; the run's ``start_state`` event says
    which, or that the policy has no ``start_focus`` and starts as built
    (a policy without states: a hover, a plug-in)."""
    sensor = facing_sensor(sc.start, yaw0, people[0].xy)
    start = getattr(policy, "start_focus", None)
    if not callable(start):
        return (0.0, "start_state", f"{type(policy).__name__} has no start_focus(sensor): starts as built")
    start(sensor)
    return (0.0, "start_state", f"focus on sensor {sensor}")


class _Answers:
    """The policy's answers to the frames that reach it, as both flight loops
    log them: each frame's time, the frame set (with ``log_frames``), the
    command (NaN when none was sent), the diagnostics, and in ``events`` a
    bad command and each change of the policy's state."""

    def __init__(self, policy, events: list, log_frames: bool):
        self.policy, self.events, self.log_frames = policy, events, log_frames
        self.diag_fn = getattr(policy, "diagnostics", None)
        self.t, self.frames, self.cmds, self.diags = [], [], [], []
        self.last_state = None

    def answer(self, frames, yaw: float, t: float, cmd: tuple) -> tuple:
        """Step the policy on ``frames``: (the command to hold, whether it is a
        new setpoint); ``cmd``, the held one, stays when none or a bad one came."""
        c = _as_command(self.policy.step(frames, yaw, t))
        new = False
        if c is None:
            pass  # no setpoint sent: the held one ages toward the watchdog
        elif math.isfinite(c[0]) and math.isfinite(c[1]) and math.isfinite(c[2]):  # all(...) of the three
            cmd, new = c, True
        else:
            self.events.append((t, "bad_command", repr(c)))
            c = None
        self.t.append(t)
        if self.log_frames:
            self.frames.append(frames.astype(np.float32))
        self.cmds.append((np.nan,) * 3 if c is None else cmd)
        if callable(self.diag_fn):
            self.diags.append(dict(self.diag_fn()))
            state = self.diags[-1].get("state")
            if state is not None and state != self.last_state:
                self.events.append((t, "policy_state", str(state)))
                self.last_state = state
        return cmd, new


def _people_lib_or_none():
    """The people's library when it loads here, else None (:func:`eligible` decides then)."""
    try:
        return _native.people_library()
    except _native.NativeUnavailable:
        return None


def _fly_stretch(run, prm, k, steps, fresh, vx, vy, rate):
    """One call of flightloop.c's ``fl_run`` (a function of its own, so that
    a profile shows the compiled flight loop's time)."""
    run(prm, k, steps, fresh, vx, vy, rate)


def _schedule(n, dt, period, latency):
    """The steps (below ``n``) at which the reference loop captures a frame,
    and the distinct steps at which frames reach the policy, by its own tests
    (``k * dt >= next_capture - 1e-9``, ``capture + latency <= k * dt +
    1e-9``): they depend on the clock alone."""
    caps, arrivals = [], []
    nc, k = 0.0, 0
    while k < n:
        k = max(k, int((nc - 1e-9) / dt) - 2)  # at most a step or two short of the first
        while k < n and not (k * dt >= nc - 1e-9):
            k += 1
        if k >= n:
            break
        caps.append(k)
        due = k * dt + latency
        a = max(k, int((due - 1e-9) / dt) - 2)
        while a < n and not (due <= a * dt + 1e-9):
            a += 1
        if a < n and (not arrivals or arrivals[-1] != a):
            arrivals.append(a)
        nc += period
        k += 1
    return caps, arrivals


def _fly_native(sc, fp, s, n, dt, latency, period, people, cap, wall_seg, deck, world, answers, r_sen,
                events, stop_on_crash, progress, xi, bxy, native_people=False):
    """:func:`run_episode`'s loop with the compiled flight loop (flightloop.c).

    The held command changes only when a frame reaches the policy, and when
    frames are captured and arrive depends on the clock alone
    (:func:`_schedule`), so the drone flies each stretch from one step where
    frames arrive to the next in one call, and the people then step along
    its poses in Python, step by step, as the reference loop steps them
    (their behaviours are Python, plug-ins included), the frames captured
    at their steps on the way. The frames, commands, draws and tests are the
    reference loop's, in its order; the flight loop also tests every step's
    wall distance and watchdog, which the reference decides the same way.
    """
    lib = _native.flight_library()
    if fp.tau_yaw == 0:  # flight.step divides by it at the first step; the C would not raise
        raise ZeroDivisionError("float division by zero")
    drifting = xi is not None
    prm = _native.FlightParams(
        dt=dt, watchdog_level=fp.watchdog_level, watchdog_stop=fp.watchdog_stop,
        ilim=fp.i_limit / max(fp.ki, 1e-9), kp=fp.kp, ki=fp.ki, tilt_max=fp.tilt_max,
        deg_to_rad=math.radians(1.0), k_att=1.0 - math.exp(-dt / fp.tau_att), g=fm.G, drag=fp.drag,
        tau_yaw=fp.tau_yaw, yaw_rate_max=fp.yaw_rate_max, dr=fp.yaw_accel_max * dt,
        drift_a=0.0, drift_q=0.0, drone_radius=sc.drone_radius, drifting=int(drifting), n_walls=len(wall_seg))
    if drifting:  # flight.drift_step's factors, as it works them out
        a = math.exp(-fp.dt / fp.drift_tau)
        prm.drift_a, prm.drift_q = a, math.sqrt(1.0 - a * a) * fp.drift_sd
    st = np.array(s, dtype=float)
    bxy_a = np.array(bxy if drifting else (0.0, 0.0), dtype=float)
    xi_a = np.ascontiguousarray(xi if drifting else np.zeros((1, 2)), dtype=float)
    walls = np.ascontiguousarray(np.asarray(wall_seg, dtype=float).reshape(-1, 4))
    pose = np.empty((n, 6))
    vel = np.empty((n, 2))
    flags = np.zeros(n, np.uint8)
    prm.st, prm.bxy, prm.xi, prm.walls = st.ctypes.data, bxy_a.ctypes.data, xi_a.ctypes.data, walls.ctypes.data
    prm.pose, prm.vel, prm.flags = pose.ctypes.data, vel.ctypes.data, flags.ctypes.data
    run, p_prm = lib.fl_run, ctypes.byref(prm)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n, unit="step", desc=sc.name, mininterval=0.5)
    hold = sc.hold
    caps, arrivals = _schedule(n, dt, period, latency)
    stops = arrivals[1:] + [n] if arrivals and arrivals[0] == 0 else arrivals + [n]
    ends = iter(stops)
    caps.append(n)  # a sentinel: no capture at or after the end
    compiled = None
    if native_people:
        longest = max(b - a for a, b in zip([0] + stops[:-1], stops))
        compiled = CompiledPeople(people, cap, dt, n, stop_on_crash, longest)
        caps_c = np.array(caps, np.int32)
    ci, next_cap = 0, caps[0]
    pending = []
    cmd, fresh = (0.0, 0.0, 0.0), False
    ppl = []
    outcome, crash, crash_time, min_sep = "survived", None, None, math.inf
    alive = True  # outcome == "survived"
    cur = (s.x, s.y, s.z, s.yaw, s.tx, s.ty)  # the pose before step k
    pair = list(zip(people, cap))
    solo = people[0] if len(people) == 1 else None
    solo_step, solo_cap = (solo.step, cap[0]) if solo is not None else (None, None)
    hypot, ppl_append = math.hypot, ppl.append
    k, m = 0, n
    while k < n:
        # A stretch from one step where frames arrive to the next (the command
        # changes only there): the reference loop's top of step k first.
        e = next(ends)
        t = k * dt
        if next_cap == k:
            if compiled is not None:
                cyl = compiled.parts()
            else:
                cyl = np.concatenate([p.parts() for p in people]) if people else None
            pending.append((t + latency, cur, cyl))
            ci += 1
            next_cap = caps[ci]
        while pending and pending[0][0] <= t + 1e-9:
            _, fpose, cyl = pending.pop(0)
            if t < hold:
                deck.skip(r_sen)
                cmd, fresh = (0.0, 0.0, 0.0), True
                continue
            cmd, new = answers.answer(deck.measure(world, fpose, cyl, r_sen), cur[3], t, cmd)
            fresh = fresh or new
        _fly_stretch(run, p_prm, k, e - k, 1 if fresh else 0, *cmd)
        fresh = False
        if compiled is not None:  # the people's steps and the tests in C (people_native)
            grabs, ci = compiled.run(k, e - k, pose, flags, caps_c, ci)
            for j, cyl in grabs:
                pending.append((j * dt + latency, tuple(pose[j - 1].tolist()), cyl))
            next_cap = caps[ci]
            j = compiled.params.crash_step
            if j >= 0:
                q = compiled.params
                outcome, crash, crash_time = OUTCOMES[q.outcome], (q.crash_x, q.crash_y), j * dt + dt
                events.append((crash_time, outcome, f"drone at ({q.crash_x:.2f}, {q.crash_y:.2f})"))
                if stop_on_crash:
                    m = j + 1
            rows = ()
        else:
            rows = pose[k:e, :2].tolist()
        fl = flags[k:e].tolist() if rows else ()
        j = k - 1
        for (x, y), f in zip(rows, fl):
            j += 1
            if j == next_cap:  # a capture within the stretch: the pose before step j, the people now
                cyl = np.concatenate([p.parts() for p in people]) if people else None
                pending.append((j * dt + latency, tuple(pose[j - 1].tolist()), cyl))
                ci += 1
                next_cap = caps[ci]
            if solo is not None:  # one person: the loop below, written out
                solo_step(j * dt, dt, (x, y))
                ppl_append(solo.xy)
                d = hypot(x - solo.x, y - solo.y)
                sep = d - solo.p.radius
                if sep < min_sep:  # min(min_sep, sep)
                    min_sep = sep
                if d < solo_cap and alive:
                    outcome, alive = "caught", False
            elif people:
                tj = j * dt
                for p in people:
                    p.step(tj, dt, (x, y))
                ppl_append([p.xy for p in people])
                for p, r in pair:
                    d = hypot(x - p.x, y - p.y)
                    sep = d - p.p.radius
                    if sep < min_sep:
                        min_sep = sep
                    if d < r and alive:
                        outcome, alive = "caught", False
            else:
                ppl_append([])
            if alive and f:
                outcome, alive = ("crash_wall" if f & 1 else "motors_stopped"), False
            if not alive and crash is None:
                crash = (x, y)
                crash_time = j * dt + dt
                events.append((crash_time, outcome, f"drone at ({x:.2f}, {y:.2f})"))
                if stop_on_crash:
                    m = j + 1
                    break
        if bar is not None:
            bar.update(e - k)
        if m < n:
            break
        cur = tuple(pose[e - 1].tolist())
        k = e
    if bar is not None:
        bar.close()
    if compiled is not None:
        ppl, min_sep = compiled.ppl[:m], compiled.params.min_sep
    else:
        ppl = np.array(ppl, float).reshape(len(ppl), len(people), 2)  # a person's rows without their list: faster
    return ppl, outcome, crash, crash_time, min_sep, pose[:m].copy(), vel[:m].copy()


def run_episode(scenario: Scenario, policy, seed: int, progress: bool = False,
                log_frames: bool = True, stop_on_crash: bool = True,
                native_loop: bool | None = None, native_people: bool | None = None) -> Trajectory:
    """Fly one episode (:func:`_run_episode`, with Python's cyclic garbage
    collector paused: a flight's tuples and floats form no cycles, and its
    passes over them cost a few per cent of the episode; it runs again after)."""
    paused = gc.isenabled()
    gc.disable()
    try:
        return _run_episode(scenario, policy, seed, progress, log_frames, stop_on_crash, native_loop,
                            native_people)
    finally:
        if paused:
            gc.enable()


def _run_episode(scenario: Scenario, policy, seed: int, progress: bool = False,
                 log_frames: bool = True, stop_on_crash: bool = True,
                 native_loop: bool | None = None, native_people: bool | None = None) -> Trajectory:
    """Fly one episode.

    Parameters
    ----------
    scenario : Scenario
        What to fly (see :func:`catchme.eval.sim.scenario.load`).
    policy : object
        Anything with ``step(frames, yaw, t) -> policy.Command`` (or a
        (vx, vy, yaw_rate) sequence). ``None`` means no setpoint sent: the
        held one ages toward the watchdog; a non-finite command is refused
        the same way and logged as a ``bad_command`` event.
        ``reset()`` and ``diagnostics()`` are used when present.
    seed : int
        Seeds every random draw of the run.
    progress : bool
        Show a tqdm bar over simulated time.
    log_frames : bool
        Keep the frame sets in the log (memory: 1 KB a frame).
    stop_on_crash : bool
        End at the first crash (the thesis's rule). False flies on to the end
        (benchmarks); the outcome, flight time and crash point stay those of
        the first crash, and later contacts are not logged as events.
    native_loop : bool or None
        Fly the physics steps between frames with the compiled flight loop
        (:mod:`catchme.eval.sim.native`, ``flightloop.c``; the same trajectory
        to the last bit): True requires it, False steps
        :func:`catchme.eval.sim.flight.step` in Python (the reference), None
        (default) follows ``CATCHME_SIM_NATIVE`` (unset: compiled where a C
        compiler works), and a scenario led along a recording
        (``lead_track``) takes the Python steps. ``Trajectory.flight_loop``
        says which ran.
    native_people : bool or None
        With the compiled flight loop, step a run's people in C when they
        are the shipped chasers, walkers and circlers it can step
        (:func:`catchme.eval.sim.people_native.eligible`; the same
        trajectory to the last bit): True requires the library for them,
        False steps them in Python (the reference), None (default) follows
        ``CATCHME_SIM_NATIVE``. Other people step in Python whatever this
        says. ``Trajectory.people_loop`` says which ran.

    Returns
    -------
    Trajectory
    """
    sc = scenario
    # Four streams; spawn(4)'s first three are spawn(3)'s, so the hover drift's
    # own stream leaves every other draw as it was.
    r_par, r_sen, r_ppl, r_drift = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4))
    fp = fm.sample_params(sc.flight, r_par, sc.randomise)
    latency = float(r_par.uniform(*sc.latency_range))
    yaw0 = sc.yaw if sc.yaw_range is None else float(r_par.uniform(*sc.yaw_range))
    sp = replace(sc.sensor, latency=latency)
    deck = ToFDeck(sp)
    people = build_people(sc, r_ppl)
    if hasattr(policy, "reset"):
        policy.reset()
    start_event = _start_focus(policy, sc, yaw0, people) if sc.start_state == "focus" else None
    world = sc.world
    walls_at_height = (world.zlo <= sc.height) & (world.zhi >= sc.height)
    wall_seg = segment_list(world.seg[walls_at_height])
    cap = [sc.capture_radius if sc.capture_radius is not None else p.p.radius + sc.drone_radius
           for p in people]

    s = fm.initial_state(sc.start[0], sc.start[1], sc.height, yaw0)
    if any(sc.velocity):  # a replay window starts the drone moving as the recorded one
        s = s._replace(vx=float(sc.velocity[0]), vy=float(sc.velocity[1]))
    lead = None
    if sc.lead_track is not None:  # led along a recorded path first (catchme.eval.sim.replay)
        from catchme.eval.sim.replay import led_state, read_lead
        lead = read_lead(sc.lead_track)
        s = led_state(s, lead, 0.0)
    dt = fp.dt
    n = int(round(sc.duration / dt))
    drifting = fp.drift_sd > 0.0
    if drifting:  # stationary start, then one exact OU step per physics step
        xi = r_drift.standard_normal((n + 1, 2))
        bxy = (fp.drift_sd * float(xi[n, 0]), fp.drift_sd * float(xi[n, 1]))
    period = 1.0 / sp.rate
    next_capture = 0.0
    pending = []
    cmd, fresh = (0.0, 0.0, 0.0), False
    ts, poses, vels, ppl = [], [], [], []
    events = []
    if start_event is not None:
        events.append(start_event)
    answers = _Answers(policy, events, log_frames)
    outcome, crash, min_sep = "survived", None, math.inf
    clear, clear_x, clear_y = -math.inf, 0.0, 0.0  # the last wall distance measured, and where
    loop = _native.flight_path() if native_loop is None else (_native.NATIVE if native_loop else _native.PYTHON)
    if loop == _native.NATIVE and native_loop is None and lead is not None:
        loop = _native.PYTHON  # led along a recording: the Python steps
    elif loop == _native.NATIVE:
        if lead is not None:
            raise ValueError("the compiled flight loop does not fly a lead track (native_loop=False)")
        _native.flight_library()  # NativeUnavailable (one line) when it cannot be built
    people_loop = _native.PYTHON
    if loop == _native.NATIVE and eligible(people, _people_lib_or_none()):
        if native_people is None:
            people_loop = _native.people_path()
        elif native_people:
            _native.people_library()  # NativeUnavailable (one line) when it cannot be built or its hypot differs
            people_loop = _native.NATIVE
    if loop == _native.NATIVE:
        fast = _fly_native(
            sc, fp, s, n, dt, latency, period, people, cap, wall_seg, deck, world, answers, r_sen,
            events, stop_on_crash, progress, xi if drifting else None, bxy if drifting else None,
            native_people=people_loop == _native.NATIVE)
        ppl, outcome, crash, crash_time, min_sep, pose, vel = fast
        ts = np.arange(len(pose), dtype=float) * dt + dt
    else:
        steps = range(n)
        if progress:
            from tqdm import tqdm
            steps = tqdm(steps, unit="step", desc=sc.name, mininterval=0.5)
        t = 0.0
        for k in steps:
            t = k * dt
            if t >= next_capture - 1e-9:
                # The scene as captured; it is cast when the frame arrives (in
                # capture order, so the noise draws keep theirs).
                cyl = np.concatenate([p.parts() for p in people]) if people else None
                pending.append((t + latency, (s.x, s.y, s.z, s.yaw, s.tx, s.ty), cyl))
                next_capture += period
            while pending and pending[0][0] <= t + 1e-9:
                _, pose, cyl = pending.pop(0)
                if t < sc.hold:
                    # The C app hovers START_TIME after take-off before its pipeline
                    # runs (c-app/test_tof.c appMain, `hovering`): the policy sees
                    # no frame and the commander holds the hover setpoint.
                    deck.skip(r_sen)
                    cmd, fresh = (0.0, 0.0, 0.0), True
                    continue
                cmd, new = answers.answer(deck.measure(world, pose, cyl, r_sen), s.yaw, t, cmd)
                fresh = fresh or new
            s = fm.step(s, fp, cmd, fresh)
            fresh = False
            led = lead is not None and t + dt <= lead[-1, 0] + 1e-9
            if led:
                s = led_state(s, lead, t + dt)
            elif drifting:
                bxy = fm.drift_step(bxy, fp, xi[k])
                s = s._replace(x=s.x + bxy[0] * dt, y=s.y + bxy[1] * dt)
            for p in people:
                p.step(t, dt, (s.x, s.y))
            ts.append(t + dt)
            poses.append((s.x, s.y, s.z, s.yaw, s.tx, s.ty))
            vels.append((s.vx + bxy[0], s.vy + bxy[1]) if drifting and not led else (s.vx, s.vy))
            ppl.append([p.xy for p in people])
            if led:
                continue  # the recording is what happened: no collisions while led
            # Collisions, after the step.
            for p, r in zip(people, cap):
                d = math.hypot(s.x - p.x, s.y - p.y)
                min_sep = min(min_sep, d - p.p.radius)
                if d < r and outcome == "survived":
                    outcome = "caught"
            if outcome == "survived" and wall_seg:
                # The distance to the walls falls by at most the path flown since
                # it was last measured: measured again only when that could reach
                # the drone's radius.
                if clear - math.hypot(s.x - clear_x, s.y - clear_y) < sc.drone_radius + 1e-9:
                    clear, clear_x, clear_y = nearest_distance(s.x, s.y, wall_seg), s.x, s.y
                    if clear < sc.drone_radius:
                        outcome = "crash_wall"
            if outcome == "survived" and fm.motors_stopped(s, fp):
                outcome = "motors_stopped"
            if outcome != "survived" and crash is None:
                crash = (s.x, s.y)
                crash_time = t + dt
                events.append((crash_time, outcome, f"drone at ({s.x:.2f}, {s.y:.2f})"))
                if stop_on_crash:
                    break
        ts = np.array(ts)
        pose, vel = np.array(poses).reshape(-1, 6), np.array(vels).reshape(-1, 2)
    flight_time = sc.duration if crash is None else crash_time
    params = {k: getattr(fp, k) for k in sorted(sc.randomise)}
    params["latency"] = latency
    params["start_yaw"] = yaw0
    n_ppl = len(people)
    return Trajectory(
        scenario=sc.name, seed=int(seed), params=params,
        t=ts, pose=pose, velocity=vel,
        people=np.array(ppl, float).reshape(len(ts), n_ppl, 2),
        frame_t=np.array(answers.t), frames=np.array(answers.frames, np.float32).reshape(-1, 4, 8, 8),
        commands=np.array(answers.cmds, float).reshape(-1, 3), diagnostics=answers.diags, events=events,
        outcome=outcome, flight_time=float(flight_time), min_separation=float(min_sep),
        crash_point=None if crash is None else tuple(map(float, crash)), sensor_cast=deck.cast_path,
        flight_loop=loop, people_loop=people_loop,
    )
