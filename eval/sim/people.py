"""People: scripted walkers and chasers, planar kinematics with limits.

A person is a vertical cylinder (thesis-notes section 4: radius 0.20-0.23 m,
1.75 m tall) to walls and the drone; what the sensors see is its body
(``PersonParams.body``: that cylinder, or a walker with limbs, body.py). Every behaviour produces a desired heading and speed; one
kinematic step turns them into motion under an acceleration limit and a
turn-rate limit, then keeps the cylinder out of the walls.

Each behaviour declares its scenario options and builds itself for a run
(``OPTIONS``, ``DEFAULTS``, ``build``; see :mod:`catchme.eval.sim.behaviours`) and is
registered by name in :data:`catchme.eval.sim.behaviours.SHIPPED`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from catchme.eval.sim.body import BodyKind, BodyParams, gait_phase, parts
from catchme.eval.sim.planner import GridPlanner
from catchme.eval.sim.world import World, crosses, nearest_distance, segment_list


_PI, _TWO_PI, _HALF_PI = math.pi, 2 * math.pi, math.pi / 2

#: The simulated person's body radius (m), thesis-notes 4 (shoulder width
#: 355-465 mm): ``PersonParams.radius``'s default and the harness's view test.
PERSON_RADIUS = 0.21


@dataclass(frozen=True)
class PersonParams:
    """Body and kinematic limits of one person; sources on each line."""

    radius: float = PERSON_RADIUS  # m, thesis-notes 4 (shoulder width 355-465 mm)
    height: float = 1.75  # m, thesis-notes 4
    accel: float = 3.0  # m/s^2, "a few m/s^2" (thesis-notes 4)
    turn_rate: float = math.radians(240.0)  # rad/s heading-change limit; choice
    reaction: float = 0.3  # s, delay of what a chaser sees; "a few tenths" (notes 4)
    body: BodyParams = BodyParams(kind=BodyKind.CYLINDER)  # what the sensors see (body.py)


class Person:
    """Common kinematics; subclasses set ``desired(t, drone_xy)``.

    A behaviour subclass also declares ``OPTIONS`` and ``DEFAULTS`` and a
    ``build`` classmethod (:mod:`catchme.eval.sim.behaviours`). What the runner uses:
    ``step``, ``cylinder``, ``xy``, ``x``, ``y`` and ``p.radius``.

    Parameters
    ----------
    start : sequence of float
        Start (x, y), m.
    heading : float
        Initial heading (rad).
    params : PersonParams
        Body and limits.
    world : World
        Walls to respect.
    """

    OPTIONS: dict = {}
    DEFAULTS: dict = {}

    def __init__(self, start, heading, params: PersonParams, world: World):
        self.p = params
        self.world = world
        self.segs = segment_list(world.seg)
        self.x, self.y = float(start[0]), float(start[1])
        self.heading = float(heading)
        self.speed = 0.0
        # Gait: advanced by the distance walked between two looks (parts()),
        # so every behaviour's own step() drives it.
        self._gait = (self.x, self.y, 0.0)

    @property
    def xy(self):
        return (self.x, self.y)

    @property
    def velocity(self):
        return (self.speed * math.cos(self.heading), self.speed * math.sin(self.heading))

    def cylinder(self):
        """(x, y, radius, z_top) for the ray caster."""
        return (self.x, self.y, self.p.radius, self.p.height)

    def parts(self) -> np.ndarray:
        """The body as the caster sees it now, rows (x, y, radius, z_bottom,
        z_top) (:func:`catchme.eval.sim.body.parts`)."""
        x0, y0, phase = self._gait
        phase = gait_phase(phase, math.hypot(self.x - x0, self.y - y0), self.p.body.step_length)
        self._gait = (self.x, self.y, phase)
        return parts(self.x, self.y, self.heading, phase, self.p.radius, self.p.height, self.p.body)

    def desired(self, t, drone_xy):  # pragma: no cover - abstract
        raise NotImplementedError

    def step(self, t, dt, drone_xy):
        """Advance by ``dt`` toward the behaviour's desired heading and speed."""
        # Written out for speed: each conditional is the builtin min, max or
        # _wrap it replaces (min(a, b) is a unless b < a, max(a, b) a unless
        # b > a), operation for operation.
        want_heading, want_speed = self.desired(t, drone_xy)
        heading = self.heading
        err = (want_heading - heading + _PI) % _TWO_PI - _PI
        # Sharp turns need slowing: people do not turn on the spot at speed.
        a = abs(err)
        c = math.cos(_HALF_PI if _HALF_PI < a else a)
        want_speed *= c if c > 0.0 else 0.0
        p = self.p
        lim = p.turn_rate * dt
        turn = -lim if -lim > err else err
        heading = (heading + (lim if lim < turn else turn) + _PI) % _TWO_PI - _PI
        self.heading = heading
        dv = p.accel * dt
        speed = self.speed
        lo, hi = speed - dv, speed + dv
        speed = lo if lo > want_speed else want_speed
        speed = hi if hi < speed else speed
        self.speed = speed
        nx = self.x + speed * math.cos(heading) * dt
        ny = self.y + speed * math.sin(heading) * dt
        self.x, self.y = self._respect_walls(nx, ny)

    #: (x, y, distance to the nearest wall) where last measured; a speed shortcut only.
    _clear = (0.0, 0.0, -math.inf)

    def _respect_walls(self, nx, ny):
        segs = self.segs
        if not segs:
            return nx, ny
        # Farther from every wall than the radius all along the step (the
        # distance last measured less the way from there): the tests below pass.
        ax, ay, clear = self._clear
        h0, h1 = math.hypot(self.x - ax, self.y - ay), math.hypot(nx - ax, ny - ay)
        if clear - (h1 if h1 > h0 else h0) > self.p.radius + 1e-9:  # max(h0, h1)
            return nx, ny
        if crosses(self.x, self.y, nx, ny, segs):
            self.speed = 0.0  # never step through a wall
            return self.x, self.y
        r = self.p.radius
        self._clear = (nx, ny, nearest_distance(nx, ny, segs))
        if self._clear[2] >= r:
            return nx, ny
        # Push the cylinder out of the walls it overlaps (nearest first).
        for _ in range(2):
            best, bx, by = math.inf, 0.0, 0.0
            for x0, y0, x1, y1 in segs:
                ex, ey = x1 - x0, y1 - y0
                ee = max(ex * ex + ey * ey, 1e-12)
                s = min(max(((nx - x0) * ex + (ny - y0) * ey) / ee, 0.0), 1.0)
                cx, cy = x0 + s * ex, y0 + s * ey
                d = math.hypot(nx - cx, ny - cy)
                if d < best:
                    best, bx, by = d, cx, cy
                    nxn, nyn = ((nx - cx) / d, (ny - cy) / d) if d > 1e-9 else (-ey / math.sqrt(ee), ex / math.sqrt(ee))
            if best >= r:
                break
            nx, ny = bx + nxn * r, by + nyn * r
        return float(nx), float(ny)


