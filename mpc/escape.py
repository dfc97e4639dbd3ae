"""The escape rule: which way to leave, and how hard, from the PoC histogram.

The rule replaces the heuristic's decision (threshold, minimum-PoC segment,
regularisation) inside the MPC: it turns the perception into the per-segment
weights ``c`` of the QP's linear escape cost ``(w_poc / N) sum_k g . p_k``,
``g = sum_j c_j n_j``. Its settings are ``MpcSettings.escape``
(``EscapeSettings``); it reads two geometric settings of the constraints as
keyword arguments (``range_cap``, ``moving_sector``). docs/mpc.md section 2
has the equations and "Why these values" the reasons for the defaults.

Three steps per frame:

1. ``segment_closing``: per segment, the speed at which what it sees
   approaches by itself (the drone's own motion taken out).
2. ``ttc_threat``: per segment, a threat in [0, 1] from the time to contact.
3. ``escape_weights``: the escape segment, its strength and the weights.
"""
from __future__ import annotations

import math

import numpy as np

from catchme.mpc.packing import _finite
from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES
from catchme.mpc.settings import EscapeSettings
from catchme.policy.avoidance import BLIND


def segment_closing(free, free_prev, v_body, elapsed, previous, settings: EscapeSettings) -> np.ndarray:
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


