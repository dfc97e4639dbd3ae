"""The thesis's heuristic control policy: perception, focus PID and basic
avoidance behind one ``step(frames, yaw, t) -> Command``."""
from __future__ import annotations

import math

import numpy as np

from catchme.policy.decision import Decider, Decision
from catchme.policy.focus import FocusPID, _clip, focus_error
from catchme.policy.frames import FRAME_PERIOD
from catchme.policy.inputs import InputGuard
from catchme.policy.perception import Perceiver
from catchme.policy.settings import FocusExit, HeuristicSettings
from catchme.policy.types import Command, Perception, State, Variant


class HeuristicPolicy:
    """The heuristic of thesis chapter 4.

    Parameters
    ----------
    settings : HeuristicSettings, optional
    variant : Variant or str
        ``FULL`` (SEARCH/FOCUS + avoidance), ``SEARCH_ONLY`` (rotate, switch to
        FOCUS, then hold), ``FOCUS_ONLY`` (SEARCH/FOCUS with the yaw PID, no
        translation) or ``AVOID_ONLY`` (basic avoidance alone, no rotation).

    Notes
    -----
    Bad input never crashes ``step``: an invalid frame set is all-invalid, a
    non-finite yaw is replaced by the last good one, a non-finite or
    non-increasing time advances the last one by a frame period. The command is
    always finite and within ``limits.max_speed`` and ``limits.max_yaw_rate``.
    """

    def __init__(self, settings: HeuristicSettings | None = None, variant: Variant | str = Variant.FULL):
        self.settings = settings or HeuristicSettings()
        self.variant = Variant(variant)
        self.perceiver = Perceiver(self.settings, detect=self.variant is not Variant.AVOID_ONLY)
        self.focus = FocusPID(self.settings)
        self.inputs = InputGuard(FRAME_PERIOD)
        self.decider = Decider(self.settings)
        self.reset()

    def reset(self) -> None:
        self.perceiver.reset()
        self.focus.reset()
        self.inputs.reset()
        self.decider.reset()
        self.perception: Perception | None = None
        self.decision: Decision | None = None
        self.command = Command()

    def start_focus(self, sensor: int) -> None:
        """Begin the next flight in FOCUS on ``sensor`` (0-3); call after
        :meth:`reset` (:meth:`catchme.policy.perception.Perceiver.start_focus`)."""
        self.perceiver.start_focus(sensor)

    @property
    def state(self) -> State:
        return self.perceiver.state

    def _yaw_rate(self, p: Perception) -> float:
        s, v = self.settings, self.variant
        if v is Variant.AVOID_ONLY:
            return 0.0
        if self.state is State.SEARCH:
            if not s.focus.pid_persists:  # the C never resets its PID (a bug, kept as a setting)
                self.focus.reset()
            return s.machine.search_yaw_rate
        if v is Variant.SEARCH_ONLY:
            return 0.0
        if self.perceiver.just_detected:  # c-app/mapping.c: yaw_rate = 0 on detection
            self.focus.output = 0.0
        feat = self.perceiver.focus_features
        if feat is None:  # lost for now: keep turning the way the object went
            return self.focus.output
        return self.focus.update(focus_error(feat.center_col, s), self.inputs.t, feat.center_col)

    def _avoid(self) -> bool:
        v = self.variant
        if v is Variant.AVOID_ONLY:
            return True
        if v is not Variant.FULL:
            return False
        return self.state is State.FOCUS or self.settings.machine.avoid_in_search

    def step(self, frames, yaw, t) -> Command:
        """One control step at a new frame set.

        Parameters
        ----------
        frames : array_like, shape (4, 8, 8)
            Distances (m), NaN (or any invalid value) for invalid zones.
        yaw : float
            The drone's yaw estimate (rad, CCW).
        t : float
            Frame time (s).

        Returns
        -------
        Command
            Body-frame vx, vy (m/s) and yaw rate (rad/s).
        """
        s = self.settings
        yaw, t, _ = self.inputs.clean(yaw, t)
        p = self.perceiver.update(frames, yaw, t)
        yaw_rate = self._yaw_rate(p)
        vx = vy = 0.0
        avoid = self._avoid()
        # FocusExit.QUIET_FRAMES: the decision ends FOCUS, so it runs in FOCUS
        # in every variant (the C runs avoidance in FOCUS always); only the
        # variants that translate fly its velocity.
        quiet_exit = s.machine.focus_exit is FocusExit.QUIET_FRAMES and self.state is State.FOCUS
        if avoid or quiet_exit:
            d = self.decider.step(p.smoothed, p.blind)
            self.decision = d
            if avoid:
                vx, vy = d.vx, d.vy
            self.perceiver.end_frame(d.avoiding)
        else:
            self.decider.idle()
            self.decision = None
        speed = math.hypot(vx, vy)
        if speed > s.limits.max_speed:
            vx, vy = vx * s.limits.max_speed / speed, vy * s.limits.max_speed / speed
        yaw_rate = float(_clip(yaw_rate, s.limits.max_yaw_rate))
        cmd = Command(vx, vy, yaw_rate)
        if not all(math.isfinite(x) for x in (vx, vy, yaw_rate)):  # defensive: never emit NaN
            cmd = Command()
        self.perception, self.command = p, cmd
        return cmd

    def diagnostics(self) -> dict:
        """The last step's internals, for logs and plots."""
        p, d = self.perception, self.decision
        tr = p.tracked if p is not None else None
        return {
            "state": self.state.value,
            "moving_sensor": self.perceiver.moving_sensor,
            "just_detected": self.perceiver.just_detected,
            "smoothed": None if p is None else p.smoothed.copy(),
            "max_poc": None if d is None else d.max_poc,
            "min_segment": None if d is None else d.min_segment,
            "segment": None if d is None else d.segment,
            "tracked_bearing": None if tr is None else tr.bearing,
            "tracked_distance": None if tr is None else tr.distance,
        }