class Approach(Person):
    """Walk along a line at a set speed, then stop at a point or carry on to a wall.

    Parameters
    ----------
    start, target : sequence of float
        Where the walk starts and the point it aims at (the drone's start), m.
    speed : float
        Walking speed (m/s): the avoidance tests' variable.
    t_start : float
        When the walk begins (s).
    through : bool
        False: stop at ``target`` (avoid-stop); True: keep the line until the
        next wall (avoid-through).
    ramp_time : float
        Speed profile, scaled to ``speed`` (the peak): the desired speed rises
        linearly from 0 to ``speed`` over this time (s). 0 (default): at once,
        up to the acceleration limit.
    peak_margin : float
        With ``ramp_time``: a run-up too short to ramp to ``speed`` at least
        this far (m) before ``target`` ramps faster so that it does (the
        cell's speed is the speed at the drone). 0 (default): no shortening.
    brake_time : float
        Braking before the stop point at ``speed / brake_time`` (m/s^2).
        0 (default): at the acceleration limit.
    stop_offset : float
        Stop this far past ``target`` along the line (m; negative: short of
        it): the person's farthest point. Ignored with ``through``. 0
        (default): at the target.
    stop_slope, stop_sd : float
        A faster walker walks on farther: the run's stop point is
        ``stop_offset + stop_slope * (speed - stop_ref) + N(0, stop_sd)``
        (m per m/s, m; ``speed`` the option as given, so on the run-in scale
        when ``run_in`` is set). 0 (default): every run at ``stop_offset``.
    stop_ref : float
        The speed (m/s) at which the mean stop point is ``stop_offset``.
    aim_until : float
        Walk at the drone where it is, not where it started: the line is
        re-aimed at the drone every step while it is farther than this (m),
        then fixed, so ``target`` is the drone's position at that moment.
        The thesis's stop points are measured past the hover point the drone
        held when the person came within 2 m
        (:func:`catchme.eval.studies.people_fit.fit_approach`), and the
        hovering drone wanders (``FlightParams.drift_sd``). 0 (default): the
        line is fixed at the start.
    run_in : [far, near] or None
        The thesis's speed measure: with it, ``speed`` is the walker's mean
        speed over the stretch from ``far`` to ``near`` metres before
        ``target`` (path over time, as ``catchme.eval.data.flights.thesis_speed``
        measures the recorded runs from where the helmet is first seen to the
        drone's reaction), and the profile's peak is solved for
        (:func:`run_in_peak`). None (default): ``speed`` is the peak.

    The profile options are fitted to the thesis's avoidance runs by
    :func:`catchme.eval.studies.people_fit.fit_approach` (docs/simulator.md).
    """

    OPTIONS = {"start": "vec2", "target": "vec2", "speed": "num", "t_start": "range",
               "through": "bool", "ramp_time": "num", "peak_margin": "num", "brake_time": "num",
               "stop_offset": "real", "stop_slope": "real", "stop_sd": "num", "stop_ref": "num",
               "run_in": "vec2", "aim_until": "num"}
    DEFAULTS = {"target": None, "speed": 1.5, "t_start": (0.0, 0.0), "through": False,
                "ramp_time": 0.0, "peak_margin": 0.0, "brake_time": 0.0, "stop_offset": 0.0,
                "stop_slope": 0.0, "stop_sd": 0.0, "stop_ref": 0.0, "run_in": None, "aim_until": 0.0}

    @classmethod
    def check_options(cls, options):
        """Refuse a ``run_in`` that is not ``[far, near]`` with far > near >= 0 at load time."""
        r = options.get("run_in")
        if r is not None and not float(r[0]) > float(r[1]) >= 0.0:
            raise ValueError(f"run_in = [{float(r[0]):g}, {float(r[1]):g}]: give [far, near] with "
                             "far > near >= 0 (m before the target)")

    @classmethod
    def build(cls, o, params, scenario, rng, shared):
        """One walker for a run; ``target`` defaults to the drone's start."""
        target = o["target"] or scenario.start
        t_start = rng.uniform(*o["t_start"])
        mean_stop = o["stop_offset"] + o["stop_slope"] * (o["speed"] - o["stop_ref"])
        # Drawn after t_start, and only when spread is asked for, so files
        # without it keep every other draw of the run.
        stop = mean_stop + (float(rng.normal(0.0, o["stop_sd"])) if o["stop_sd"] > 0 else 0.0)
        peak = o["speed"]
        if o["run_in"] is not None:
            peak = run_in_peak(o["start"], target, o["speed"], o["run_in"], o["through"], params,
                               scenario.world, ramp_time=o["ramp_time"], peak_margin=o["peak_margin"],
                               brake_time=o["brake_time"], stop_offset=mean_stop)
        return cls(o["start"], target, peak, t_start, o["through"], params, scenario.world,
                   ramp_time=o["ramp_time"], peak_margin=o["peak_margin"], brake_time=o["brake_time"],
                   stop_offset=stop, aim_until=o["aim_until"])

    def __init__(self, start, target, speed, t_start, through, params, world,
                 ramp_time=0.0, brake_time=0.0, stop_offset=0.0, peak_margin=0.0, aim_until=0.0):
        d = np.subtract(target, start)
        super().__init__(start, math.atan2(d[1], d[0]), params, world)
        self.target = np.asarray(target, float)
        self.v = float(speed)
        self.t_start = float(t_start)
        self.through = bool(through)
        self.dir = math.atan2(d[1], d[0])
        run_up = float(np.hypot(*d)) - float(peak_margin)
        cap = 2.0 * run_up / self.v if (peak_margin > 0 and run_up > 0 and self.v > 0) else math.inf
        self.ramp_time = min(float(ramp_time), cap)
        self.brake = self.v / float(brake_time) if brake_time > 0 else self.p.accel
        self.stop_offset = float(stop_offset)
        self.aim_until = float(aim_until)

    def desired(self, t, drone_xy):
        if self.aim_until > 0.0 and drone_xy is not None:
            dx, dy = drone_xy[0] - self.x, drone_xy[1] - self.y
            if math.hypot(dx, dy) > self.aim_until:
                self.target = np.array(drone_xy, float)
                self.dir = math.atan2(dy, dx)
            else:
                self.aim_until = 0.0  # fixed from here on
        if t < self.t_start:
            return self.dir, 0.0
        v = self.v
        if self.ramp_time > 0:
            v = min(v, self.v * (t - self.t_start) / self.ramp_time)
        if self.through:
            # Stop a body radius plus a little before the next wall on the line.
            ahead = _free_ahead(self.world, self.xy, self.dir) - self.p.radius - 0.05
        else:
            ahead = float(np.dot(self.target - self.xy, (math.cos(self.dir), math.sin(self.dir))))
            ahead += self.stop_offset
        # Brake so as to stop at the point: v = sqrt(2 a d).
        return self.dir, min(v, math.sqrt(2 * self.brake * max(ahead, 0.0)))


