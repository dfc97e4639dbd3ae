"""catchme.eval.studies.catches.closing on hand-made trajectories."""
from types import SimpleNamespace

import numpy as np
import pytest

from catchme.eval.studies.catches import closing


def _traj(drone_v, person_v):
    t = np.arange(0.0, 1.0001, 0.01)
    d = np.outer(t, drone_v)
    p = np.array([1.0, 0.0]) + np.outer(t, person_v)
    pose = np.column_stack([d, np.zeros((t.size, 4))])
    return SimpleNamespace(t=t, pose=pose, people=p[:, None, :])


@pytest.mark.parametrize("drone_v, person_v, want", [
    ((0.5, 0.0), (0.0, 0.0), (0.5, 0.0)),     # flown into a still person
    ((0.0, 0.0), (-0.5, 0.0), (0.0, 0.5)),    # a person walking into a still drone
    ((0.0, 0.3), (0.0, 0.3), (0.0, 0.0)),     # side by side: nobody closes
])
def test_closing_speeds(drone_v, person_v, want):
    assert closing(_traj(drone_v, person_v)) == pytest.approx(want, abs=1e-6)
