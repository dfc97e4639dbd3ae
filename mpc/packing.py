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
from policy.avoidance import BLIND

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


def segment_closing(free, free_prev, v_body, elapsed, previous, settings: MpcSettings) -> np.ndarray:
    """Per segment, the smoothed speed (m/s, >= 0) at which what it sees approaches.

    ``-(free - free_prev)/elapsed - v . n_j`` (the drone's own motion along
    the segment taken out), on segments finite in both frames, at least 0,
    set to 0 above 5 m/s (a jump: something new came into view) and
    exponentially smoothed (factor ``closing_filter``); zero
    elsewhere. A static wall reads ~0, a person walking in reads its speed:
    the avoidance-only variant has no tracked object, and this is how it
    tells a pursuer from a wall.
    """
    s = settings
    prev = np.zeros(N_SEGMENTS) if previous is None else np.asarray(previous, float)
    f = np.asarray(free, float)
    fp = np.asarray(free_prev, float) if free_prev is not None else np.full(N_SEGMENTS, np.nan)
    if f.size != N_SEGMENTS or fp.size != N_SEGMENTS or not elapsed > 0:
        return prev
    v = _finite(v_body, 0.0, -5.0, 5.0)[:2]
    along = np.cos(SEGMENT_ANGLES) * v[0] + np.sin(SEGMENT_ANGLES) * v[1]
    ok = np.isfinite(f) & np.isfinite(fp)
    with np.errstate(invalid="ignore"):
        raw = np.where(ok, -(f - fp) / elapsed - along, 0.0)
    raw = np.nan_to_num(raw)
    raw = np.where(raw > 5.0, 0.0, np.maximum(raw, 0.0))  # a jump is something new in view, not closing
    return prev + s.closing_filter * (raw - prev)


def ttc_threat(free, closing, settings: MpcSettings, v_body=None) -> np.ndarray:
    """Per-segment threat from the time to contact: ``1 - (free/c)/ttc_horizon``
    in [0, 1], zero where the object's own closing speed is below ``closing_min``.

    ``c`` is the object's own closing speed plus, when ``ttc_head_on`` is set
    and ``v_body`` given, the drone's own speed toward it (``max(0, v . n_j)``):
    a drone flying at a person closes at the sum of the two speeds, and that
    is the time it has left (maze diagnosis, docs/comparison/maze-diagnosis.md).
    """
    s = settings
    f = np.asarray(free, float)
    c = np.asarray(closing, float)
    if s.ttc_horizon <= 0 or f.size != N_SEGMENTS or c.size != N_SEGMENTS:
        return np.zeros(N_SEGMENTS)
    total = c
    if s.ttc_head_on and v_body is not None:
        v = _finite(v_body, 0.0, -5.0, 5.0)[:2]
        total = c + np.maximum(0.0, np.cos(SEGMENT_ANGLES) * v[0] + np.sin(SEGMENT_ANGLES) * v[1])
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where((c > s.closing_min) & np.isfinite(f), np.maximum(f, 0.0) / np.maximum(total, 1e-6), np.inf)
    return np.clip(1.0 - ttc / s.ttc_horizon, 0.0, 1.0)


def _ramp(threat: float, threshold: float) -> float:
    return max(0.0, (threat - threshold) / (1.0 - threshold))