class Circle(Person):
    """Circle a centre at a fixed radius, reversing direction at random moments.

    Parameters
    ----------
    centre : sequence of float
        Centre of the circle (the drone's start), m.
    radius : float
        Circle radius (m): the focus test's variable (0.5, 1, 2, 3 m).
    speed : float
        Walking speed along the circle (m/s); the thesis: about 2 m/s.
    angle : float
        Start angle on the circle (rad).
    reversal_interval : float
        Mean time between reversals (s); exponential draws.
    rng : numpy.random.Generator
        Source of the reversal times and of the radius wander.
    radius_sd_frac : float
        Radial wander: the radius aimed at is an Ornstein-Uhlenbeck process
        about ``radius`` with stationary sd ``radius_sd_frac * radius`` (a
        fraction, so a 0.5 m circle wanders less than a 2 m one) and
        correlation time ``radius_tau``. 0 (default): the fixed radius.
    radius_tau : float
        Correlation time of the radial wander (s).
    start_offset : float
        Start this far outside the circle (m) and walk in, as the focus runs
        begin (yaw2: 2.9 m for a 1.9 m circle). 0 (default): start on it.
    follow : bool
        Circle the drone where it is: the centre is the drone's position at
        every step (the hovering drone wanders, ``FlightParams.drift_sd``;
        the focus fit's radius and its wander are distances from the drone,
        :func:`catchme.eval.studies.people_fit.fit_focus`). False (default):
        the centre stays where it started.

    The wander options are fitted to the thesis's focus runs by
    :func:`catchme.eval.studies.people_fit.fit_focus` (docs/simulator.md).
    """

    OPTIONS = {"centre": "vec2", "circle_radius": "num", "speed": "num", "angle_deg": "range",
               "reversal_interval": "num", "radius_sd_frac": "num", "radius_tau": "num",
               "start_offset": "num", "follow": "bool"}
    DEFAULTS = {"centre": None, "speed": 2.0, "angle_deg": (0.0, 360.0), "reversal_interval": 4.0,
                "radius_sd_frac": 0.0, "radius_tau": 2.0, "start_offset": 0.0, "follow": False}

    @classmethod
    def build(cls, o, params, scenario, rng, shared):
        """One circler for a run; ``centre`` defaults to the drone's start."""
        ang = math.radians(rng.uniform(*o["angle_deg"]))
        return cls(o["centre"] or scenario.start, o["circle_radius"], o["speed"], ang,
                   o["reversal_interval"], rng, params, scenario.world,
                   radius_sd_frac=o["radius_sd_frac"], radius_tau=o["radius_tau"],
                   start_offset=o["start_offset"], follow=o["follow"])

    def __init__(self, centre, radius, speed, angle, reversal_interval, rng, params, world,
                 radius_sd_frac=0.0, radius_tau=2.0, start_offset=0.0, follow=False):
        c = np.asarray(centre, float)
        start = c + (radius + start_offset) * np.array([math.cos(angle), math.sin(angle)])
        super().__init__(start, angle + math.pi / 2, params, world)
        self.c, self.r, self.v = c, float(radius), float(speed)
        self.sense = 1.0
        self.rng = rng
        self.mean_rev = float(reversal_interval)
        self.next_rev = float(rng.exponential(self.mean_rev))
        self.wander_sd = float(radius_sd_frac) * self.r
        self.tau = max(float(radius_tau), 1e-3)
        self.r_aim, self.t_aim = self.r, 0.0
        self.follow = bool(follow)

    def _aimed_radius(self, t):
        """The radius aimed at, advanced to ``t`` (exact OU update; no draw without wander)."""
        if self.wander_sd > 0.0 and t > self.t_aim:
            a = math.exp(-(t - self.t_aim) / self.tau)
            self.r_aim = self.r + a * (self.r_aim - self.r) + \
                self.wander_sd * math.sqrt(1.0 - a * a) * float(self.rng.standard_normal())
            self.r_aim = max(self.r_aim, 0.5 * self.r)  # never walk into the drone's spot
            self.t_aim = t
        return self.r_aim

    def desired(self, t, drone_xy):
        if self.follow and drone_xy is not None:
            self.c = np.asarray(drone_xy, float)
        if t >= self.next_rev:
            self.sense = -self.sense
            self.next_rev = t + float(self.rng.exponential(self.mean_rev))
        ang = math.atan2(self.y - self.c[1], self.x - self.c[0])
        # Tangent plus a radial correction that holds the radius.
        rad_err = math.hypot(self.x - self.c[0], self.y - self.c[1]) - self._aimed_radius(t)
        return ang + self.sense * (math.pi / 2 + math.atan(2.0 * rad_err)), self.v

    def step(self, t, dt, drone_xy):
        # A reversal is a stop-and-go on the spot, not a U-turn arc.
        want_heading, want_speed = self.desired(t, drone_xy)
        if abs(_wrap(want_heading - self.heading)) > math.pi / 2:
            self.speed -= self.p.accel * dt
            if self.speed <= 0:
                self.speed = 0.0
                self.heading = want_heading
            nx = self.x + self.speed * math.cos(self.heading) * dt
            ny = self.y + self.speed * math.sin(self.heading) * dt
            self.x, self.y = self._respect_walls(nx, ny)
            return
        super().step(t, dt, drone_xy)


