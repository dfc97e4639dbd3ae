"""The blind-gap protocols: avoid-stop's approach at an angle off the front sensor's axis."""
import math

import pytest

from catchme.eval.harness import simhook
from catchme.eval.harness.protocols import BLIND_GAP_ANGLES, BLIND_GAP_SPEEDS, PROTOCOLS, Metric
from catchme.eval.cli.reproduce import policy_name


@pytest.mark.parametrize("pid, variant", [("blind-gap", "avoid"), ("blind-gap-full", "full")])
def test_cells_cover_angle_by_speed_in_one_variant(pid, variant):
    p = PROTOCOLS[pid]
    assert p.metric is Metric.BINARY and p.thesis == {} and p.score_rule == "survival"
    cells = p.make_cells("mpc")
    assert {(c.params["approach_angle_deg"], c.params["approach_speed"]) for c in cells} == {
        (float(a), float(v)) for a in BLIND_GAP_ANGLES for v in BLIND_GAP_SPEEDS}
    assert {c.variant for c in cells} == {variant} and {c.scenario for c in cells} == {"avoid-stop"}
    assert policy_name("thesis", p) == variant  # the heuristic of that variant, as flown


@pytest.mark.parametrize("angle", [0.0, 9.0, 27.0, 45.0])
def test_the_person_starts_at_the_angle_off_the_front_axis(angle):
    cell = next(c for c in PROTOCOLS["blind-gap"].make_cells("avoid")
                if c.params["approach_angle_deg"] == angle and c.params["approach_speed"] == 1.5)
    sc = simhook.scenario_for(cell)
    px, py = sc.people[0].options["start"]
    bearing = math.atan2(py - sc.start[1], px - sc.start[0]) - sc.yaw
    assert math.degrees((bearing + math.pi) % (2 * math.pi) - math.pi) == pytest.approx(angle)
    assert sc.people[0].options["speed"] == 1.5
    head_on = simhook.scenario_for(PROTOCOLS["avoid-stop"].make_cells("avoid")[0])
    assert sc.people[0].options["start"] == head_on.people[0].options["start"]  # the same walk, the drone turned
