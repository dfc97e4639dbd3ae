"""What the drone knows at a frame -> the QP's parameter vector.

All sanitising happens here, so every entry of the vector is finite and within
a known range: NaN PoC counts as 1 (unknown is occupied), blind segments carry
no PoC cost (they are symmetric about the drone and would cancel anyway), a
free distance of inf ("nothing seen in range") is the range cap, NaN (blind)
is inferred from the neighbours. The C packing of issue 6 must do the same.
"""
from __future__ import annotations

import math

import numpy as np

from mpc.qp import N_PARAMS, N_SEGMENTS, SEGMENT_ANGLES, direction_angles, param_slices
from mpc.settings import MpcSettings

_SL = param_slices()


def _finite(x, default=0.0, lo=-np.inf, hi=np.inf) -> np.ndarray:
    a = np.array(x, dtype=float, copy=True).ravel()
    a[~np.isfinite(a)] = default
    return np.clip(a, lo, hi)


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def poc_weights(smoothed, blind) -> np.ndarray:
    """Per-segment PoC cost weight in [0, 1]; 0 on blind segments, NaN -> 1."""
    w = _finite(smoothed, 1.0, 0.0, 1.0)
    if w.size != N_SEGMENTS:
        w = np.ones(N_SEGMENTS)
    return np.where(np.asarray(blind, bool), 0.0, w)


def direction_free(free, blind, settings: MpcSettings) -> np.ndarray:
    """Free distance along each fixed half-space normal, shape (n_directions,).

    Per direction, the smallest ``free_s cos(angle_s - angle_dir)`` over its
    segments (the projection keeps a point obstacle on the half-space's edge).
    inf -> ``range_cap``; a blind direction is at most ``blind_free`` and at
    most its two neighbours' value.
    """
    s = settings
    f = np.array(free, dtype=float).ravel()
    if f.size != N_SEGMENTS:
        f = np.full(N_SEGMENTS, np.nan)
    f = np.where(np.isposinf(f), s.range_cap, f)
    f = np.where(np.isfinite(f), np.clip(f, 0.0, s.range_cap), np.nan)
    nd = s.n_directions
    g = N_SEGMENTS // nd
    off = np.cos(SEGMENT_ANGLES - np.repeat(direction_angles(s), g)).reshape(nd, g)
    proj = (f.reshape(nd, g) * off)
    blind_dir = np.asarray(blind, bool).reshape(nd, g).all(axis=1) | np.isnan(proj).all(axis=1)
    with np.errstate(invalid="ignore"):
        out = np.where(blind_dir, np.nan, np.nanmin(np.where(np.isnan(proj), np.inf, proj), axis=1))
    seen = np.where(np.isnan(out), s.range_cap, out)
    nb = np.minimum(np.roll(seen, 1), np.roll(seen, -1))
    return np.where(np.isnan(out), np.minimum(s.blind_free, nb), out)


def object_terms(tracked_pos, tracked_vel, v_drone, settings: MpcSettings):
    """Per-direction margin and closing speed of the tracked object.

    Directions within ``moving_sector`` of the object's bearing get
    ``margin_moving`` and the object's approach speed along them,
    ``max(0, -(v_rel + v_drone) . n)`` (its own velocity: the drone's motion
    is in the predicted positions).
    """
    s = settings
    ang = direction_angles(s)
    margin = np.full(s.n_directions, s.margin)
    closing = np.zeros(s.n_directions)
    if tracked_pos is None:
        return margin, closing
    pos = _finite(tracked_pos)[:2]
    vel = _finite(tracked_vel, 0.0, -5.0, 5.0)[:2] + _finite(v_drone, 0.0, -5.0, 5.0)[:2]
    bearing = math.atan2(pos[1], pos[0])
    near = np.abs((ang - bearing + np.pi) % (2 * np.pi) - np.pi) <= s.moving_sector
    n = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    margin[near] = s.margin_moving
    closing[near] = np.clip(-(n[near] @ vel), 0.0, 5.0)
    return margin, closing


def pack(settings: MpcSettings, v, r, u_prev, smoothed, blind, free, tracked_pos=None, tracked_vel=None,
         view_on=False, ref0=0.0, ref_rate=0.0) -> np.ndarray:
    """The parameter vector (``mpc.qp.PARAMS`` layout), every entry finite.

    Parameters
    ----------
    settings : MpcSettings
    v : (2,) array_like
        Body-frame velocity estimate (m/s).
    r : float
        Yaw-rate estimate (rad/s).
    u_prev : (3,) array_like
        Previous command (vx, vy, yaw rate).
    smoothed, blind, free : (32,) array_like
        ``Perception.smoothed``, ``.blind`` and ``.free_distance``.
    tracked_pos, tracked_vel : (2,) array_like or None
        The tracked object's body-frame relative position and velocity.
    view_on : bool
        Whether the view rows are active.
    ref0, ref_rate : float
        Yaw reference: offset now (rad) and rate (rad/s).
    """
    s = settings
    p = np.zeros(N_PARAMS)
    vmax = 2.0 * s.max_speed
    p[_SL["v"]] = _finite(v, 0.0, -vmax, vmax)[:2]
    p[_SL["r"]] = _finite([r], 0.0, -2 * s.max_yaw_rate, 2 * s.max_yaw_rate)
    up = _finite(u_prev)[:3]
    p[_SL["u_prev"]] = np.clip(up, [-s.max_speed] * 2 + [-s.max_yaw_rate], [s.max_speed] * 2 + [s.max_yaw_rate])
    p[_SL["poc"]] = poc_weights(smoothed, blind)
    p[_SL["free"]] = direction_free(free, blind, s)
    margin, closing = object_terms(tracked_pos, tracked_vel, v, s)
    p[_SL["margin"]] = margin
    p[_SL["closing"]] = closing
    p[_SL["view_on"]] = 1.0 if view_on else 0.0
    p[_SL["ref0"]] = wrap(_finite([ref0])[0])
    p[_SL["ref_rate"]] = _finite([ref_rate], 0.0, -s.omega_max, s.omega_max)
    return p