class Chaser(Person):
    """Pursue the drone as seen ``reaction`` seconds ago, around walls.

    Parameters
    ----------
    start : sequence of float
        Start (x, y), m.
    mean_speed, peak_speed : float
        Speed profile (m/s): the desired speed is redrawn every
        ``speed_period`` s, uniform in [2 mean - peak, peak] (mean ``mean_speed``).
    speed_period : float
        Seconds between speed redraws; choice.
    t_start : float
        When the chase begins (s).
    rng : numpy.random.Generator
        Source of the speed draws.
    planner : GridPlanner or None
        Shortest paths through free space when the drone is not in sight.
    commit_distance : float
        Within this distance of the drone (as seen) the person commits to a
        straight lunge through where it was, for the time it takes to walk
        twice this distance, then turns and re-acquires: a person cannot
        re-aim at a drone dodging at arm's length (choice; 0 gives a pure
        pursuer that re-aims every step).
    standoff : float
        Within this distance of the drone (as seen) the person closes only in
        bursts: while the current speed draw is below ``mean_speed`` they stand
        facing it, above it they press on (the thesis's chasers hovered about
        1.5 m away and closed in bursts, docs/simulator.md); 0 (the default)
        gives a chaser that always presses on.
    reach : (low, high)
        The closest the person comes (m, centre to the drone as seen): they
        brake to stop there and, within it, stand facing the drone, lunge or
        not. Drawn uniform in
        [low, high] for each approach (each time the drone, as seen, comes
        within :data:`APPROACH` m after being beyond it). The chase logs'
        people never walked into the drone, not even into a still one turning
        in SEARCH (docs/simulator.md). (0, 0) (the default): no limit, the
        chaser walks into the drone.
    at_reach : {"stand", "pass"}
        What the person does at arm's length. "stand" (the default): brake to
        stop there and stand facing the drone. "pass": walk on past it at the
        drawn speed, turned square to it on the side they are already going,
        for the time it takes to walk twice ``commit_distance`` (at least
        1 m; a choice), then re-acquire: the chase logs' people within 1 m of the
        drone moved at a median 0.56-0.75 m/s and were slower than 0.1 m/s
        in 0-2.9 % of that time, also beside a drone turning still in SEARCH
        (general1 at 4.7-6.5 s; docs/simulator.md).
    hold_off : {"stand", "circle"}
        What the person does within ``standoff`` while the speed draw is
        below ``mean_speed``. "stand" (the default): stand facing the drone.
        "circle": walk around it at the drawn speed, square to it, the way
        they are already turning (a choice: the logs do not resolve how
        people hold off).
    """

    OPTIONS = {"start": "vec2", "mean_speed": "num", "peak_speed": "num", "speed_period": "num",
               "t_start": "range", "commit_distance": "num", "standoff": "num", "reach": "range",
               "at_reach": "text", "hold_off": "text"}
    DEFAULTS = {"mean_speed": 1.5, "peak_speed": 2.0, "speed_period": 2.0, "t_start": (0.0, 0.0),
                "commit_distance": 1.0, "standoff": 0.0, "reach": (0.0, 0.0), "at_reach": "stand",
                "hold_off": "stand"}
    MODES = {"at_reach": ("stand", "pass"), "hold_off": ("stand", "circle")}
    #: An approach starts when the drone, as seen, comes within this distance (m).
    APPROACH = 1.0

    @classmethod
    def build(cls, o, params, scenario, rng, shared):
        """One chaser for a run; all chasers of a run share one planner (built for the first)."""
        if "grid_planner" not in shared:
            shared["grid_planner"] = GridPlanner(scenario.world, clearance=params.radius + 0.05)
        return cls(o["start"], o["mean_speed"], o["peak_speed"], o["speed_period"],
                   rng.uniform(*o["t_start"]), rng, params, scenario.world, shared["grid_planner"],
                   o["commit_distance"], o["standoff"], reach=o["reach"], at_reach=o["at_reach"],
                   hold_off=o["hold_off"])

    @classmethod
    def check_options(cls, options):
        """Refuse an unknown ``at_reach`` or ``hold_off`` at load time."""
        for key, allowed in cls.MODES.items():
            v = options.get(key, cls.DEFAULTS[key])
            if v not in allowed:
                raise ValueError(f"{key} = {v!r}: expected one of {', '.join(allowed)}")

    def __init__(self, start, mean_speed, peak_speed, speed_period, t_start, rng,
                 params, world, planner: GridPlanner | None, commit_distance: float = 1.0,
                 standoff: float = 0.0, reach=(0.0, 0.0), at_reach: str = "stand", hold_off: str = "stand"):
        super().__init__(start, 0.0, params, world)
        self.mean, self.peak = float(mean_speed), float(max(peak_speed, mean_speed))
        self.period = float(speed_period)
        self.t_start = float(t_start)
        self.rng = rng
        self.planner = planner
        self.history: list[tuple[float, float, float]] = []
        self.next_draw = 0.0
        self.v = self.mean
        self.wp, self.replan_at = None, 0.0
        self.commit_distance = float(commit_distance)
        self.standoff = float(standoff)
        self.commit_heading, self.commit_until = 0.0, -1.0
        self.reach_range = (float(reach[0]), float(reach[1]))
        self.reach, self.approaching = self.reach_range[0], False
        self.passes = at_reach == "pass"
        self.circles = hold_off == "circle"

    def _square(self, bearing: float) -> float:
        """The heading square to the drone at ``bearing``, on the side the person is already going."""
        return bearing + math.copysign(math.pi / 2, _wrap(self.heading - bearing) or 1.0)

    def desired(self, t, drone_xy):
        hist = self.history
        hist.append((t, drone_xy[0], drone_xy[1]))
        # What the person reacts to: the drone as it was `reaction` ago.
        since = t - self.p.reaction
        while len(hist) > 1 and hist[1][0] <= since:
            hist.pop(0)
        _, gx, gy = hist[0]
        if t >= self.next_draw:
            lo = max(2 * self.mean - self.peak, 0.0)
            self.v = float(self.rng.uniform(lo, self.peak))
            self.next_draw = t + self.period
        if t < self.t_start:
            return self.heading, 0.0
        x, y = self.x, self.y  # not moved here: step() moves the person
        goal = (gx, gy)
        dist = math.hypot(gx - x, gy - y)
        if self.reach_range[1] > 0.0:
            if dist < self.APPROACH and not self.approaching:
                lo, hi = self.reach_range
                # A draw only where there is a range: a fixed reach keeps the stream.
                self.reach = float(self.rng.uniform(lo, hi)) if hi > lo else lo
            self.approaching = dist < self.APPROACH
            if self.passes:
                if t < self.commit_until:
                    return self.commit_heading, self.v  # walking on past it
                b = math.atan2(gy - y, gx - x)
                if dist < self.reach:
                    self.commit_heading = self._square(b)
                    self.commit_until = t + max(2 * self.commit_distance, 1.0) / max(self.v, 0.1)
                    return self.commit_heading, self.v
                if dist < self.APPROACH and not crosses(x, y, gx, gy, self.segs):
                    return b, self.v  # straight at it, no lunge: the pass is the lunge
            else:
                if dist < self.reach:
                    self.commit_until = -1.0
                    return math.atan2(gy - y, gx - x), 0.0  # at arm's length, facing it
                # Brake so as to stop at arm's length (v = sqrt(2 a d)), lunge or not.
                cap = math.sqrt(2.0 * self.p.accel * (dist - self.reach))
                if cap < self.v:
                    return (self.commit_heading if t < self.commit_until else math.atan2(gy - y, gx - x)), cap
        if t < self.commit_until:
            return self.commit_heading, self.v
        if dist < self.commit_distance and not crosses(x, y, gx, gy, self.segs):
            self.commit_heading = math.atan2(gy - y, gx - x)
            self.commit_until = t + 2 * self.commit_distance / max(self.v, 0.1)
            return self.commit_heading, self.v
        if dist < self.standoff and self.v < self.mean and not crosses(x, y, gx, gy, self.segs):
            b = math.atan2(gy - y, gx - x)
            if self.circles:
                return self._square(b), self.v  # holding off, walking round it
            return b, 0.0  # holding off, facing the drone
        if self.planner is not None and t >= self.replan_at:
            # Re-plan at 10 Hz (a choice): people do not re-think every 10 ms.
            blocked = crosses(x, y, goal[0], goal[1], self.segs)
            self.wp = self.planner.waypoint(self.xy, goal) if blocked else None
            self.replan_at = t + 0.1
        if self.wp is not None:
            goal = self.wp
        return math.atan2(goal[1] - y, goal[0] - x), self.v




