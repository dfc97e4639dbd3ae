"""Closed-loop flight response of a Crazyflie 2.1 to hover setpoints.

Pure step functions over a small immutable state (a NamedTuple of floats: fast
and hashable). Height is held at the hover height (the z loop is not modelled:
the policy only commands planar velocity and yaw rate).

Chain, from the firmware's PID controller (thesis-notes sections 1 and 4):

1. The body-frame velocity setpoint is rotated into the world with the current
   yaw at every velocity-loop tick (100 Hz in the firmware; here every physics
   step).
2. Velocity PID: tilt command (deg) = kp * e + ki * integral(e), kp 25, ki 1,
   clipped to +-20 deg (so at most g tan 20 deg ~ 3.6 m/s^2).
3. Attitude lag: the tilt follows the command as a first-order lag of time
   constant ``tau_att`` = 1/6 s (attitude PID kp 6 1/s over a much faster
   rate loop). With the velocity loop's gain g * 25 deg ~ 4.3 1/s this closes
   to the second-order velocity response of thesis-notes section 4: natural
   frequency sqrt(4.28 * 6) ~ 5.1 rad/s, damping 6 / (2 * 5.1) ~ 0.59.
4. Acceleration g tan(tilt) minus linear drag ``drag * v``.
5. Yaw: the commanded rate is integrated into a yaw setpoint; the yaw follows
   it with a first-order lag ``tau_yaw`` (~0.17 s), its rate clipped to
   ``yaw_rate_max`` and its change of rate to ``yaw_accel_max``, so a fast
   reversal of the commanded rate takes time.
6. Commander watchdog: a setpoint older than 0.5 s is replaced by "level"
   (tilt 0, yaw rate 0: the drone coasts); older than 2 s the motors stop.
7. Hover wander: the velocity loop holds the *estimated* velocity at the
   setpoint, and the estimate's bias wanders, so the drone's true velocity
   is the loop's plus a drift, an Ornstein-Uhlenbeck process per world axis
   (``drift_sd``, ``drift_tau``; :func:`drift_step`), fitted to the thesis's
   avoid-stop hovers (:mod:`catchme.eval.studies.hover_fit`). The runner adds
   it to the position; nothing in the drone knows it.

The tilt is kept in the world frame (toward +x, +y): the attitude loop's body
frame rotates with yaw, a second-order effect the velocity loop corrects.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import NamedTuple

import numpy as np

G = 9.81


@dataclass(frozen=True)
class FlightParams:
    """Flight-model parameters; each default's source is on its line."""

    kp: float = 25.0  # deg per m/s, firmware pidVelX/Y kp
    ki: float = 1.0  # deg per m, firmware pidVelX/Y ki
    tilt_max: float = 20.0  # deg, firmware rLimit/pLimit
    i_limit: float = 20.0  # deg, cap on ki * integral; choice (anti wind-up)
    tau_att: float = 1.0 / 6.0  # s, attitude lag: 1 / firmware roll/pitch attitude kp 6
    drag: float = 0.13  # 1/s, linear drag: tilt held at steady speed in the recordings
    tau_yaw: float = 0.17  # s, yaw lag time constant (notes 4, estimate)
    yaw_rate_max: float = math.radians(360.0)  # rad/s, choice
    yaw_accel_max: float = math.radians(1000.0)  # rad/s^2, choice: makes reversals slow
    watchdog_level: float = 0.5  # s, firmware COMMANDER_WDT_TIMEOUT_STABILIZE
    watchdog_stop: float = 2.0  # s, firmware COMMANDER_WDT_TIMEOUT_SHUTDOWN
    dt: float = 0.01  # s, physics step (100 Hz, the firmware's position loop)
    drift_sd: float = 0.021  # m/s per axis, hover wander: fitted on avoid-stop (studies.hover_fit); 0 turns it off
    drift_tau: float = 5.0  # s, its time constant: fitted on avoid-stop (studies.hover_fit)


# Uncertain parameters drawn per run, uniform in these ranges (choice: about
# +-25 % around the gain-derived estimates of thesis-notes section 4; tau_att
# reaches down to 0.11 s because recorded speed steps rise a little faster
# than the 1/6 s lag gives, drag spans the recorded 0.13 1/s; docs/simulator.md).
RANDOMISED = {
    "tau_att": (0.11, 0.21),
    "drag": (0.07, 0.2),
    "tau_yaw": (0.13, 0.22),
}


