"""Synthetic closed-loop scenes for the MPC and the heuristic: a person
circling the drone (focus) and a person walking at it (approach).

The drone is an ideal first-order follower of the command (tau_v 0.28 s,
tau_yaw 0.17 s), rendered with :func:`catchme.eval.studies.synthetic.render`; no flight model
(that is the simulator's, ``catchme.eval.sim``). The MPC tests, the golden file and
``catchme bench mpc`` (whose QP instances are these scenes' frames) share them.
"""
from __future__ import annotations

import math

import numpy as np

from catchme.eval.studies.synthetic import render
from catchme.policy.frames import FRAME_PERIOD as DT
from catchme.policy.frames import HALF_FOV, SENSOR_ANGLES

#: Radius (m) of the synthetic scenes' person: their own, 1 cm wider than the
#: simulator's (``catchme.eval.sim.people.PERSON_RADIUS``, 0.21 m); the MPC's
#: golden run and the scene tests were recorded with it.
PERSON_R = 0.22


def circling(t, radius, speed=2.0, reversals=(2.6, 3.6, 4.3, 5.5, 6.2), centre=(3.5, 3.5), start=1.2,
             approach_from=2.5):
    """Position of a person who walks in from ``approach_from`` m in front of
    ``centre`` (so the drone detects it), reaches ``radius`` at ``start`` and
    then circles at ``speed``, reversing at the given times."""
    c = np.array(centre, float)
    if t <= start:
        d = approach_from + (radius - approach_from) * t / start
        return c + np.array([d, 0.0])
    w = speed / radius
    ang, last, sign = 0.0, start, 1.0
    for tr in reversals:
        if t <= tr:
            break
        ang += sign * w * (tr - last)
        last, sign = tr, -sign
    ang += sign * w * (t - last)
    return c + radius * np.array([math.cos(ang), math.sin(ang)])


def focus_scene(policy, radius, duration=7.0, translate=False, tau_yaw=0.17, tau_v=0.28):
    """Run a policy against a circling person; returns a dict of per-frame arrays.

    ``in_view`` is True when the policy is in FOCUS and the person's centre is
    within the half field of view (22.5 deg) of the moving-object sensor's axis.
    """
    drone = np.array([3.5, 3.5])
    vel = np.zeros(2)
    yaw, rate = 0.0, 0.0
    in_view, focus, cmds = [], [], []
    for k in range(int(round(duration / DT))):
        t = k * DT
        person = circling(t, radius)
        frames = render(drone, yaw, people=[(person[0], person[1], PERSON_R)])
        cmd = policy.step(frames, yaw, t)
        cmds.append(cmd.as_array())
        ms = policy.perceiver.moving_sensor
        f = ms is not None
        rel = person - drone
        err = (math.atan2(rel[1], rel[0]) - yaw - (SENSOR_ANGLES[ms] if f else 0.0) + math.pi) % (2 * math.pi) - math.pi
        focus.append(f)
        in_view.append(f and abs(err) < HALF_FOV)
        a_y, a_v = math.exp(-DT / tau_yaw), math.exp(-DT / tau_v)
        rate = a_y * rate + (1 - a_y) * cmd.yaw_rate
        yaw += rate * DT
        if translate:
            c, s = math.cos(yaw), math.sin(yaw)
            vel = a_v * vel + (1 - a_v) * np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy])
            drone = drone + vel * DT
    return {"in_view": np.array(in_view), "focus": np.array(focus), "cmds": np.array(cmds)}


def in_view_fraction(run) -> float:
    """Fraction of frames in view from the first detection on."""
    f = np.flatnonzero(run["focus"])
    if f.size == 0:
        return 0.0
    return float(run["in_view"][f[0]:].mean())


def approach_scene(policy, speed=2.0, duration=5.0, start=(6.0, 3.5), tau_v=0.28, tau_yaw=0.17, room=(7.0, 7.0)):
    """A person walks at the drone's start point from ``start`` and stops there.

    Returns per-frame drone position, yaw, person position, separation and commands.
    """
    drone = np.array([3.5, 3.5])
    goal = drone.copy()
    person = np.array(start, float)
    vel = np.zeros(2)
    yaw, rate = 0.0, 0.0
    out = {"drone": [], "yaw": [], "person": [], "sep": [], "cmds": []}
    for k in range(int(round(duration / DT))):
        t = k * DT
        frames = render(drone, yaw, room=room, people=[(person[0], person[1], PERSON_R)])
        cmd = policy.step(frames, yaw, t)
        for key, val in (("drone", drone.copy()), ("yaw", yaw), ("person", person.copy()),
                         ("sep", float(np.hypot(*(person - drone)) - PERSON_R)), ("cmds", cmd.as_array())):
            out[key].append(val)
        a_y, a_v = math.exp(-DT / tau_yaw), math.exp(-DT / tau_v)
        rate = a_y * rate + (1 - a_y) * cmd.yaw_rate
        yaw += rate * DT
        c, s = math.cos(yaw), math.sin(yaw)
        vel = a_v * vel + (1 - a_v) * np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy])
        drone = drone + vel * DT
        d = goal - person
        if np.hypot(*d) > 1e-9:
            person = person + d / np.hypot(*d) * min(speed * DT, np.hypot(*d))
    return {k: np.array(v) for k, v in out.items()}