def run_in_speed(walker: "Approach", run_in, dt: float = 0.01, t_max: float = 30.0) -> float:
    """The walker's mean speed (m/s) from ``far`` to ``near`` metres before its
    target, ``run_in = (far, near)``, walking alone (no drone in its way):
    the stretch's length over the time it took. NaN if it never gets that near."""
    far, near = float(run_in[0]), float(run_in[1])
    u = np.array([math.cos(walker.dir), math.sin(walker.dir)])
    t, t_far = walker.t_start, None
    left = float(np.dot(walker.target - walker.xy, u))
    while t < walker.t_start + t_max:
        before = left
        walker.step(t, dt, None)
        t += dt
        left = float(np.dot(walker.target - walker.xy, u))
        # Crossing times interpolated within the step (the step is 10 ms).
        if t_far is None and left <= far < before:
            t_far = t - dt * (far - left) / (before - left)
        if left <= near < before:
            t_near = t - dt * (near - left) / (before - left)
            return (far - near) / (t_near - t_far) if t_far is not None and t_near > t_far else math.nan
        if walker.speed == 0.0 and t > walker.t_start + 1.0:
            return math.nan
    return math.nan


_PEAKS: dict = {}


def run_in_peak(start, target, speed, run_in, through, params, world, *, ramp_time=0.0,
                peak_margin=0.0, brake_time=0.0, stop_offset=0.0, tol: float = 1e-3) -> float:
    """The peak speed (m/s) at which an :class:`Approach` walker's run-in speed
    (:func:`run_in_speed`) is ``speed``: bisection on the walker's own
    kinematics (deterministic; memoised per walker and room).

    Raises
    ------
    ValueError
        ``run_in`` is not ``far > near >= 0``, or no peak up to four times
        ``speed`` reaches it (a run-up too short for that speed).
    """
    far, near = float(run_in[0]), float(run_in[1])
    if not far > near >= 0.0:
        raise ValueError(f"run_in = [{far:g}, {near:g}]: give [far, near] with far > near >= 0 (m before the target)")
    length = float(np.hypot(*np.subtract(target, start)))
    if far >= length:
        raise ValueError(f"run_in starts {far:g} m before the target, but the walk is only {length:.2f} m long")
    if speed <= 0:
        return float(speed)
    key = (tuple(map(float, start)), tuple(map(float, target)), float(speed), far, near, bool(through), params,
           world.seg.tobytes(), float(ramp_time), float(peak_margin), float(brake_time), float(stop_offset))
    if key in _PEAKS:
        return _PEAKS[key]

    def measure(peak):
        w = Approach(start, target, peak, 0.0, through, params, world, ramp_time=ramp_time,
                     brake_time=brake_time, stop_offset=stop_offset, peak_margin=peak_margin)
        v = run_in_speed(w, (far, near))
        return -math.inf if math.isnan(v) else v

    lo, hi = float(speed), 4.0 * float(speed)
    if measure(hi) < speed:
        raise ValueError(f"no peak speed up to {hi:.2f} m/s gives a {speed:g} m/s run-in over "
                         f"[{far:g}, {near:g}] m: lengthen the run-up (start) or lower the speed")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if measure(mid) < speed:
            lo = mid
        else:
            hi = mid
    _PEAKS[key] = hi
    return hi


def _free_ahead(world: World, xy, heading):
    """Floor-plan distance from ``xy`` along ``heading`` to the first wall (m)."""
    seg = world.seg
    if not len(seg):
        return math.inf
    d = np.array([math.cos(heading), math.sin(heading)])
    p = seg[:, 0]
    e = seg[:, 1] - p
    den = d[0] * e[:, 1] - d[1] * e[:, 0]
    w = p - np.asarray(xy, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
        s = (w[:, 0] * d[1] - w[:, 1] * d[0]) / den
    u = np.where((u > 0) & (s >= 0) & (s <= 1), u, np.inf)
    return float(u.min())


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi
