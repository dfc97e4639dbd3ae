"""The shipped chasers stepped in C (peoplestep.c) along a stretch the compiled
flight loop flew.

A run's people step in C when they are all :class:`~catchme.eval.sim.people.Chaser`
(the class itself: a subclass, a plug-in, a walker or a circler steps in
Python) and the library builds here and its ``hypot`` is this interpreter's
``math.hypot`` (:func:`catchme.eval.sim.native.people_library`). Their state
is copied into C when the run starts and stays there: the Person objects are
left as built, and the run's record (the people's log, the frames, the
outcome) is the same as the Python steps give, to the last bit
(tests/test_sim_people_native.py). The random draws (``rng.uniform``) and the
planner's waypoints are Python, called back from C in the order the Python
makes them.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

from catchme.eval.sim import native as _native
from catchme.eval.sim.body import BodyKind
from catchme.eval.sim.people import Chaser


def eligible(people) -> bool:
    """Whether these people step in C: all plain chasers of one room."""
    return bool(people) and all(type(p) is Chaser for p in people) and \
        all(p.segs == people[0].segs for p in people)


def _person(p: Chaser, capture: float, dt: float) -> tuple:
    """peoplestep.c's ``pp_person`` of chaser ``p`` and its history ring's arrays."""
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
    s.mean, s.peak, s.period, s.t_start, s.next_draw, s.v = p.mean, p.peak, p.period, p.t_start, p.next_draw, p.v
    s.has_wp = int(p.wp is not None)
    if p.wp is not None:
        s.wp_x, s.wp_y = float(p.wp[0]), float(p.wp[1])
    s.replan_at, s.commit_distance, s.standoff = p.replan_at, p.commit_distance, p.standoff
    s.commit_heading, s.commit_until = p.commit_heading, p.commit_until
    s.reach_lo, s.reach_hi = p.reach_range
    s.reach, s.approaching, s.approach = p.reach, int(p.approaching), float(p.APPROACH)
    s.passes, s.circles, s.has_planner = int(p.passes), int(p.circles), int(p.planner is not None)
    s.capture = capture
    # The history holds the looks of the last `reaction` seconds and one more:
    # one a physics step, so this many never fill the ring.
    size = len(p.history) + int(math.ceil(q.reaction / dt)) + 8
    ring = np.zeros((3, size))
    for i, row in enumerate(p.history):
        ring[:, i] = row
    s.h_cap, s.h_head, s.h_len = size, 0, len(p.history)
    s.ht, s.hx, s.hy = (ring[i].ctypes.data for i in range(3))
    return s, ring


class CompiledPeople:
    """A run's chasers in C: :meth:`parts` for a capture, :meth:`run` for a
    stretch's steps (see peoplestep.c's ``pp_run``).

    Parameters
    ----------
    people : list of Chaser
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
        made = [_person(p, float(c), dt) for p, c in zip(people, capture)]
        self._rings = [r for _, r in made]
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
        and the next capture's index in ``caps``."""
        self._ci.value = ci
        nc = self.lib.pp_run(self._p, k, steps, pose.ctypes.data, flags.ctypes.data, caps.ctypes.data,
                             ctypes.addressof(self._ci))
        self._check()
        grabs = [(int(self.cap_steps[c]), self.parts_buf[c].copy()) for c in range(nc)]
        return grabs, self._ci.value
