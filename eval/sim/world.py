"""Static geometry of a room and vectorised ray casting against it.

The world frame is x, y on the floor (m), z up. Walls are vertical
rectangles: a floor-plan segment extruded between two heights. A box is four
such faces plus a horizontal top; people are vertical cylinders, passed to
:func:`cast` per call because they move. The floor (z = ``floor``) and the
ceiling (z = ``ceiling``, ``None`` for none) are infinite planes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# Target class of a ray hit; indexes the reflectance table of the sensor model.
NONE, WALL, FLOOR, CEILING, PERSON = -1, 0, 1, 2, 3


@dataclass(frozen=True)
class World:
    """A room: vertical faces, horizontal box tops, floor and ceiling.

    Attributes
    ----------
    seg : numpy.ndarray
        Face floor-plan segments, shape (W, 2, 2): start and end (x, y), m.
    zlo, zhi : numpy.ndarray
        Bottom and top height of each face (m), shape (W,).
    reflectance : numpy.ndarray
        Reflectance (0..1) of each face, shape (W,); sets the sensor's range
        limit on it.
    tops : numpy.ndarray
        Box tops as (cx, cy, half_x, half_y, yaw, z), shape (T, 6).
    top_reflectance : numpy.ndarray
        Reflectance of each box top, shape (T,).
    floor, ceiling : float, float or None
        Heights of the floor and ceiling planes (m).
    floor_reflectance, ceiling_reflectance : float
        Their reflectances.
    bounds : tuple
        (xmin, ymin, xmax, ymax) of all faces, m; used by planners and plots.
    """

    seg: np.ndarray
    zlo: np.ndarray
    zhi: np.ndarray
    reflectance: np.ndarray
    tops: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    top_reflectance: np.ndarray = field(default_factory=lambda: np.zeros(0))
    floor: float = 0.0
    ceiling: float | None = 3.0
    floor_reflectance: float = 0.3
    ceiling_reflectance: float = 0.7
    bounds: tuple = (0.0, 0.0, 1.0, 1.0)


def box_faces(centre, size, yaw=0.0, zlo=0.0):
    """Return the four vertical faces of a box as segments and its top.

    Parameters
    ----------
    centre : sequence of float
        Floor-plan centre (x, y), m.
    size : sequence of float
        Extent (sx, sy, sz), m; sz is the height above ``zlo``.
    yaw : float
        Rotation of the box about z (rad, CCW).
    zlo : float
        Height of the box's bottom (m).

    Returns
    -------
    segments : numpy.ndarray
        Shape (4, 2, 2).
    top : numpy.ndarray
        (cx, cy, half_x, half_y, yaw, z_top), shape (6,).
    """
    cx, cy = centre
    hx, hy = size[0] / 2, size[1] / 2
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    corners = local @ np.array([[c, s], [-s, c]]) + [cx, cy]
    segs = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
    return segs, np.array([cx, cy, hx, hy, yaw, zlo + size[2]])


def cast(world: World, origins, dirs, people=None, max_range=None, reach=None, origin_points=None,
         incidence=False):
    """Cast rays and return the first hit of each.

    Parameters
    ----------
    world : World
        The static geometry.
    origins : numpy.ndarray
        Ray origins, shape (R, 3), m.
    dirs : numpy.ndarray
        Unit ray directions, shape (R, 3).
    people : numpy.ndarray or None
        Cylinders as rows (x, y, radius, z_top), shape (P, 4), bottoms on the
        floor; or (x, y, radius, z_bottom, z_top), shape (P, 5): the parts of
        :func:`catchme.eval.sim.body.parts`.
    max_range : float or None
        Hits beyond this distance may be missed (faces farther from the
        origins are skipped); None casts against every face.
    reach : callable or None
        ``reach(reflectance) -> distance``: the farthest a surface of that
        reflectance can be seen (m). Faces, floor and ceiling out of their
        own reach are skipped, which is what makes big rooms cheap.
    origin_points : numpy.ndarray or None
        The distinct rows of ``origins`` (K, 3) when the caller knows them
        (the four sensors): saves reductions over all rays.
    incidence : bool
        Also return the cosine of each hit's angle of incidence.

    Returns
    -------
    t : numpy.ndarray
        Distance along the ray to the first hit (m), ``inf`` when none, shape (R,).
    cls : numpy.ndarray
        Target class (``WALL``, ``FLOOR``, ``CEILING``, ``PERSON``; ``NONE``), shape (R,).
    refl : numpy.ndarray
        Reflectance of the hit surface (NaN when none), shape (R,).
    cosi : numpy.ndarray
        Only with ``incidence``: ``|cos|`` of the angle between the ray and the
        hit surface's normal (NaN when none), shape (R,).
    """
    o = np.asarray(origins, float)
    d = np.asarray(dirs, float)
    n = o.shape[0]
    t = np.full(n, np.inf)
    cls = np.full(n, NONE)
    refl = np.full(n, np.nan)
    cosi = np.full(n, np.nan)
    op = o if origin_points is None else np.asarray(origin_points, float)
    zmin, zmax = float(op[:, 2].min()), float(op[:, 2].max())
    with np.errstate(divide="ignore", invalid="ignore"):
        # Floor and ceiling planes (skipped when nearer than they can be seen
        # is out of the rays' reach).
        if reach is None or zmin - world.floor < reach(world.floor_reflectance):
            tf = np.where(d[:, 2] < 0, (world.floor - o[:, 2]) / d[:, 2], np.inf)
            _take(t, cls, refl, tf, FLOOR, world.floor_reflectance, cosi, np.abs(d[:, 2]))
        if world.ceiling is not None and (reach is None or world.ceiling - zmax < reach(world.ceiling_reflectance)):
            tc = np.where(d[:, 2] > 0, (world.ceiling - o[:, 2]) / d[:, 2], np.inf)
            _take(t, cls, refl, tc, CEILING, world.ceiling_reflectance, cosi, np.abs(d[:, 2]))
        # Vertical faces: solve o + t d = p + s (q - p) in the floor plan, (R, W).
        seg, zlo, zhi, wr = world.seg, world.zlo, world.zhi, world.reflectance
        if (max_range is not None or reach is not None) and len(seg):
            # Skip faces no ray can reach: they cost most of the time in big rooms.
            c = op.mean(axis=0)
            spread = float(np.abs(op[:, :2] - c[:2]).max())
            lim = np.full(len(seg), np.inf if max_range is None else max_range)
            if reach is not None:
                lim = np.minimum(lim, reach(wr))
            keep = segment_distance(c[:2], seg) <= lim + spread
            seg, zlo, zhi, wr = seg[keep], zlo[keep], zhi[keep], wr[keep]
        if len(seg):
            # Laid out (W, R) so that the reductions over faces run along the
            # first axis (fast elementwise minima, not R tiny reductions).
            p = seg[:, 0]
            e = seg[:, 1] - p
            ex, ey = e[:, 0:1], e[:, 1:2]
            dx, dy = d[:, 0], d[:, 1]
            den = dx * ey - dy * ex
            wx = p[:, 0:1] - o[:, 0]
            wy = p[:, 1:2] - o[:, 1]
            tw = (wx * ey - wy * ex) / den
            sw = (wx * dy - wy * dx) / den
            z = o[:, 2] + tw * d[:, 2]
            ok = (tw > 1e-9) & (sw >= 0) & (sw <= 1) & (z >= zlo[:, None]) & (z <= zhi[:, None])
            tw = np.where(ok, tw, np.inf)
            if not incidence and (len(seg) == 1 or np.ptp(wr) == 0):
                _take(t, cls, refl, tw.min(axis=0), WALL, wr[0])
            else:
                j = np.argmin(tw, axis=0)
                cw = None
                if incidence:  # |cos| to the face's unit normal in the plan; rays are unit vectors
                    el = np.hypot(ex[:, 0], ey[:, 0])
                    cw = np.abs(dx * ey[j, 0] - dy * ex[j, 0]) / np.where(el[j] > 0, el[j], 1.0)
                _take(t, cls, refl, tw[j, np.arange(n)], WALL, wr[j], cosi, cw)
        # Box tops: horizontal rectangles.
        for k, (cx, cy, hx, hy, yaw, zt) in enumerate(world.tops):
            tt = np.where(d[:, 2] < 0, (zt - o[:, 2]) / d[:, 2], np.inf)
            px = o[:, 0] + tt * d[:, 0] - cx
            py = o[:, 1] + tt * d[:, 1] - cy
            c, s = np.cos(yaw), np.sin(yaw)
            inside = (np.abs(c * px + s * py) <= hx) & (np.abs(-s * px + c * py) <= hy)
            tt = np.where(inside & (tt > 0), tt, np.inf)
            _take(t, cls, refl, tt, WALL, world.top_reflectance[k], cosi, np.abs(d[:, 2]))
        # People: vertical cylinders, hit from outside only (inside is a crash);
        # laid out (P, R) like the faces.
        if people is not None and len(people):
            pp = np.asarray(people, float)
            a = d[:, 0] ** 2 + d[:, 1] ** 2
            fx = o[:, 0] - pp[:, 0:1]
            fy = o[:, 1] - pp[:, 1:2]
            b = fx * d[:, 0] + fy * d[:, 1]
            c2 = fx * fx + fy * fy - pp[:, 2:3] ** 2
            disc = b * b - a * c2
            tp = (-b - np.sqrt(disc)) / a
            z = o[:, 2] + tp * d[:, 2]
            lo, hi = (pp[:, 3:4], pp[:, 4:5]) if pp.shape[1] >= 5 else (world.floor, pp[:, 3:4])
            ok = (disc >= 0) & (tp > 0) & (c2 > 0) & (z >= lo) & (z <= hi)
            tp = np.where(ok, tp, np.inf)
            j = np.argmin(tp, axis=0)
            cols = np.arange(n)
            tj = tp[j, cols]
            cp = None
            if incidence:  # radial normal at the hit: (hit - axis) / radius, in the plan
                with np.errstate(invalid="ignore"):
                    nx = (fx[j, cols] + tj * d[:, 0]) / pp[j, 2]
                    ny = (fy[j, cols] + tj * d[:, 1]) / pp[j, 2]
                    cp = np.abs(nx * d[:, 0] + ny * d[:, 1])
            _take(t, cls, refl, tj, PERSON, np.nan, cosi, cp)
    if incidence:
        return t, cls, refl, cosi
    return t, cls, refl


def _take(t, cls, refl, tnew, k, r, cosi=None, c=None):
    """Keep, in place, the nearer of the current and the new hits (and
    their incidence cosine ``c`` into ``cosi`` when both are given)."""
    better = tnew < t
    t[better] = tnew[better]
    cls[better] = k
    refl[better] = r[better] if np.ndim(r) else r
    if cosi is not None and c is not None:
        cosi[better] = c[better]


def segment_distance(point, seg):
    """Floor-plan distance from a point to each segment.

    Parameters
    ----------
    point : sequence of float
        (x, y), m.
    seg : numpy.ndarray
        Segments, shape (W, 2, 2).

    Returns
    -------
    numpy.ndarray
        Distances (m), shape (W,).
    """
    p = seg[:, 0]
    e = seg[:, 1] - p
    w = np.asarray(point, float) - p
    ee = np.maximum((e * e).sum(axis=1), 1e-12)
    s = np.clip((w * e).sum(axis=1) / ee, 0.0, 1.0)
    r = w - s[:, None] * e
    return np.hypot(r[:, 0], r[:, 1])


def segments_block(seg, a, b):
    """Whether the straight floor-plan path from ``a`` to ``b`` crosses any segment.

    Parameters
    ----------
    seg : numpy.ndarray
        Segments, shape (W, 2, 2).
    a, b : sequence of float
        End points (x, y), m.

    Returns
    -------
    bool
    """
    if not len(seg):
        return False
    a = np.asarray(a, float)
    d = np.asarray(b, float) - a
    p = seg[:, 0]
    e = seg[:, 1] - p
    den = d[0] * e[:, 1] - d[1] * e[:, 0]
    w = p - a
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
        s = (w[:, 0] * d[1] - w[:, 1] * d[0]) / den
    return bool(np.any((u >= 0) & (u <= 1) & (s >= 0) & (s <= 1)))


def segment_list(seg):
    """Segments as a list of (x0, y0, x1, y1) floats, for the scalar helpers below
    (for a handful of segments plain Python beats numpy's call overhead)."""
    return [tuple(map(float, s)) for s in np.asarray(seg, float).reshape(-1, 4)]


def nearest_distance(x, y, segs):
    """Smallest floor-plan distance from (x, y) to the segments of :func:`segment_list` (m)."""
    best = math.inf
    for x0, y0, x1, y1 in segs:
        ex, ey = x1 - x0, y1 - y0
        wx, wy = x - x0, y - y0
        ee = ex * ex + ey * ey
        s = (wx * ex + wy * ey) / ee if ee > 1e-12 else 0.0
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        dx, dy = wx - s * ex, wy - s * ey
        d = dx * dx + dy * dy
        if d < best:
            best = d
    return math.sqrt(best)


def crosses(ax, ay, bx, by, segs):
    """Whether the path (ax, ay)-(bx, by) crosses any segment of :func:`segment_list`."""
    dx, dy = bx - ax, by - ay
    for x0, y0, x1, y1 in segs:
        ex, ey = x1 - x0, y1 - y0
        den = dx * ey - dy * ex
        if den == 0.0:
            continue
        wx, wy = x0 - ax, y0 - ay
        u = (wx * ey - wy * ex) / den
        s = (wx * dy - wy * dx) / den
        if 0.0 <= u <= 1.0 and 0.0 <= s <= 1.0:
            return True
    return False
