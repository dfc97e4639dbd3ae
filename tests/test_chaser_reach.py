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


# ------------------------------------------------------------------ at_reach = "pass", hold_off = "circle"

def passer(reach=(0.7, 0.7), x=-3.0, y=0.0, **kw):
    return Chaser((x, y), 0.5, 0.8, 2.0, 0.0, np.random.default_rng(0), PersonParams(reaction=0.0), OPEN,
                  None, commit_distance=0.5, standoff=kw.pop("standoff", 0.0), reach=reach, at_reach="pass", **kw)


def test_a_passing_chaser_walks_past_a_still_drone_and_comes_back():
    """Beside a drone that never moves (one turning in SEARCH): it never stands,
    never comes nearer than its reach less the turn, and comes back again and again."""
    p = passer(y=0.05)
    sep, speed = [], []
    for k in range(3000):  # 30 s
        p.step(k * 0.01, 0.01, (0.0, 0.0))
        sep.append(np.hypot(p.x, p.y))
        speed.append(p.speed)
    sep, speed = np.array(sep), np.array(speed)
    close = sep < 1.0
    assert close.any() and sep.min() > 0.45
    assert np.mean(speed[close] < 0.1) < 0.1  # walking, not standing, within 1 m
    approaches = np.count_nonzero(np.diff(close.astype(int)) == 1)
    assert approaches >= 3


def test_a_standing_chaser_stands_at_reach_beside_the_same_drone():
    p = chaser((0.7, 0.7), -3.0)
    for k in range(1500):
        p.step(k * 0.01, 0.01, (0.0, 0.0))
    assert p.speed == 0.0


def test_holding_off_walks_round_the_drone_when_asked():
    for mode, moving in (("stand", False), ("circle", True)):
        p = Chaser((-2.0, 0.0), 0.5, 0.8, 2.0, 0.0, np.random.default_rng(0), PersonParams(reaction=0.0), OPEN,
                   None, commit_distance=0.5, standoff=2.5, hold_off=mode)
        p.v, p.next_draw = 0.3, 99.0  # a draw below the mean: holding off
        heading, speed = p.desired(0.0, (0.0, 0.0))
        assert (speed > 0) == moving
        if moving:
            assert abs(np.cos(heading)) < 1e-9  # square to the drone


@pytest.mark.parametrize("key, value", [("at_reach", "run"), ("hold_off", "dance")])
def test_unknown_chaser_modes_are_named(key, value):
    import copy
    import tomllib

    from catchme.eval.sim.scenario import SCENARIO_DIR, ScenarioError, parse
    d = tomllib.loads((SCENARIO_DIR / "open-space.toml").read_text())
    d = copy.deepcopy(d)
    d["people"][0][key] = value
    with pytest.raises(ScenarioError, match=rf"people\[0\]: {key} = '{value}': expected one of"):
        parse(d)


def test_shipped_chasers_pass_and_circle():
    for name in ("open-space", "maze", "cage"):
        o = load(name).people[0].options
        assert (o["at_reach"], o["hold_off"]) == ("pass", "circle"), name
