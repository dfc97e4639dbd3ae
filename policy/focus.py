"""The yaw focus PID (thesis section 4.3; the C app's ``c-app/focus.c``
PID_Controller behind the settings ``focus.error_table``, ``focus.yaw_limit``,
``focus.integral_reset_columns``, ``focus.anti_windup``,
``focus.stale_last_error``, ``focus.pid_persists``, ``focus.skip_first``)."""
from __future__ import annotations

import numpy as np

from catchme.policy.frames import COLUMN_ANGLES
from catchme.policy.settings import HeuristicSettings


def focus_error(center_col: int, settings: HeuristicSettings) -> float:
    """Angular offset of the object's centre column from the sensor centre (rad).

    Zero when the centre is one of the centre columns (3 or 4): the thesis's
    converged state (Figure 4.7). Positive when the object is left of centre,
    so a positive (counter-clockwise) yaw rate turns toward it. With
    ``focus.error_table`` set, that table's entry for the column (C: 4, 2.5, 1,
    0, 0, -1, -2.5, -4, in degrees).
    """
    if settings.focus.error_table is not None:
        return float(settings.focus.error_table[center_col])
    if center_col in settings.focus.deadband_columns:
        return 0.0
    return float(COLUMN_ANGLES[center_col])


def pid_step(error: float, dt: float | None, last_error: float, integral: float,
             center_col: int | None, settings: HeuristicSettings) -> tuple[float, float]:
    """One PID step, pure.

    Parameters
    ----------
    error : float
        This step's error (rad).
    dt : float or None
        Time since the previous step (s); None or <= 0: no integral, no D term.
    last_error : float
        The previous step's error (rad); ignored with ``focus.stale_last_error``
        (the C differences against a ``lastErr`` that stays 0).
    integral : float
        The integral so far (rad s).
    center_col : int or None
        The centre column, for ``focus.integral_reset_columns``.
    settings : HeuristicSettings

    Returns
    -------
    (yaw_rate, integral) : float, float
        The yaw rate (rad/s), clipped to ``focus.yaw_limit`` (or
        ``limits.max_yaw_rate``), and the new integral.
    """
    s = settings
    derivative = 0.0
    if dt is not None and dt > 0:
        integral += error * dt
        prev = 0.0 if s.focus.stale_last_error else last_error
        derivative = (error - prev) / dt
    if center_col in s.focus.integral_reset_columns:
        integral = 0.0
    u = s.focus.kp * error + s.focus.ki * integral + s.focus.kd * derivative
    lim = s.limits.max_yaw_rate if s.focus.yaw_limit is None else s.focus.yaw_limit
    if s.focus.anti_windup and abs(u) > lim and dt is not None and dt > 0:
        integral -= error * dt  # anti-windup: undo the step
    return float(_clip(u, lim)), integral


def _clip(x, lim: float):
    """``np.clip(x, -lim, lim)`` of a scalar (NaN stays NaN, -0.0 stays -0.0)."""
    return lim if x > lim else (-lim if x < -lim else x)


class FocusPID:
    """PID on the yaw rate driving the object's centre column to the centre.

    Parameters
    ----------
    settings : HeuristicSettings
        Uses ``focus.kp``, ``focus.ki``, ``focus.kd``, ``limits.max_yaw_rate`` and the
        focus-as-flown fields (see :func:`pid_step`).
    """

    def __init__(self, settings: HeuristicSettings | None = None):
        self.settings = settings or HeuristicSettings()
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0
        self._last_error: float | None = None
        self._last_t: float | None = None
        self.output = 0.0

    def update(self, error: float, t: float, center_col: int | None = None) -> float:
        """One PID step; returns the yaw rate (rad/s), clipped to the bound.

        With ``focus.skip_first``, the first step after :meth:`reset` only
        stores its time and returns the held output.
        """
        s = self.settings
        if self._last_t is None and s.focus.skip_first:
            self._last_t = t
            return self.output
        dt = None if self._last_t is None else t - self._last_t
        last = 0.0 if self._last_error is None else self._last_error
        self.output, self._integral = pid_step(error, dt, last, self._integral, center_col, s)
        self._last_error, self._last_t = error, t
        return self.output
