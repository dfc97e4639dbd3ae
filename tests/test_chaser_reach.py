"""The chaser's reach (the closest it comes) and the closest approaches of the
chase logs it is fitted to (catchme.eval.sim.people.Chaser,
catchme.eval.studies.people_fit.fit_reach)."""
import numpy as np
import pytest

from catchme.eval.data import flights
from catchme.eval.sim import load
from catchme.eval.sim.people import Chaser, PersonParams
from catchme.eval.sim.world import World
from catchme.eval.studies import people_fit as pf

OPEN = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))


def chaser(reach, x=-3.0, seed=0):
    return Chaser((x, 0.0), 0.5, 0.8, 2.0, 0.0, np.random.default_rng(seed), PersonParams(reaction=0.0), OPEN,
                  None, commit_distance=0.5, standoff=0.0, reach=reach)


@pytest.mark.parametrize("reach, x, moves", [
    ((0.0, 0.0), -0.4, True),   # no reach: walks (lunges) into the drone
    ((0.7, 0.7), -0.4, False),  # inside its reach: stands facing it
    ((0.7, 0.7), -0.9, True),   # approaching, not yet at arm's length
    ((0.3, 0.3), -0.4, True),   # a shorter reach: still closing
])
def test_reach_stops_the_chaser(reach, x, moves):
    p = chaser(reach, x)
    heading, speed = p.desired(0.0, (0.0, 0.0))
    assert heading == pytest.approx(0.0, abs=1e-9) and (speed > 0) == moves


def test_reach_interrupts_a_lunge():
    p = chaser((0.6, 0.6), -0.45)
    p.reach_range = (0.0, 0.0)   # lunge first, as a chaser without reach
    assert p.desired(0.0, (0.0, 0.0))[1] > 0 and p.commit_until > 0.0
    p.reach_range, p.reach = (0.6, 0.6), 0.6
    assert p.desired(0.01, (0.0, 0.0))[1] == 0.0


def test_reach_is_redrawn_per_approach():
    p = chaser((0.6, 0.9), -0.95)
    p.desired(0.0, (0.0, 0.0))
    first = p.reach
    p.x = -2.0
    p.desired(0.1, (0.0, 0.0))   # out beyond 1 m: the approach ends
    p.x = -0.95
    p.desired(0.2, (0.0, 0.0))   # a new approach, a new draw
    assert 0.6 <= first <= 0.9 and 0.6 <= p.reach <= 0.9 and p.reach != first


def test_a_chaser_with_reach_never_touches_a_still_drone():
    p = chaser((0.66, 0.9), -3.0)
    for k in range(1500):
        p.step(k * 0.01, 0.01, (0.0, 0.0))
    assert 0.6 < -p.x < 0.95


@pytest.mark.parametrize("sep, want", [
    ([2.0, 0.9, 0.5, 0.8, 2.0, 0.95, 0.7, 1.5], [0.5, 0.7]),
    ([2.0, 0.5, 2.0], []),                      # one sample is not an approach
    ([0.9, np.nan, 0.4, 0.3, 2.0], [0.3]),      # a gap ends a stretch
])
def test_approach_minima(sep, want):
    sep = np.asarray(sep, float)
    t = np.arange(sep.size) * 0.05
    got = pf.approach_minima(t, np.zeros((sep.size, 2)), np.column_stack([sep, np.zeros(sep.size)]))
    assert got == pytest.approx(want)


def test_shipped_chasers_carry_the_reach():
    for name in ("open-space", "maze", "cage"):
        assert load(name).people[0].options["reach"] == (0.66, 0.9), name


needs_logs = pytest.mark.skipif(flights.data_root() is None,
                                reason="thesis flight logs not found (set CATCHME_SHARED)")


@needs_logs
def test_reach_fit_from_the_logs():
    r = pf.fit_reach([flights.load_run(n) for n in pf.CHASE_HELD_IN + pf.CHASE_HELD_OUT])
    assert r["reach"] == [0.66, 0.9]
    assert len(r["held in"]) == 16 and len(r["held out"]) == 11
    assert min(r["held in"]) > 0.3            # nobody walked into the flying drone
    assert r["held out check"]["below"] < 0.2  # the held-out people kept at least as far


def test_fit_reach_needs_the_held_in_runs():
    with pytest.raises(ValueError, match="held-in"):
        pf.fit_reach([])
