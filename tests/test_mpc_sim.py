"""The MPC in closed loop in the simulator (catchme.eval.sim), short fixed-seed episodes."""
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim import load, run_episode
from catchme.mpc import MpcPolicy


def _through(speed):
    sc = load("avoid-through")
    p0 = sc.people[0]
    # run_in off: ``speed`` is the walker's peak, not the thesis's run-in measure.
    return replace(sc, people=(replace(p0, options={**p0.options, "speed": speed, "run_in": None}),))


@pytest.mark.parametrize("seed", [7, 8])
def test_mpc_avoid_dodges_a_person_walking_through_at_2_5(seed):
    """Person at a 2.5 m/s peak walking on through the drone's start to the wall behind:
    the escape direction is sideways (lateral preference, hysteresis), so the
    drone survives with room to spare; the solver never falls back."""
    pol = MpcPolicy(variant="avoid")
    tr = run_episode(_through(2.5), pol, seed, log_frames=False)
    assert tr.outcome == "survived", (tr.outcome, tr.flight_time)
    assert tr.min_separation > 0.15
    assert pol.fallbacks == 0
    c = np.asarray(tr.commands)
    assert np.all(np.isfinite(c)) and np.all(np.abs(c[:, :2]) <= pol.settings.model.max_speed + 1e-9)


def test_mpc_focus_variant_never_translates():
    sc = replace(load("focus"), duration=4.0)
    pol = MpcPolicy(variant="focus")
    tr = run_episode(sc, pol, 7, log_frames=False)
    c = np.asarray(tr.commands)
    assert np.all(c[:, :2] == 0.0) and np.any(np.abs(c[:, 2]) > 0.1)
    assert pol.fallbacks == 0
