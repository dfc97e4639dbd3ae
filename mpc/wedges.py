"""Keep a threat that has been seen out of the sensors' blind wedges.

The four ToF sensors look along 0, 90, 180 and 270 deg with +-22.5 deg fields
of view, so four 45 deg wedges between them are blind. A person who walks in
along a wedge is seen late, and one who has been seen can slip into a wedge
as the drone turns or dodges. :class:`WedgeKeeper` remembers the world
bearing of the last threat seen (the tracked object in FOCUS; in the
avoidance-only variant, the segment that closes fastest) and gives the yaw
change that puts the *nearest* sensor axis on it; ``MpcPolicy`` makes that
the yaw reference while the memory lasts (docs/mpc.md, "Blind gaps").

Everything is scalar arithmetic with one bounded loop (32 segments), so the
C port is a line per line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from catchme.policy.avoidance import BLIND, N_SEGMENTS, SEGMENT_ANGLES, SEGMENT_WIDTH
from catchme.policy.frames import N_SENSORS

#: Angle between neighbouring sensor axes (rad): catchme.policy.frames.SENSOR_ANGLES are evenly spaced.
AXIS_STEP = 2 * math.pi / N_SENSORS


@dataclass(frozen=True)
class WedgeSettings:
    """Settings of the wedge keeper.

    Attributes
    ----------
    enabled : bool
        False (default): the keeper never gives a reference (the MPC as
        before); docs/mpc.md "Blind gaps" has the measurement behind it.
    hold_time : float
        How long (s) the bearing of a threat is kept after it was last seen.
    deadband : float
        No turn while the threat lies within this angle (rad) of a sensor
        axis; beyond it the reference turns only the excess, so that the
        quantised bearing (segments of 11.25 deg) does not dither the yaw;
        default one segment (``catchme.policy.avoidance.SEGMENT_WIDTH``).
    closing_min : float
        Avoidance-only variant: a seen segment whose free distance shrinks
        faster than this (m/s, its own closing speed) is a threat.
    max_range : float
        Avoidance-only variant: closing segments farther than this (m) are
        left out (a far wall's noise, not a person).
    max_turn_rate : float
        Avoidance-only variant: no closing sighting while the drone turns
        faster than this (rad/s): the closing speeds take out the drone's
        translation, not its rotation, so a wall seen obliquely reads as
        closing while the drone turns (the keeper would chase its own turn).
    """

    enabled: bool = False
    hold_time: float = 1.5
    deadband: float = SEGMENT_WIDTH
    closing_min: float = 0.5
    max_range: float = 3.0
    max_turn_rate: float = math.radians(10.0)

    def __post_init__(self):
        checks = (("hold_time", self.hold_time >= 0.0, ">= 0"),
                  ("deadband", 0.0 <= self.deadband < 0.25 * math.pi, "in [0, pi/4)"),
                  ("closing_min", self.closing_min >= 0.0, ">= 0"),
                  ("max_range", self.max_range > 0.0, "> 0"),
                  ("max_turn_rate", self.max_turn_rate >= 0.0, ">= 0"))
        for name, ok, what in checks:
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                raise ValueError(f"WedgeSettings.{name} must be finite and {what}, got {value!r}")


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def axis_offset(bearing: float) -> float:
    """Signed angle (rad) from the nearest sensor axis to ``bearing`` (body
    frame), in [-pi/4, pi/4]: 0 on an axis, +-pi/4 mid-wedge."""
    b = _wrap(float(bearing))
    return _wrap(b - AXIS_STEP * math.floor(b / AXIS_STEP + 0.5))


def yaw_offset(bearing: float, deadband: float) -> float:
    """The yaw change (rad, CCW) that brings ``bearing`` to within
    ``deadband`` of its nearest sensor axis (0 when it already is)."""
    off = axis_offset(bearing)
    excess = abs(off) - deadband
    return math.copysign(excess, off) if excess > 0.0 else 0.0


def closing_bearing(closing, free, settings: WedgeSettings, yaw_rate: float = 0.0) -> float | None:
    """Body bearing (rad) of the seen segment closing fastest, or None.

    Only segments with a closing speed above ``closing_min`` and a finite
    free distance within ``max_range`` count (``closing``, ``free``: the
    MPC's ``segment_closing`` and ``Perception.free_distance``, 32 each),
    and none while ``|yaw_rate|`` (rad/s) exceeds ``max_turn_rate``.
    """
    c = np.asarray(closing, float).ravel()
    f = np.asarray(free, float).ravel()
    if c.size != N_SEGMENTS or f.size != N_SEGMENTS or not abs(yaw_rate) <= settings.max_turn_rate:
        return None
    best, best_c = -1, settings.closing_min
    for j in range(N_SEGMENTS):
        if BLIND[j] or not (math.isfinite(c[j]) and math.isfinite(f[j])) or f[j] > settings.max_range:
            continue
        if c[j] > best_c:
            best, best_c = j, float(c[j])
    return None if best < 0 else float(SEGMENT_ANGLES[best])


class WedgeKeeper:
    """Remember a threat's world bearing; the yaw change that keeps it in view.

    Parameters
    ----------
    settings : WedgeSettings, optional
    """

    def __init__(self, settings: WedgeSettings | None = None):
        self.settings = settings or WedgeSettings()
        self.reset()

    def reset(self) -> None:
        self.world_bearing = math.nan  # rad, of the last threat seen
        self.seen_at = -math.inf  # s

    def update(self, yaw: float, t: float, bearing: float | None) -> float | None:
        """One frame: note a sighting, return the yaw offset to fly.

        Parameters
        ----------
        yaw : float
            The drone's yaw (rad).
        t : float
            Frame time (s).
        bearing : float or None
            The threat's body bearing this frame (rad); None: not seen.

        Returns
        -------
        float or None
            The yaw change (rad, CCW, in [-pi/4, pi/4]) that puts the nearest
            sensor axis on the remembered threat (0 inside the dead band);
            None when disabled or nothing was seen within ``hold_time``.
        """
        s = self.settings
        if not s.enabled:
            return None
        if bearing is not None and math.isfinite(bearing) and math.isfinite(yaw):
            self.world_bearing, self.seen_at = _wrap(yaw + bearing), float(t)
        if not math.isfinite(self.world_bearing) or not t - self.seen_at <= s.hold_time:
            return None
        return yaw_offset(self.world_bearing - yaw, s.deadband)
