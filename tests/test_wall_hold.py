"""The wall-hold study's measures, and the shipped avoid-wall scenario holding its point."""
from types import SimpleNamespace

import numpy as np
import pytest

from catchme.eval.studies import wall_hold as wh


def _traj(drone, person):
    drone, person = np.asarray(drone, float), np.asarray(person, float)
    pose = np.column_stack([drone, np.zeros((len(drone), 4))])
    return SimpleNamespace(pose=pose, people=person[:, None, :])


@pytest.mark.parametrize("drone, person, drift", [
    # the person comes within 2 m at the third sample; the drone has moved 0.3 m by then
    ([[0, 0], [0.1, 0], [0.3, 0], [0.6, 0]], [[5, 0], [4, 0], [2.2, 0], [1, 0]], 0.3),
    # still drone: no drift
    ([[1, 1]] * 3, [[4, 1], [2.5, 1], [1.5, 1]], 0.0),
    # never near: the last sample
    ([[0, 0], [0, 0.2], [0, 0.5]], [[9, 0]] * 3, 0.5),
])
def test_drift_before(drone, person, drift):
    assert wh.drift_before(_traj(drone, person)) == pytest.approx(drift)


def test_at_distance_moves_the_drone_from_the_wall_behind():
    from catchme.eval.sim import load

    sc = wh.at_distance(load("avoid-wall"), 0.8)
    assert sc.start == (pytest.approx(sc.world.bounds[2] - 0.8), load("avoid-wall").start[1])


def test_shipped_avoid_wall_holds_its_point_as_flown():
    import catchme.policy as policy
    from catchme.eval.sim import load, run_episode

    pol = policy.HeuristicPolicy(policy.HeuristicSettings.as_flown(), variant=policy.Variant("avoid"))
    tr = run_episode(wh.still_air(load("avoid-wall")), pol, seed=0, log_frames=False)
    assert wh.drift_before(tr) < wh.HELD
    assert load("avoid-wall").world.bounds[2] - load("avoid-wall").start[0] == pytest.approx(1.0)
