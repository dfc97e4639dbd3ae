"""A user's own policies and episode functions, named from the command line as
``LABEL=plugin_policies:Hover`` (tests/ is on sys.path, as for killresume)."""
from dataclasses import dataclass

from catchme.policy import HOVER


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

    from catchme.eval.harness import toy_episode

    time.sleep(0.05)
    return toy_episode(cell, seed)


class MpcCFloat32Yaw:
    """``mpc-c`` (full variant: the open space's) given its yaw rounded to
    float32, nothing else changed: the closed-loop control of docs/codegen.md
    (how far a float32-sized input change alone parts two 120 s chases)::

        PYTHONPATH=tests catchme reproduce --protocol open-space --policy mpc-c \\
            --policy mpc-c-f32=plugin_policies:MpcCFloat32Yaw --runs 50 --out OUT
        python -m catchme.codegen.step OUT mpc-c-f32
    """

    variant = "full"

    def __init__(self):
        import numpy as np

        from catchme.codegen.policy_solver import CSolverAdapter
        from catchme.mpc import MpcPolicy, MpcSettings

        settings = MpcSettings()
        self.inner = MpcPolicy(settings, variant=self.variant, solver=CSolverAdapter(settings))
        self._f32 = np.float32

    def reset(self):
        self.inner.reset()

    def step(self, frames, yaw, t):
        return self.inner.step(frames, float(self._f32(yaw)), t)

    def diagnostics(self):
        return self.inner.diagnostics()

    @property
    def fallbacks(self):
        return self.inner.fallbacks
