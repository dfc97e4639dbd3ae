"""The person's body as the sensors see it (catchme.eval.sim.body)."""
import math

import numpy as np
import pytest

from catchme.eval.sim.body import BodyKind, BodyParams, gait_phase, parts
from catchme.eval.sim.sensor import SensorParams, ToFDeck
from catchme.eval.sim.world import World


def open_room():
    return World(seg=np.array([[[9.0, -9], [9, 9]]]), zlo=np.zeros(1), zhi=np.full(1, 3.0),
                 reflectance=np.full(1, 0.8), floor=0.0, bounds=(-10, -10, 10, 10))


def test_cylinder_body_is_one_part_of_the_person():
    p = parts(1.0, 2.0, 0.3, 0.0, 0.21, 1.75, BodyParams(kind=BodyKind.CYLINDER))
    assert p.tolist() == [[1.0, 2.0, 0.21, 0.0, 1.75]]


def test_walker_stands_with_feet_together_and_swings_them_in_antiphase():
    b = BodyParams()
    still = parts(0.0, 0.0, 0.0, 0.0, 0.21, 1.75, b)
    assert still.shape == (9, 5)
    assert np.allclose(still[:, 0], 0.0)  # nothing ahead or behind at phase 0
    stride = parts(0.0, 0.0, 0.0, math.pi / 2, 0.21, 1.75, b)
    shins = stride[[1, 5]]
    assert shins[0, 0] == pytest.approx(b.step_length / 2)
    assert shins[1, 0] == pytest.approx(-b.step_length / 2)
    # Arms swing against their legs; the torso stays over the centre.
    assert stride[3, 0] < 0 < stride[7, 0]
    assert stride[0, :2].tolist() == [0.0, 0.0]
    # Heading rotates the whole body: walking along +y puts the swing on y.
    turned = parts(0.0, 0.0, math.pi / 2, math.pi / 2, 0.21, 1.75, b)
    assert turned[1, 1] == pytest.approx(b.step_length / 2)


def test_gait_phase_advances_pi_per_step():
    assert gait_phase(0.0, 0.65, 0.65) == pytest.approx(math.pi)
    assert gait_phase(math.pi, 0.65, 0.65) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("field, value", [("torso_radius", 0.0), ("step_length", -1.0), ("knee", 1.0)])
def test_bad_body_is_named(field, value):
    with pytest.raises(ValueError, match="body"):
        BodyParams(**{field: value})


def test_caster_sees_parts_between_their_bottom_and_top():
    deck = ToFDeck(SensorParams(subrays=1, incidence="none"))
    # One thin part hanging 0.9-1.1 m, 1.5 m ahead, drone at 1 m: only the
    # middle rows see it.
    part = np.array([[1.5, 0.0, 0.3, 0.9, 1.1]])
    d, _ = deck.ideal(open_room(), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), part)
    col = d[0, :, 3]
    hit = np.isfinite(col) & (col < 1.4)
    assert hit[3] and hit[4]
    assert not hit[0] and not hit[7]


def test_thin_parts_need_their_share_of_a_zone():
    """A part filling less than person_mix_min of a zone is not reported."""
    arm = np.array([[1.5, 1.5 * math.tan(math.radians(45 / 16)), 0.02, 0.0, 2.0]])  # on a sub-ray column  # 4 cm wide, one sub-ray column: 3 of 9 at most
    pose = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    seen = ToFDeck(SensorParams(incidence="none"))
    mixed = ToFDeck(SensorParams(incidence="none", person_mix_min=0.5))
    _, _, person = seen.ideal_full(open_room(), pose, arm)
    assert person.any()
    _, _, person = mixed.ideal_full(open_room(), pose, arm)
    assert not person.any()