def escape_weights(smoothed, free, previous, settings: MpcSettings, extra=None, closing=None):
    """The escape direction and the per-segment weights of the linear cost.

    The direction is the seen segment of least score
    ``c_j + escape_turn h (1 - cos(a_j - a_prev)) / 2
    - escape_free min(free_j, range_cap) / range_cap
    + escape_lateral cos^2(a_j - a_threat)
    + escape_closing T_m max(0, cos(a_j - a_m))``, with ``c = max(PoC, extra)``:
    the thesis's minimum-PoC segment, with a preference for the previous
    escape direction ``a_prev`` (hysteresis in place of the regularisation
    step; ``h = 1 - c_prev``, the threat now at that direction (the largest
    threat if it is blind), so that a threat appearing ahead releases it, and
    ``h = 0`` when ``a_prev`` lies within ``moving_sector`` of a moving
    threat), for depth, for leaving at right angles to the nearest threat
    ``a_threat``, and against flying at a moving threat ``a_m``.

    Two threats, kept apart because a wall and a pursuer call for different
    things (docs/comparison/maze-diagnosis.md):

    - moving, ``T_m``: the largest ``extra`` (time-to-contact threat) or
      PoC on a segment that closes by itself (``closing > closing_min``,
      widened by ``escape_moving_spread`` segments each side); ``a_m`` its
      segment. With ``escape_threat_moving`` the lateral preference is taken
      from it (in a corridor the largest PoC is a side wall, and leaving at
      right angles to a side wall means along the corridor, either way).
    - static, ``T_s``: the largest ``c`` over the seen segments.

    The strength is ``max(ramp(T_m, escape_threshold), ramp(T_s,
    escape_static_threshold))`` with ``ramp(T, t) = (T - t)/(1 - t)``:
    walls alone pull only when very near (the obstacle rows already keep the
    margin), a pursuer from ``escape_threshold`` on. With
    ``escape_static_threshold == escape_threshold``, ``closing`` None and
    ``escape_closing`` 0 this is the single-threat rule of the first
    comparison. The weights are the strength on the ``escape_width``
    segments centred opposite the escape direction, so that
    ``g = sum_j c_j n_j`` points away from it and the cost ``g . p`` pulls
    the plan along it. (Feeding the raw PoC histogram instead lets a person
    in front and a wall behind cancel in ``g``.)

    Parameters
    ----------
    smoothed, free : (32,) array_like
        Smoothed PoC and free distance per segment.
    previous : int or None
        The last escape segment in the current body frame.
    settings : MpcSettings
    extra : (32,) array_like, optional
        Time-to-contact threat in [0, 1] (``ttc_threat``).
    closing : (32,) array_like, optional
        The segments' own closing speeds (``segment_closing``).

    Returns
    -------
    weights : numpy.ndarray, shape (32,)
    segment : int
        The escape segment (-1: no threat).
    threat : float
        The larger of the two threats.
    """
    s = settings
    sm = _finite(smoothed, 1.0, 0.0, 1.0)
    if sm.size != N_SEGMENTS:
        return np.zeros(N_SEGMENTS), -1, 0.0
    seen = ~BLIND
    ttc = np.zeros(N_SEGMENTS)
    if extra is not None and np.size(extra) == N_SEGMENTS:
        ttc = _finite(extra, 0.0, 0.0, 1.0)
    c = np.maximum(sm, ttc)
    if closing is not None and np.size(closing) == N_SEGMENTS:
        mov = _finite(closing, 0.0, 0.0, 5.0) > s.closing_min
        for k in range(1, s.escape_moving_spread + 1):
            mov = mov | np.roll(mov, k) | np.roll(mov, -k)
    else:
        mov = ttc > 0.0
    moving = np.where(seen & mov, c, 0.0)
    t_move = float(moving.max())
    t_static = float(c[seen].max())
    threat = max(t_move, t_static)
    strength = max(_ramp(t_move, s.escape_threshold),
                   s.escape_static_gain * _ramp(t_static, s.escape_static_threshold))
    w = np.zeros(N_SEGMENTS)
    if strength <= 0.0:
        return w, -1, threat
    f = np.array(free, dtype=float).ravel()
    f = np.where(np.isnan(f), 0.0, f) if f.size == N_SEGMENTS else np.zeros(N_SEGMENTS)
    depth = np.clip(np.where(np.isposinf(f), s.range_cap, f), 0.0, s.range_cap) / s.range_cap
    pursued = t_move > s.escape_threshold
    a_move = SEGMENT_ANGLES[int(np.argmax(moving))]
    if pursued and s.escape_threat_moving:
        a_threat = a_move
    else:
        a_threat = SEGMENT_ANGLES[int(np.argmax(np.where(seen, c, -np.inf)))]
    score = c - s.escape_free * depth + s.escape_lateral * np.cos(SEGMENT_ANGLES - a_threat) ** 2
    if pursued and s.escape_closing > 0:
        score = score + s.escape_closing * t_move * np.maximum(0.0, np.cos(SEGMENT_ANGLES - a_move))
    if previous is not None and previous >= 0:  # hysteresis, void once the old direction is threatened
        a_prev = SEGMENT_ANGLES[previous]
        hold = 1.0 - c[previous] if seen[previous] else 1.0 - threat
        if pursued and s.escape_closing > 0 and math.cos(a_prev - a_move) >= math.cos(s.moving_sector):
            hold = 0.0
        score = score + s.escape_turn * hold * 0.5 * (1.0 - np.cos(SEGMENT_ANGLES - a_prev))
    score = np.where(seen, score, np.inf)
    seg = int(np.argmin(score))
    opp = (seg + N_SEGMENTS // 2) % N_SEGMENTS
    half = s.escape_width // 2
    idx = (opp + np.arange(-half, s.escape_width - half)) % N_SEGMENTS
    w[idx] = strength
    return w, seg, threat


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
         view_on=False, ref0=0.0, ref_rate=0.0, weights=None, seg_closing=None) -> np.ndarray:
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
    weights : (32,) array_like, optional
        Linear-cost weights (``escape_weights``); default the PoC itself
        (``poc_weights``).
    seg_closing : (32,) array_like, optional
        Per-segment closing speeds (``segment_closing``): per direction the
        larger of its segments' enters the closing term (with the moving
        margin where it exceeds ``closing_min``), alongside the tracked object's.
    """
    s = settings
    p = np.zeros(N_PARAMS)
    vmax = 2.0 * s.max_speed
    p[_SL["v"]] = _finite(v, 0.0, -vmax, vmax)[:2]
    p[_SL["r"]] = _finite([r], 0.0, -2 * s.max_yaw_rate, 2 * s.max_yaw_rate)
    up = _finite(u_prev)[:3]
    p[_SL["u_prev"]] = np.clip(up, [-s.max_speed] * 2 + [-s.max_yaw_rate], [s.max_speed] * 2 + [s.max_yaw_rate])
    w = None if weights is None else _finite(weights, 0.0, 0.0, 1.0)
    p[_SL["poc"]] = poc_weights(smoothed, blind) if w is None or w.size != N_SEGMENTS else w
    p[_SL["free"]] = direction_free(free, blind, s)
    margin, closing = object_terms(tracked_pos, tracked_vel, v, s)
    if seg_closing is not None and np.size(seg_closing) == N_SEGMENTS:
        sc = _finite(seg_closing, 0.0, 0.0, 5.0).reshape(s.n_directions, -1).max(axis=1)
        margin = np.where(sc > s.closing_min, np.maximum(margin, s.margin_moving), margin)
        closing = np.maximum(closing, sc)
    p[_SL["margin"]] = margin
    p[_SL["closing"]] = closing
    p[_SL["view_on"]] = 1.0 if view_on else 0.0
    p[_SL["ref0"]] = wrap(_finite([ref0])[0])
    p[_SL["ref_rate"]] = _finite([ref_rate], 0.0, -s.omega_max, s.omega_max)
    return p
