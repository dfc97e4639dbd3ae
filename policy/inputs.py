"""Guarding a policy's scalar inputs: a bad yaw or time never reaches a stage."""
from __future__ import annotations

import math


class InputGuard:
    """Clean the (yaw, t) pair a policy step receives.

    A non-finite or non-numeric yaw is replaced by the last good one (0 at
    first); a non-finite, non-numeric or non-increasing time advances the last
    one by ``period``.

    Parameters
    ----------
    period : float
        The frame period (s), 1/15 for the VL53L5CX at 8x8.
    """

    def __init__(self, period: float):
        self.period = period
        self.reset()

    def reset(self) -> None:
        self.yaw = 0.0
        self.t: float | None = None

    def clean(self, yaw, t) -> tuple[float, float, float]:
        """Returns (yaw, t, elapsed), elapsed being the time since the last step
        (one period at the first step, at most 1 s)."""
        try:
            yaw = float(yaw)
        except (TypeError, ValueError):
            yaw = math.nan
        try:
            t = float(t)
        except (TypeError, ValueError):
            t = math.nan
        if math.isfinite(yaw):
            self.yaw = yaw
        if not math.isfinite(t) or (self.t is not None and t <= self.t):
            t = self.period if self.t is None else self.t + self.period
        elapsed = self.period if self.t is None else min(t - self.t, 1.0)
        self.t = t
        return self.yaw, t, elapsed
