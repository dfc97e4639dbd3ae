"""``catchme demo``: step a policy through a built-in synthetic scene and show
what it decides frame by frame.

The scene is the thesis's first avoidance test: a 7 x 7 m room, the drone
hovering at its centre, a person (a 0.22 m cylinder) walking at it and stopping
where the drone started. The drone's motion is an ideal
first-order follower of the command (no flight model: that is the simulator's).
"""
from __future__ import annotations

import math

from catchme.eval.cli.validators import duration, positive_float

#: The policy's variants (``policy.Variant``), spelt out so that ``--help``
#: need not import the policy (numpy); tests/test_cli.py checks they agree.
VARIANTS = ("full", "search", "focus", "avoid")


def run_demo(variant: str = "full", speed: float = 1.5, duration: float = 6.0, start_distance: float = 3.0,
             bearing_deg: float = 30.0, tau: float = 0.3):
    """Run the demo scene; returns a list of per-frame dicts.

    Parameters
    ----------
    variant : str
        Policy variant (full, search, focus, avoid).
    speed : float
        The person's walking speed (m/s).
    duration : float
        Length of the scene (s).
    start_distance, bearing_deg : float
        Where the person starts relative to the drone (m, deg CCW from its front).
    tau : float
        Time constant of the ideal velocity/yaw-rate follower (s).
    """
    import numpy as np

    from catchme.eval.studies.scenes import PERSON_R
    from catchme.eval.studies.synthetic import render
    from catchme.policy import HeuristicPolicy, Variant
    from catchme.policy.frames import FRAME_PERIOD

    policy = HeuristicPolicy(variant=Variant(variant))
    drone = np.array([3.5, 3.5])
    vel = np.zeros(2)
    yaw, yaw_rate = 0.0, 0.0
    b = math.radians(bearing_deg)
    goal = drone.copy()
    person = drone + start_distance * np.array([math.cos(b), math.sin(b)])
    rows = []
    n = max(1, int(round(duration / FRAME_PERIOD)))  # at least one frame to show
    for k in range(n):
        t = k * FRAME_PERIOD
        frames = render(drone, yaw, people=[(person[0], person[1], PERSON_R)])
        cmd = policy.step(frames, yaw, t)
        diag = policy.diagnostics()
        sep = float(np.hypot(*(person - drone)) - PERSON_R)
        rows.append({"t": t, "state": diag["state"], "moving_sensor": diag["moving_sensor"],
                     "max_poc": diag["max_poc"], "segment": diag["segment"], "vx": cmd.vx, "vy": cmd.vy,
                     "yaw_rate": cmd.yaw_rate, "separation": sep})
        if sep <= 0.05:
            rows[-1]["event"] = "caught"
            break
        # ideal follower of the body-frame command
        c, s = math.cos(yaw), math.sin(yaw)
        v_world = np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy])
        a = FRAME_PERIOD / tau
        vel += a * (v_world - vel)
        yaw_rate += a * (cmd.yaw_rate - yaw_rate)
        drone = np.clip(drone + vel * FRAME_PERIOD, 0.1, 6.9)
        yaw += yaw_rate * FRAME_PERIOD
        to_goal = goal - person
        dist = np.hypot(*to_goal)
        if dist > 1e-9:
            person = person + min(speed * FRAME_PERIOD, dist) * to_goal / dist
    return rows


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def main(args) -> int:
    rows = run_demo(args.variant, args.speed, args.duration)
    print(f"catchme demo: variant={args.variant}, person walks at {args.speed} m/s from 3 m to the drone's start and stops")
    print(f"{'t[s]':>5} {'state':>6} {'msens':>5} {'maxPoC':>6} {'seg':>3} {'vx':>6} {'vy':>6} "
          f"{'yawrate':>8} {'sep[m]':>6}")
    for r in rows:
        print(f"{r['t']:5.2f} {r['state']:>6} {_fmt(r['moving_sensor'], 'd'):>5} {_fmt(r['max_poc'], '.2f'):>6} "
              f"{_fmt(r['segment'], 'd'):>3} {r['vx']:6.2f} {r['vy']:6.2f} {math.degrees(r['yaw_rate']):7.1f}° "
              f"{r['separation']:6.2f}" + (f"  {r['event']}" if "event" in r else ""))
    caught = any("event" in r for r in rows)
    print("outcome:", "caught" if caught else f"escaped ({rows[-1]['t']:.1f} s, min separation "
          f"{min(r['separation'] for r in rows):.2f} m)")
    return 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="step the heuristic through a built-in synthetic scene, frame by frame")
    p.add_argument("--variant", default="full", choices=VARIANTS, help="policy variant")
    p.add_argument("--speed", type=positive_float, default=1.5, help="person's speed, m/s > 0 (default 1.5)")
    p.add_argument("--duration", type=duration, default=6.0, help="scene length, s > 0 (default 6)")
    p.set_defaults(func=main)
