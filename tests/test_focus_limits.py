"""catchme.eval.studies.focus_limits: the walker flies the speed asked for, whatever the turn cap."""
import pytest

from catchme.eval.studies import focus_limits as F


@pytest.mark.parametrize("radius, speed", [(0.5, 0.78), (0.5, 0.3), (1.0, 0.78), (2.0, 0.45)])
def test_the_walker_circles_at_the_asked_speed(radius, speed):
    cell, sc = F.cell_scenario(radius, speed)
    assert cell.params["radius"] == radius
    assert sc.people[0].options["speed"] == pytest.approx(speed)


def test_a_radius_the_protocol_lacks_is_refused():
    with pytest.raises(ValueError, match="the focus protocol has"):
        F.cell_scenario(0.7, 0.5)
