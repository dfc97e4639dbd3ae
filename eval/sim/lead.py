"""A chaser that leads its aim: it runs at where the drone will be, not where it is.

The shipped ``chase`` behaviour aims at the drone as seen ``reaction``
seconds ago. This one aims ahead of it along the drone's seen velocity, by
the time the person needs to get there (capped by ``lead_max``), the way a
person intercepts a ball. Against an escaping drone it cuts corners and
drives the drone into walls it is fleeing along (issue 13: the MPC's wall
crashes were most frequent against such a pursuer). Everything else (speed
draws, lunge, standoff, path planning around walls) is the shipped chaser's.
Registered as ``lead-chase``; scenario files name it
``behaviour = "catchme.eval.sim.lead:LeadChaser"`` (or ``"lead-chase"`` once this
module is imported).
"""
from __future__ import annotations

import math

from catchme.eval.sim.people import Chaser
from catchme.eval.sim.world import crosses


class LeadChaser(Chaser):
    """:class:`~catchme.eval.sim.people.Chaser` aiming at the drone's predicted position.

    Extra options
    -------------
    lead_max : float
        Longest look-ahead (s); 0 gives the shipped chaser.
    velocity_window : float
        Time over which the drone's velocity is estimated from its positions (s).

    The aim ``p + v min(|p - x| / speed, lead_max)`` (``p``, ``v`` the drone's
    position and velocity, ``x`` the person) is what the shipped chaser then
    sees ``reaction`` later; an aim across a wall from the drone falls back to
    the drone itself (a person does not aim through a wall).
    """

    OPTIONS = {**Chaser.OPTIONS, "lead_max": "num", "velocity_window": "num"}
    DEFAULTS = {**Chaser.DEFAULTS, "lead_max": 1.0, "velocity_window": 0.2}

    @classmethod
    def build(cls, o, params, scenario, rng, shared):
        """One leading chaser for a run (the shipped chaser's build, plus the lead)."""
        p = super().build(o, params, scenario, rng, shared)
        p.lead_max, p.window = float(o["lead_max"]), max(float(o["velocity_window"]), 1e-3)
        p.seen: list[tuple[float, float, float]] = []
        return p

    def desired(self, t, drone_xy):
        seen = self.seen
        seen.append((t, float(drone_xy[0]), float(drone_xy[1])))
        while len(seen) > 2 and seen[1][0] <= t - self.window:
            seen.pop(0)
        t0, x0, y0 = seen[0]
        aim = drone_xy
        if t - t0 > 1e-6 and self.lead_max > 0:
            vx, vy = (drone_xy[0] - x0) / (t - t0), (drone_xy[1] - y0) / (t - t0)
            dist = math.hypot(drone_xy[0] - self.x, drone_xy[1] - self.y)
            lead = min(dist / max(self.v, 0.3), self.lead_max)
            ax, ay = drone_xy[0] + vx * lead, drone_xy[1] + vy * lead
            if not crosses(drone_xy[0], drone_xy[1], ax, ay, self.segs):
                aim = (ax, ay)
        return super().desired(t, aim)