class FlightState(NamedTuple):
    """Drone state; world frame, SI units.

    x, y : position (m); z : height (m, held); vx, vy : velocity (m/s);
    tx, ty : tilt toward +x/+y (rad);
    ix, iy : velocity-PID integrals (m); yaw, yaw_rate : heading (rad) and
    its rate (rad/s); yaw_sp : yaw setpoint (rad); age : time since the last
    setpoint (s).
    """

    x: float
    y: float
    z: float
    vx: float = 0.0
    vy: float = 0.0
    tx: float = 0.0
    ty: float = 0.0
    ix: float = 0.0
    iy: float = 0.0
    yaw: float = 0.0
    yaw_rate: float = 0.0
    yaw_sp: float = 0.0
    age: float = 0.0


def initial_state(x, y, z, yaw=0.0) -> FlightState:
    """A drone hovering still at (x, y, z) with heading ``yaw`` (m, rad)."""
    return FlightState(float(x), float(y), float(z), yaw=float(yaw), yaw_sp=float(yaw))


def sample_params(base: FlightParams, rng: np.random.Generator, ranges=None) -> FlightParams:
    """Draw the uncertain parameters of one run.

    Parameters
    ----------
    base : FlightParams
        Fixed values.
    rng : numpy.random.Generator
        Random source.
    ranges : dict or None
        Name -> (low, high); ``RANDOMISED`` when None. A zero-width range fixes it.

    Returns
    -------
    FlightParams
    """
    ranges = RANDOMISED if ranges is None else ranges
    draws = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in sorted(ranges.items())}
    return replace(base, **draws)


def step(s: FlightState, p: FlightParams, cmd, fresh: bool) -> FlightState:
    """Advance the drone by one physics step ``p.dt``.

    Parameters
    ----------
    s : FlightState
        Current state.
    p : FlightParams
        Parameters.
    cmd : tuple of float
        Held body-frame setpoint (vx, vy, yaw_rate) in m/s, m/s, rad/s.
    fresh : bool
        True when ``cmd`` arrived at this step (resets the watchdog).

    Returns
    -------
    FlightState
    """
    dt = p.dt
    age = 0.0 if fresh else s.age + dt
    if age >= p.watchdog_level:
        # Levelled: tilt command 0, yaw rate 0, integrals reset (firmware).
        cx = cy = 0.0
        ix = iy = 0.0
        yaw_sp = s.yaw
        r_cmd = 0.0
    else:
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        bx, by, r_cmd = cmd
        ex = c * bx - sn * by - s.vx
        ey = sn * bx + c * by - s.vy
        ilim = p.i_limit / max(p.ki, 1e-9)
        ix = min(max(s.ix + ex * dt, -ilim), ilim)
        iy = min(max(s.iy + ey * dt, -ilim), ilim)
        lim = p.tilt_max
        cx = math.radians(min(max(p.kp * ex + p.ki * ix, -lim), lim))
        cy = math.radians(min(max(p.kp * ey + p.ki * iy, -lim), lim))
        yaw_sp = s.yaw_sp + r_cmd * dt
    # First-order attitude lag, exact discretisation.
    k = 1.0 - math.exp(-dt / p.tau_att)
    tx, ty = s.tx + k * (cx - s.tx), s.ty + k * (cy - s.ty)
    ax = G * math.tan(tx) - p.drag * s.vx
    ay = G * math.tan(ty) - p.drag * s.vy
    vx, vy = s.vx + ax * dt, s.vy + ay * dt
    x, y = s.x + vx * dt, s.y + vy * dt
    # Yaw: first-order pull toward the setpoint, rate and rate-change limited.
    want = (yaw_sp - s.yaw) / p.tau_yaw
    want = min(max(want, -p.yaw_rate_max), p.yaw_rate_max)
    dr = p.yaw_accel_max * dt
    rate = min(max(want, s.yaw_rate - dr), s.yaw_rate + dr)
    yaw = s.yaw + rate * dt
    return FlightState(x, y, s.z, vx, vy, tx, ty, ix, iy, yaw, rate, yaw_sp, age)


def drift_step(b, p: FlightParams, xi):
    """Advance the hover drift ``b`` (world (bx, by), m/s) by ``p.dt``: an exact
    Ornstein-Uhlenbeck step, ``xi`` two standard normal draws.

    Returns
    -------
    tuple of float
    """
    a = math.exp(-p.dt / p.drift_tau)
    q = math.sqrt(1.0 - a * a) * p.drift_sd
    return (a * b[0] + q * float(xi[0]), a * b[1] + q * float(xi[1]))


def motors_stopped(s: FlightState, p: FlightParams) -> bool:
    """True once the watchdog has cut the motors (setpoint older than 2 s)."""
    return s.age >= p.watchdog_stop


def param_names():
    """Names of the :class:`FlightParams` fields (for scenario validation)."""
    return [f.name for f in fields(FlightParams)]
