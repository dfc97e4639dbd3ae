"""Where things may be in a room: the geometry behind the scenario checks.

Pure functions of a :class:`catchme.eval.sim.world.World` and points:
whether a point is enclosed by walls (inside the room), inside a box, and
how far it is from the nearest wall face. :func:`catchme.eval.sim.scenario.parse`
uses them to refuse a drone or a person that starts on a wall, in a box,
outside the room or on top of another, and a track that leaves the room.
"""
from __future__ import annotations

import math

import numpy as np

#: Directions of the rays that test whether a point is enclosed.
RAYS = 72


def _ray_hits(world, pts: np.ndarray) -> np.ndarray:
    """(N, RAYS) bool: whether the ray from each point in each direction meets a wall face."""
    seg = np.asarray(world.seg, float)  # (S, 2, 2)
    a, e = seg[:, 0], seg[:, 1] - seg[:, 0]  # (S, 2)
    ang = np.arange(RAYS) * 2 * math.pi / RAYS
    d = np.stack([np.cos(ang), np.sin(ang)], 1)  # (R, 2)
    # p + t d = a + u e  ->  t d - u e = a - p
    w = a[None, :, :] - pts[:, None, :]  # (N, S, 2)
    den = d[:, None, 0] * (-e[None, :, 1]) - d[:, None, 1] * (-e[None, :, 0])  # (R, S)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[:, None, :, 0] * (-e[None, None, :, 1]) - w[:, None, :, 1] * (-e[None, None, :, 0])) / den[None]
        u = (d[None, :, None, 0] * w[:, None, :, 1] - d[None, :, None, 1] * w[:, None, :, 0]) / den[None]
    hit = (np.abs(den)[None] > 1e-12) & (t > 0) & (u >= -1e-9) & (u <= 1 + 1e-9)
    return hit.any(axis=2)


def open_direction(world, xy) -> float | None:
    """A direction (degrees, counter-clockwise from +x) in which a ray from
    ``xy`` meets no wall, or None when the walls enclose ``xy`` (it is in the room)."""
    hits = _ray_hits(world, np.asarray(xy, float).reshape(1, 2))[0]
    free = np.flatnonzero(~hits)
    return float(free[0] * 360.0 / RAYS) if free.size else None


def outside(world, pts) -> np.ndarray:
    """Indices of the points ``pts`` (N, 2) outside the room: off its bounds or not enclosed by walls."""
    pts = np.asarray(pts, float).reshape(-1, 2)
    x0, y0, x1, y1 = world.bounds
    off = (pts[:, 0] < x0) | (pts[:, 0] > x1) | (pts[:, 1] < y0) | (pts[:, 1] > y1)
    return np.flatnonzero(off | ~_ray_hits(world, pts).all(axis=1))


def wall_distance(world, xy) -> tuple[float, int]:
    """The distance (m) from ``xy`` to the nearest wall face, and that face's index in ``world.seg``."""
    seg = np.asarray(world.seg, float)
    p = np.asarray(xy, float)
    a, e = seg[:, 0], seg[:, 1] - seg[:, 0]
    ll = np.maximum((e ** 2).sum(1), 1e-18)
    u = np.clip(((p - a) * e).sum(1) / ll, 0.0, 1.0)
    d = np.hypot(*(a + u[:, None] * e - p).T)
    i = int(np.argmin(d))
    return float(d[i]), i


def box_at(world, xy) -> int | None:
    """The index of the box (``world.tops``) whose footprint holds ``xy``, or None."""
    x, y = xy
    for k, (cx, cy, hx, hy, yaw, _z) in enumerate(np.asarray(world.tops, float).reshape(-1, 6)):
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = x - cx, y - cy
        if abs(c * dx + s * dy) <= hx and abs(-s * dx + c * dy) <= hy:
            return k
    return None