def ttc_threat(free, closing, settings: EscapeSettings, v_body=None) -> np.ndarray:
    """Per-segment threat from the time to contact: ``1 - (free/c)/ttc_horizon``
    in [0, 1], zero where the object's own closing speed is below ``closing_min``.

    ``c`` is the object's own closing speed plus, when ``ttc_head_on`` is set
    and ``v_body`` given, the drone's own speed toward it (``max(0, v . n_j)``):
    a drone flying at a person closes at the sum of the two speeds, and that
    is the time it has left (maze diagnosis, docs/history/comparison-maze-diagnosis.md).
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


def first_best(values: np.ndarray, tol: float) -> int:
    """Lowest index whose value is within ``tol`` of the least (the tie rule)."""
    v = np.asarray(values, dtype=float)
    return int(np.flatnonzero(v <= v.min() + tol)[0])


def escape_weights(smoothed, free, previous, settings: EscapeSettings, extra=None, closing=None, *,
                   range_cap: float, moving_sector: float):
    """The escape rule: the escape segment, its strength, the cost weights.

    **Threats.** With ``c_j = max(PoC_j, extra_j)`` over the seen segments,
    two threats are kept apart, because a wall and a pursuer call for
    different things (docs/history/comparison-maze-diagnosis.md):

    - moving, ``T_m``: the largest ``c_j`` on a segment that closes by itself
      (``closing_j > closing_min``, the mark widened by ``moving_spread``
      segments each side; without ``closing``: ``extra_j > 0``); ``a_m`` its
      direction. The drone is *pursued* when ``T_m > threshold``.
    - static, ``T_s``: the largest ``c_j`` (walls included).

    **Strength.** ``sigma = max(ramp(T_m, threshold),
    static_gain ramp(T_s, static_threshold))``, ``ramp(T, t) = max(0,
    (T - t)/(1 - t))``: no hard switch; walls alone pull only when very near
    (the obstacle rows keep the margin), a pursuer from ``threshold`` on.
    ``sigma = 0``: no escape (segment -1, weights 0).

    **Direction.** The seen segment ``j*`` of least score::

        c_j - free depth_j + lateral cos^2(a_j - a_threat)
            + closing_penalty T_m max(0, cos(a_j - a_m))          (if pursued)
            + turn h (1 - cos(a_j - a_prev)) / 2                   (hysteresis)

    with ``depth_j = min(free_j, range_cap) / range_cap``; ``a_threat = a_m``
    when pursued and ``threat_moving``, else the direction of the largest
    ``c``; ``a_prev`` the previous escape direction and ``h = 1 - c_prev``
    (``1 - max(T_m, T_s)`` if it is blind), set to 0 when pursued,
    ``closing_penalty > 0`` and ``a_prev`` within ``moving_sector`` of
    ``a_m``. With ``static_threshold == threshold``, ``threat_moving``
    False, ``closing_penalty`` 0 and ``closing`` None this is the
    single-threat rule of the first comparison.

    **Weights.** ``sigma`` on the ``width`` segments centred opposite ``j*``,
    0 elsewhere: ``g = sum_j c_j n_j`` points away from ``j*`` and the QP's
    cost ``g . p`` pulls the plan toward it.

    Parameters
    ----------
    smoothed, free : (32,) array_like
        Smoothed PoC (NaN -> 1) and free distance (m; inf: nothing in range,
        NaN: blind) per segment.
    previous : int or None
        The last escape segment, in the current body frame.
    settings : EscapeSettings
        ``MpcSettings.escape``.
    extra : (32,) array_like, optional
        Time-to-contact threat in [0, 1] (``ttc_threat``).
    closing : (32,) array_like, optional
        The segments' own closing speeds, m/s (``segment_closing``).
    range_cap : float
        ``MpcSettings.constraints.range_cap`` (m): the depth scale.
    moving_sector : float
        ``MpcSettings.constraints.moving_sector`` (rad): a held direction
        this near a moving threat loses its hysteresis.

    Returns
    -------
    weights : numpy.ndarray, shape (32,)
        Linear-cost weights in [0, 1] (the ``poc`` parameters of the QP).
    segment : int
        The escape segment ``j*`` (-1: no escape).
    threat : float
        ``max(T_m, T_s)``.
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
        for k in range(1, s.moving_spread + 1):
            mov = mov | np.roll(mov, k) | np.roll(mov, -k)
    else:
        mov = ttc > 0.0
    moving = np.where(seen & mov, c, 0.0)
    t_move = float(moving.max())
    t_static = float(c[seen].max())
    threat = max(t_move, t_static)
    strength = max(_ramp(t_move, s.threshold),
                   s.static_gain * _ramp(t_static, s.static_threshold))
    w = np.zeros(N_SEGMENTS)
    if strength <= 0.0:
        return w, -1, threat
    f = np.array(free, dtype=float).ravel()
    f = np.where(np.isnan(f), 0.0, f) if f.size == N_SEGMENTS else np.zeros(N_SEGMENTS)
    depth = np.clip(np.where(np.isposinf(f), range_cap, f), 0.0, range_cap) / range_cap
    pursued = t_move > s.threshold
    tol = s.tie_tolerance
    a_move = SEGMENT_ANGLES[first_best(-moving, tol)]
    if pursued and s.threat_moving:
        a_threat = a_move
    else:
        a_threat = SEGMENT_ANGLES[first_best(np.where(seen, -c, np.inf), tol)]
    score = c - s.free * depth + s.lateral * np.cos(SEGMENT_ANGLES - a_threat) ** 2
    if pursued and s.closing_penalty > 0:
        score = score + s.closing_penalty * t_move * np.maximum(0.0, np.cos(SEGMENT_ANGLES - a_move))
    if previous is not None and previous >= 0:  # hysteresis, void once the old direction is threatened
        a_prev = SEGMENT_ANGLES[previous]
        hold = 1.0 - c[previous] if seen[previous] else 1.0 - threat
        if pursued and s.closing_penalty > 0 and math.cos(a_prev - a_move) >= math.cos(moving_sector):
            hold = 0.0
        score = score + s.turn * hold * 0.5 * (1.0 - np.cos(SEGMENT_ANGLES - a_prev))
    score = np.where(seen, score, np.inf)
    seg = first_best(score, tol)
    opp = (seg + N_SEGMENTS // 2) % N_SEGMENTS
    half = s.width // 2
    idx = (opp + np.arange(-half, s.width - half)) % N_SEGMENTS
    w[idx] = strength
    return w, seg, threat
