"""catchme.eval.studies.chase_side.behind_share on hand-made tracks."""
import math

import numpy as np
import pytest

from catchme.eval.studies.chase_side import behind_share

T = np.arange(0.0, 2.0, 0.05)


def _drone(vx=0.5):
    return np.column_stack([vx * T, np.zeros_like(T)])


@pytest.mark.parametrize("person_offset, want", [
    ((-1.0, 0.0), 1.0),   # following it: behind
    ((1.0, 0.0), 0.0),    # ahead of it: the drone flies at the person
    ((-0.5, 0.8), 1.0),   # behind and to the side
])
def test_behind_share(person_offset, want):
    d = _drone()
    share, n = behind_share(T, d, d + np.array(person_offset))
    assert n == len(T) and share == pytest.approx(want)


def test_far_or_still_do_not_count():
    d = _drone()
    share, n = behind_share(T, d, d + np.array([-3.0, 0.0]))   # beyond 2 m
    assert n == 0 and math.isnan(share)
    still = np.zeros((len(T), 2))
    assert behind_share(T, still, still + np.array([0.5, 0.0]))[1] == 0  # a hovering drone has no motion
