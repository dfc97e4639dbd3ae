"""The yaw focus PID (thesis section 4.3)."""
from __future__ import annotations

import numpy as np

from policy.frames import COLUMN_ANGLES
from policy.settings import HeuristicSettings


def focus_error(center_col: int, settings: HeuristicSettings) -> float:
    """Angular offset of the object's centre column from the sensor centre (rad).

    Zero when the centre is one of the centre columns (3 or 4): the thesis's
    converged state (Figure 4.7). Positive when the object is left of centre,
    so a positive (counter-clockwise) yaw rate turns toward it.
    """
    if center_col in settings.focus_deadband_columns:
        return 0.0
    return float(COLUMN_ANGLES[center_col])


class FocusPID:
    """PID on the yaw rate driving the object's centre column to the centre.

    Parameters
    ----------
    settings : HeuristicSettings
        Uses ``focus_kp``, ``focus_ki``, ``focus_kd`` and ``max_yaw_rate``.
    """

    def __init__(self, settings: HeuristicSettings | None = None):
        self.settings = settings or HeuristicSettings()
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0
        self._last_error: float | None = None
        self._last_t: float | None = None
        self.output = 0.0

    def update(self, error: float, t: float) -> float:
        """One PID step; returns the yaw rate (rad/s), clipped to the bound."""
        s = self.settings
        dt = None if self._last_t is None else t - self._last_t
        derivative = 0.0
        if dt is not None and dt > 0:
            self._integral += error * dt
            derivative = (error - self._last_error) / dt
        u = s.focus_kp * error + s.focus_ki * self._integral + s.focus_kd * derivative
        lim = s.max_yaw_rate
        if abs(u) > lim and dt is not None and dt > 0:  # anti-windup: undo the step
            self._integral -= error * dt
        self._last_error, self._last_t = error, t
        self.output = float(np.clip(u, -lim, lim))
        return self.output
