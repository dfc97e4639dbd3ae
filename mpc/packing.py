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

from catchme.mpc.qp import N_PARAMS, direction_angles, n_params, param_slices
from catchme.mpc.settings import MpcSettings
from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES

_SL = param_slices()
#: m/s: a velocity row bounded here cannot bind (above any planar command).
VEL_BOUND_CAP = 3.0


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
    f = np.where(np.isposinf(f), s.constraints.range_cap, f)
    f = np.where(np.isfinite(f), np.clip(f, 0.0, s.constraints.range_cap), np.nan)
    nd = s.model.n_directions
    g = N_SEGMENTS // nd
    off = np.cos(SEGMENT_ANGLES - np.repeat(direction_angles(s), g)).reshape(nd, g)
    proj = (f.reshape(nd, g) * off)
    blind_dir = np.asarray(blind, bool).reshape(nd, g).all(axis=1) | np.isnan(proj).all(axis=1)
    with np.errstate(invalid="ignore"):
        out = np.where(blind_dir, np.nan, np.nanmin(np.where(np.isnan(proj), np.inf, proj), axis=1))
    seen = np.where(np.isnan(out), s.constraints.range_cap, out)
    nb = np.minimum(np.roll(seen, 1), np.roll(seen, -1))
    return np.where(np.isnan(out), np.minimum(s.constraints.blind_free, nb), out)


def object_terms(tracked_pos, tracked_vel, v_drone, settings: MpcSettings):
    """Per-direction margin and closing speed of the tracked object.

    Directions within ``moving_sector`` of the object's bearing get
    ``margin_moving`` and the object's approach speed along them,
    ``max(0, -(v_rel + v_drone) . n)`` (its own velocity: the drone's motion
    is in the predicted positions).
    """
    s = settings
    ang = direction_angles(s)
    margin = np.full(s.model.n_directions, s.constraints.margin)
    closing = np.zeros(s.model.n_directions)
    if tracked_pos is None:
        return margin, closing
    pos = _finite(tracked_pos)[:2]
    vel = _finite(tracked_vel, 0.0, -5.0, 5.0)[:2] + _finite(v_drone, 0.0, -5.0, 5.0)[:2]
    bearing = math.atan2(pos[1], pos[0])
    near = np.abs((ang - bearing + np.pi) % (2 * np.pi) - np.pi) <= s.constraints.moving_sector
    n = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    margin[near] = s.constraints.margin_moving
    closing[near] = np.clip(-(n[near] @ vel), 0.0, 5.0)
    return margin, closing


def pack(settings: MpcSettings, v, r, u_prev, smoothed, blind, free, tracked_pos=None, tracked_vel=None,
         view_on=False, ref0=0.0, ref_rate=0.0, weights=None, seg_closing=None, vel_bound=None,
         yaw_lim=None) -> np.ndarray:
    """The parameter vector (``catchme.mpc.qp.PARAMS`` layout, ``qp.n_params(settings)``
    long), every entry finite.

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
    weights : (32,) array_like, optional
        Linear-cost weights (``catchme.mpc.escape.escape_weights``); default the PoC itself
        (``poc_weights``).
    seg_closing : (32,) array_like, optional
        Per-segment closing speeds (``catchme.mpc.escape.segment_closing``): per direction the
        larger of its segments' enters the closing term (with the moving
        margin where it exceeds ``closing_min``), alongside the tracked object's.
    """
    s = settings
    p = np.zeros(N_PARAMS)
    vmax = 2.0 * s.model.max_speed
    p[_SL["v"]] = _finite(v, 0.0, -vmax, vmax)[:2]
    p[_SL["r"]] = _finite([r], 0.0, -2 * s.model.max_yaw_rate, 2 * s.model.max_yaw_rate)
    up = _finite(u_prev)[:3]
    umax = np.array([s.model.max_speed, s.model.max_speed, s.model.max_yaw_rate])
    p[_SL["u_prev"]] = np.clip(up, -umax, umax)
    w = None if weights is None else _finite(weights, 0.0, 0.0, 1.0)
    p[_SL["poc"]] = poc_weights(smoothed, blind) if w is None or w.size != N_SEGMENTS else w
    p[_SL["free"]] = direction_free(free, blind, s)
    margin, closing = object_terms(tracked_pos, tracked_vel, v, s)
    if seg_closing is not None and np.size(seg_closing) == N_SEGMENTS:
        sc = _finite(seg_closing, 0.0, 0.0, 5.0).reshape(s.model.n_directions, -1).max(axis=1)
        margin = np.where(sc > s.escape.closing_min, np.maximum(margin, s.constraints.margin_moving), margin)
        closing = np.maximum(closing, sc)
    p[_SL["margin"]] = margin
    p[_SL["closing"]] = closing
    p[_SL["view_on"]] = 1.0 if view_on else 0.0
    p[_SL["ref0"]] = wrap(_finite([ref0])[0])
    p[_SL["ref_rate"]] = _finite([ref_rate], 0.0, -s.yaw.omega_max, s.yaw.omega_max)
    vb = None if vel_bound is None else _finite(vel_bound, VEL_BOUND_CAP, 0.0, VEL_BOUND_CAP)
    p[_SL["vel_bound"]] = VEL_BOUND_CAP if vb is None or vb.size != N_SEGMENTS else vb
    yl = s.model.max_yaw_rate if yaw_lim is None else yaw_lim
    p[_SL["yaw_lim"]] = _finite([yl], s.model.max_yaw_rate, 0.0, s.model.max_yaw_rate)
    return p[:n_params(s)]  # without the layer's rows, not their entries
