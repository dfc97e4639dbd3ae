"""A minimal, noise-free synthetic scene for the demo and the policy's tests:
a rectangular room, vertical cylinders for people, one ray per zone centre.

The full sensor model (sub-rays, noise, range limits, latency) is the
simulator's (``catchme.eval.sim``); this one only has to be exact and small.
"""
from __future__ import annotations

import numpy as np

from catchme.policy.frames import COLUMN_ANGLES, ROW_ANGLES, SENSOR_ANGLES

MAX_RANGE = 4.0


def _ray_cylinder(o, d, c, r):
    """Distance along unit 2-D rays d (n, 2) from o to a circle (c, r); inf if missed."""
    oc = o - c
    b = d @ oc
    disc = b * b - (oc @ oc - r * r)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def render(drone_xy, yaw, room=(7.0, 7.0), people=(), hover=1.0, ceiling=3.0, max_range=MAX_RANGE):
    """Slant ranges of every zone's centre ray, shape (4, 8, 8), NaN beyond range.

    Parameters
    ----------
    drone_xy : (2,) array_like
        Drone position (m); the room spans ``[0, w] x [0, h]``.
    yaw : float
        Drone yaw (rad, CCW).
    room : (float, float)
        Room width and depth (m).
    people : sequence of (x, y, radius)
        Vertical cylinders, floor to above the drone.
    hover, ceiling : float
        Drone height and ceiling height (m).
    """
    o = np.asarray(drone_xy, float)
    az = yaw + SENSOR_ANGLES[:, None] + COLUMN_ANGLES[None, :]  # (4, 8)
    d = np.stack([np.cos(az), np.sin(az)], axis=-1).reshape(-1, 2)  # (32, 2)
    w, h = room
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(d[:, 0] > 0, (w - o[0]) / d[:, 0], np.where(d[:, 0] < 0, -o[0] / d[:, 0], np.inf))
        ty = np.where(d[:, 1] > 0, (h - o[1]) / d[:, 1], np.where(d[:, 1] < 0, -o[1] / d[:, 1], np.inf))
    horiz = np.minimum(tx, ty)
    for x, y, r in people:
        horiz = np.minimum(horiz, _ray_cylinder(o, d, np.array([x, y]), r))
    horiz = horiz.reshape(4, 1, 8)
    el = ROW_ANGLES[None, :, None]
    cos_el, sin_el = np.cos(el), np.sin(el)
    with np.errstate(divide="ignore"):
        slant_wall = horiz / cos_el
        slant_vert = np.where(sin_el < 0, hover / -sin_el, (ceiling - hover) / np.maximum(sin_el, 1e-12))
    slant = np.minimum(slant_wall, slant_vert)
    return np.where(slant <= max_range, slant, np.nan)
