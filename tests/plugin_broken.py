"""Broken plug-in policies, one per mistake a user can make in their own class
(``--policy x=plugin_broken:NAME``; tests/ is on sys.path): the harness must
refuse each before the sweep, or turn it into a run error with its reason."""
import math

from catchme.policy import HOVER, Command


class NoStep:
    """Has no ``step``."""

    def act(self, frames, yaw, t):
        return HOVER


class NeedsArg:
    """A constructor that needs an argument the harness cannot give."""

    def __init__(self, gain):
        self.gain = gain

    def step(self, frames, yaw, t):
        return HOVER


class FailsToBuild:
    """A constructor that raises."""

    def __init__(self):
        raise RuntimeError("no licence for the controller")

    def step(self, frames, yaw, t):
        return HOVER


class RaisesAtOnce:
    """``step`` raises on the first frame."""

    def step(self, frames, yaw, t):
        raise ZeroDivisionError("my bug")


class RaisesMidRun:
    """``step`` raises after half a second of flight."""

    def step(self, frames, yaw, t):
        if t > 0.5:
            raise ZeroDivisionError("my bug after 0.5 s")
        return HOVER


class NanCommand:
    """Returns a NaN velocity after half a second."""

    def step(self, frames, yaw, t):
        return Command(math.nan, 0.0, 0.0) if t > 0.5 else HOVER


class InfCommand:
    """Returns an infinite yaw rate from the first frame."""

    def step(self, frames, yaw, t):
        return Command(0.0, 0.0, math.inf)


class TupleCommand:
    """Returns a plain tuple, not a ``Command``."""

    def step(self, frames, yaw, t):
        return (0.0, 0.0, 0.0)


class TextCommand:
    """Returns a Command whose fields are not numbers."""

    def step(self, frames, yaw, t):
        return Command("fast", 0.0, 0.0)


NOT_A_CLASS = 3
