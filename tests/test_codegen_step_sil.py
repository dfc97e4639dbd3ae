"""Software in the loop: the C step (``thesis-c``) against the Python policy on
simulated frame sequences, and its harness registration.

A shadow policy flies the Python ``HeuristicPolicy(as_flown)`` through the
simulator and steps the C on the very same (float32) inputs each frame, so the
two see one frame sequence (closed-loop outcomes: ``catchme reproduce --policy
thesis --policy thesis-c``, docs/codegen.md)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from codegen.step import CStepPolicy
from policy import HeuristicPolicy, HeuristicSettings, Variant

AS_FLOWN = HeuristicSettings.as_flown()


class Shadow:
    """Flies ``main``; steps ``other`` alongside and records the differences."""

    def __init__(self, main, other):
        self.main, self.other, self.errors = main, other, []

    def reset(self):
        self.main.reset()
        self.other.reset()

    def step(self, frames, yaw, t):
        f = None if frames is None else np.asarray(frames, dtype=np.float32).astype(float)
        a, b = self.main.step(f, yaw, t), self.other.step(f, yaw, t)
        self.errors.append(max(abs(a.vx - b.vx), abs(a.vy - b.vy), abs(a.yaw_rate - b.yaw_rate)))
        return a

    def diagnostics(self):
        return self.main.diagnostics()


@pytest.mark.parametrize("protocol", ["detection", "focus", "avoid-stop", "open-space", "maze"])
def test_simulated_sequences_match_python(protocol):
    from eval.harness import PROTOCOLS
    from eval.harness.simhook import scenario_for
    from eval.sim.runner import run_episode

    p = PROTOCOLS[protocol]
    variant = p.policies[0] if p.policies else "full"
    cell = p.make_cells(variant)[0]
    sc = scenario_for(cell)
    sc = dataclasses.replace(sc, duration=min(sc.duration, 40.0))
    errors = []
    for seed in range(2):
        sh = Shadow(HeuristicPolicy(AS_FLOWN, Variant(variant)), CStepPolicy(AS_FLOWN, variant))
        run_episode(sc, sh, seed, log_frames=False, stop_on_crash=False)
        errors += sh.errors
    e = np.array(errors)
    assert len(e) > 100
    assert (e <= 1e-3).mean() >= 0.99, f"{(e <= 1e-3).mean():.4f} within 1e-3 over {len(e)} steps"


@pytest.mark.parametrize("protocol, variant", [("focus", "focus"), ("avoid-stop", "avoid"), ("open-space", "full")])
def test_thesis_c_is_registered_per_protocol_variant(protocol, variant):
    from eval.harness import PROTOCOLS
    from eval.harness.policies import build_policy

    cell = PROTOCOLS[protocol].make_cells("thesis-c")[0]
    pol = build_policy(cell)
    assert isinstance(pol, CStepPolicy) and pol.variant == variant
    cmd = pol.step(np.full((4, 8, 8), math.nan), 0.0, 0.1)
    assert (cmd.vx, cmd.vy) == (0.0, 0.0)
