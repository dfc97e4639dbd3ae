"""The synthetic closed-loop scenes of catchme.eval.studies.scenes (shared by the MPC tests,
the golden file and ``catchme bench mpc``)."""
import numpy as np
import pytest

from catchme.eval.studies.scenes import circling


def test_circling_scene_speed_and_radius():
    """The scene helper itself: 2 m/s on the circle, at the radius, after the walk-in."""
    ts = np.arange(1.3, 6.9, 0.01)
    pos = np.array([circling(t, 0.75) for t in ts])
    r = np.hypot(*(pos - 3.5).T)
    np.testing.assert_allclose(r, 0.75, atol=1e-9)
    speed = np.hypot(*np.diff(pos, axis=0).T) / 0.01
    assert np.median(speed) == pytest.approx(2.0, rel=0.01)
