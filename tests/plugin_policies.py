"""A user's own policies and episode functions, named from the command line as
``LABEL=plugin_policies:Hover`` (tests/ is on sys.path, as for killresume)."""
from dataclasses import dataclass

from policy import HOVER


@dataclass(frozen=True)
class HoverSettings:
    """Tunables of :class:`Hover`: in a settings dataclass, so they join the rows' tree."""

    level: float = 0.0


class Hover:
    """Hovers in place whatever it sees."""

    def __init__(self, settings: HoverSettings | None = None):
        self.settings = settings or HoverSettings()

    def step(self, frames, yaw, t):
        return HOVER


def always_raises(cell, seed):
    """An episode function that fails every run."""
    raise RuntimeError("this episode always fails")


def slow_episode(cell, seed):
    """The toy episode, 50 ms a run: time to press Ctrl-C midway."""
    import time

    from eval.harness import toy_episode

    time.sleep(0.05)
    return toy_episode(cell, seed)
