"""The shipped people stepped in C (peoplestep.c) along a stretch the compiled
flight loop flew.

A run's people step in C when each is a :class:`~catchme.eval.sim.people.Chaser`,
:class:`~catchme.eval.sim.people.Approach` or :class:`~catchme.eval.sim.people.Circle`
(the classes themselves: a subclass or a plug-in steps in Python), with
chasers and a circler not in one run and one circler at most (their draws
share the run's generator: the chasers' follow the drone, a circler's the
clock), and the library builds here, its ``hypot`` is this interpreter's
``math.hypot`` and, for walkers, its two-term dot product numpy's ``np.dot``
(:func:`catchme.eval.sim.native.people_library`). Their state is copied into
C when the run starts and stays there: the Person objects are left as built,
and the run's record (the people's log, the frames, the outcome) is the one
the Python steps give, to the last bit (tests/test_sim_people_native.py).
The chasers' draws (``rng.uniform``) and the planner's waypoints are Python,
called back from C in the order the Python makes them; a circler's are drawn
before the run (:func:`_circle_draws`).
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from catchme.eval.sim import native as _native
from catchme.eval.sim.body import BodyKind
from catchme.eval.sim.people import Approach, Chaser, Circle

_KINDS = {Chaser: 0, Approach: 1, Circle: 2}  # peoplestep.c's CHASER, APPROACH, CIRCLE


def eligible(people, lib=None) -> bool:
    """Whether these people step in C (see module docstring); ``lib``: the
    loaded library, whose dot product's check decides for walkers (None
    where it does not load: then nothing steps in C, whatever this says)."""
    if not people or any(type(p) not in _KINDS for p in people):
        return False
    kinds = [type(p) for p in people]
    if kinds.count(Circle) > 1 or (Circle in kinds and Chaser in kinds):
        return False
    if Approach in kinds and lib is not None and not lib.dot_agrees:
        return False
    return all(p.segs == people[0].segs for p in people)


def _circle_draws(c: Circle, dt: float, n: int) -> tuple:
    """The exponentials and normals circler ``c`` draws in a run of ``n``
    steps, in the order :meth:`Circle.desired` draws them from its
    generator: at a step whose time reaches the next reversal, an
    exponential (the next reversal's interval); then, at every step whose
    time is past the last aimed radius's (every step after the first), a
    normal (the radius's wander, when it wanders). Both follow the clock."""
    exps, norms = [], []
    next_rev = c.next_rev
    first = n  # the first step that draws a normal
    if c.wander_sd > 0.0:
        first = 0
        while first < n and not (first * dt > c.t_aim):
            first += 1
    j = 0
    while j < n:
        k = _step_reaching(j, n, dt, next_rev)  # the next reversal's step
        if k - max(j, first) > 0:  # the normals of steps j .. k - 1
            norms.append(c.rng.standard_normal(k - max(j, first)))
        if k >= n:
            break
        e = float(c.rng.exponential(c.mean_rev))  # step k: its reversal first, its normal with the next stretch
        exps.append(e)
        next_rev = k * dt + e
        j = k  # (an interval of exactly 0.0, which the generator does not give, would reverse twice at k)
        if not next_rev > k * dt:
            next_rev = math.nextafter(k * dt, math.inf)
    return np.array(exps, float), (np.concatenate(norms) if norms else np.zeros(0))


def _step_reaching(j: int, n: int, dt: float, when: float) -> int:
    """The first step k >= j with ``k * dt >= when`` (the Python's test), else n."""
    if when == math.inf or when != when:
        return n
    k = j if when == -math.inf else max(j, min(n, int(when / dt) - 2))  # a step or two short of it
    while k < n and not (k * dt >= when):
        k += 1
    return k


def _person(p, capture: float, dt: float, n: int) -> tuple:
    """peoplestep.c's ``pp_person`` of person ``p`` (a chaser, walker or
    circler) and the arrays it points into (a chaser's history ring, a
    circler's draws)."""
    s = _native.Person()
    s.x, s.y, s.heading, s.speed = p.x, p.y, p.heading, p.speed
    s.gait_x, s.gait_y, s.gait_phase = p._gait
    s.clear_x, s.clear_y, s.clear = p._clear
    q, b = p.p, p.p.body
    s.radius, s.height, s.accel, s.turn_rate, s.reaction = q.radius, q.height, q.accel, q.turn_rate, q.reaction
    s.walker = int(b.kind is BodyKind.WALKER)
    for name in ("torso_radius", "hip", "knee", "leg_radius", "leg_apart", "arm_radius", "arm_apart", "arm_low",
                 "shoulder", "arm_swing", "step_length"):
        setattr(s, name, getattr(b, name))
    s.kind, s.capture, s.v = _KINDS[type(p)], capture, p.v
    keep = []  # arrays the struct points into
    if type(p) is Chaser:
        s.mean, s.peak, s.period, s.t_start, s.next_draw = p.mean, p.peak, p.period, p.t_start, p.next_draw
        s.has_wp = int(p.wp is not None)
        if p.wp is not None:
            s.wp_x, s.wp_y = float(p.wp[0]), float(p.wp[1])
        s.replan_at, s.commit_distance, s.standoff = p.replan_at, p.commit_distance, p.standoff
        s.commit_heading, s.commit_until = p.commit_heading, p.commit_until
        s.reach_lo, s.reach_hi = p.reach_range
        s.reach, s.approaching, s.approach = p.reach, int(p.approaching), float(p.APPROACH)
        s.passes, s.circles, s.has_planner = int(p.passes), int(p.circles), int(p.planner is not None)
        # The history holds the looks of the last `reaction` seconds and one more:
        # one a physics step, so this many never fill the ring.
        size = len(p.history) + int(math.ceil(q.reaction / dt)) + 8
        ring = np.zeros((3, size))
        for i, row in enumerate(p.history):
            ring[:, i] = row
        s.h_cap, s.h_head, s.h_len = size, 0, len(p.history)
        s.ht, s.hx, s.hy = (ring[i].ctypes.data for i in range(3))
        keep.append(ring)
    elif type(p) is Approach:
        s.target_x, s.target_y = float(p.target[0]), float(p.target[1])
        s.t_start, s.dir, s.ramp_time, s.brake = p.t_start, p.dir, p.ramp_time, p.brake
        s.stop_offset, s.aim_until, s.through = p.stop_offset, p.aim_until, int(p.through)
    else:
        s.cx, s.cy, s.circle_r, s.sense = float(p.c[0]), float(p.c[1]), p.r, p.sense
        s.mean_rev, s.next_rev, s.wander_sd, s.tau = p.mean_rev, p.next_rev, p.wander_sd, p.tau
        s.r_aim, s.t_aim, s.follow = p.r_aim, p.t_aim, int(p.follow)
        exps, norms = _circle_draws(p, dt, n)
        s.exps, s.n_exp, s.norms, s.n_norm = exps.ctypes.data, len(exps), norms.ctypes.data, len(norms)
        keep += [exps, norms]
    return s, keep


class CompiledPeople:
    """A run's people in C: :meth:`parts` for a capture, :meth:`run` for a
    stretch's steps (see peoplestep.c's ``pp_run``).

    Parameters
    ----------
    people : list of Chaser, Approach or Circle
        As built for the run (:func:`eligible`).
    capture : list of float
        Each person's catch distance (the runner's ``cap``).
    dt : float
        Physics step (s).
    n : int
        The run's steps.
    stop_on_crash : bool
        As :func:`catchme.eval.sim.runner.run_episode`.
    longest : int
        The most steps a stretch has (the captures' buffer).
    """

    def __init__(self, people, capture, dt: float, n: int, stop_on_crash: bool, longest: int):
        self.lib = _native.people_library()
        self.people = people
        made = [_person(p, float(c), dt, n) for p, c in zip(people, capture)]
        self._keep = [k for _, k in made]  # the arrays the structs point into
        self._structs = (_native.Person * len(people))(*(s for s, _ in made))
        self.n_parts = sum(9 if p.p.body.kind is BodyKind.WALKER else 1 for p in people)  # body.parts' rows
        self.walls = np.ascontiguousarray(np.asarray(people[0].segs, float).reshape(-1, 4))
        self.ppl = np.zeros((n, len(people), 2))
        self.parts_buf = np.zeros((max(longest, 1), self.n_parts, 5))
        self.cap_steps = np.zeros(max(longest, 1), np.int32)
        self.errors: list = []
        self._uniform = _native.UNIFORM(self._draw)
        self._waypoint = _native.WAYPOINT(self._plan)
        q = self.params = _native.PeopleParams()
        q.dt, q.min_sep = dt, math.inf
        q.n_people, q.n_walls, q.n_parts, q.stop_on_crash = len(people), len(self.walls), self.n_parts, int(stop_on_crash)
        q.walls, q.people = self.walls.ctypes.data, self._structs
        q.uniform, q.waypoint = self._uniform, self._waypoint
        q.ppl, q.parts, q.cap_steps = self.ppl.ctypes.data, self.parts_buf.ctypes.data, self.cap_steps.ctypes.data
        self._p = ctypes.byref(q)
        self._ci = ctypes.c_int32(0)
        self._args = None

    def _draw(self, i, lo, hi):
        try:
            return float(self.people[i].rng.uniform(lo, hi))
        except BaseException as e:  # raised again after the C returns
            self.errors.append(e)
            return math.nan

    def _plan(self, i, x, y, gx, gy, out):
        try:
            w = self.people[i].planner.waypoint((x, y), (gx, gy))
            if w is None:
                return 0
            out[0], out[1] = float(w[0]), float(w[1])
            return 1
        except BaseException as e:
            self.errors.append(e)
            return 0

    def _check(self):
        if self.errors:
            raise self.errors[0]
        if self.params.error:
            raise RuntimeError("peoplestep.c: a chaser's history ring filled up")

    def parts(self) -> np.ndarray:
        """The people's body parts now (``np.concatenate([p.parts() ...])``)."""
        out = np.empty((self.n_parts, 5))
        self.lib.pp_parts(self._p, out.ctypes.data)
        return out

    def run(self, k: int, steps: int, pose: np.ndarray, flags: np.ndarray, caps: np.ndarray, ci: int):
        """Steps ``k .. k + steps - 1``: returns the captures' (step, parts)
        and the next capture's index in ``caps``. ``pose``, ``flags`` and
        ``caps`` are the run's arrays, the same at every call."""
        args = self._args
        if args is None or args[0] is not pose:  # their addresses, once a run
            args = self._args = (pose, pose.ctypes.data, flags.ctypes.data, caps.ctypes.data,
                                 ctypes.addressof(self._ci), (flags, caps))
        self._ci.value = ci
        nc = self.lib.pp_run(self._p, k, steps, args[1], args[2], args[3], args[4])
        if self.errors or self.params.error:
            self._check()
        if not nc:
            return (), self._ci.value
        cap_steps, parts = self.cap_steps.tolist(), self.parts_buf
        return [(cap_steps[c], parts[c].copy()) for c in range(nc)], self._ci.value
