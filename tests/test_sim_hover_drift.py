"""The hover's wander: the flight model's drift step, the runner's use of it,
the walker that aims at the drone where it hovers, and the fit
(catchme.eval.sim.flight.drift_step, catchme.eval.studies.hover_fit)."""
import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.data import flights
from catchme.eval.sim import run_episode
from catchme.eval.sim.flight import FlightParams, drift_step
from catchme.eval.sim.people import Approach, PersonParams
from catchme.eval.sim.scenario import ScenarioError, parse
from catchme.eval.sim.world import World
from catchme.eval.studies import hover_fit as hf

OPEN = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))
ROOM = '[room]\nrectangle = [-5.0, -5.0, 5.0, 5.0]\nceiling = 3.0\n'


class Hold:
    def step(self, frames, yaw, t):
        return (0.0, 0.0, 0.0)


def _hover(extra="", duration=4.0):
    return parse(tomllib.loads(f"duration = {duration}\n{ROOM}\n[drone]\nstart = [0.0, 0.0]\n{extra}"))


def test_drift_step_is_a_stationary_ou_process():
    p = FlightParams(drift_sd=0.02, drift_tau=2.0)
    rng = np.random.default_rng(1)
    b, xs = (0.0, 0.0), []
    for xi in rng.standard_normal((200_000, 2)):
        b = drift_step(b, p, xi)
        xs.append(b[0])
    x = np.array(xs[20_000:])
    assert x.std() == pytest.approx(0.02, rel=0.05)
    lag = int(round(2.0 / p.dt))  # one time constant: correlation 1/e
    assert np.corrcoef(x[:-lag], x[lag:])[0, 1] == pytest.approx(math.exp(-1), abs=0.06)


def test_no_drift_holds_the_point_and_the_default_wanders_as_fitted():
    still = run_episode(_hover("[flight]\ndrift_sd = 0.0"), Hold(), 0, log_frames=False)
    assert np.abs(still.pose[:, :2]).max() == 0.0
    # 60 seeds of a 4 s hover: each axis's displacement variance is the fit's
    # (hover_fit.displacement_var, without Vicon's noise), within its sampling spread
    p = FlightParams()
    d = np.array([run_episode(_hover(), Hold(), s, log_frames=False).pose[-1, :2] for s in range(60)])
    want = hf.displacement_var(4.0, {"drift_sd": p.drift_sd, "drift_tau": p.drift_tau, "vicon_sd": 0.0})
    ratio = float((d ** 2).mean()) / want  # chi-square, 120 degrees of freedom: 95 % within 0.76-1.27
    assert 0.7 < ratio < 1.35


def test_drift_is_deterministic_and_leaves_the_other_draws_alone():
    sc = _hover()
    a, b = (run_episode(sc, Hold(), 3, log_frames=False) for _ in range(2))
    assert np.array_equal(a.pose, b.pose)
    off = run_episode(replace(sc, flight=replace(sc.flight, drift_sd=0.0)), Hold(), 3, log_frames=False)
    assert a.params == off.params  # flight parameters, latency, start yaw: the same draws


@pytest.mark.parametrize("table, match", [
    ("[flight]\ndrift_sd = -0.01", r"flight\.drift_sd: -0.01 is outside"),
    ("[flight]\ndrift_tau = 0.0", r"flight\.drift_tau: 0.0 is outside"),
    ("[randomise]\ndrift_tau = [0.0, 1.0]", r"randomise\.drift_tau\.low: 0.0 is outside"),
])
def test_bad_drift_settings_are_named(table, match):
    with pytest.raises(ScenarioError, match=match):
        _hover(table)


def test_the_walker_aims_at_the_drone_until_near_then_keeps_its_line():
    w = Approach((-5.0, 0.0), (0.0, 0.0), 1.0, 0.0, False, PersonParams(), OPEN, aim_until=2.0)
    w.step(0.0, 0.01, (0.0, 0.5))  # the drone has wandered 0.5 m sideways
    assert tuple(w.target) == (0.0, 0.5)
    assert w.dir == pytest.approx(math.atan2(0.5, 5.0))
    t = 0.0
    while math.hypot(w.x, w.y - 0.5) > 2.0:
        t += 0.01
        w.step(t, 0.01, (0.0, 0.5))
    w.step(t, 0.01, (0.0, 0.5))
    w.step(t + 0.01, 0.01, (1.0, -1.0))  # within 2 m: the line no longer follows the drone
    assert tuple(w.target) == (0.0, 0.5)
    fixed = Approach((-5.0, 0.0), (0.0, 0.0), 1.0, 0.0, False, PersonParams(), OPEN)
    fixed.step(0.0, 0.01, (0.0, 0.5))
    assert tuple(fixed.target) == (0.0, 0.0) and fixed.dir == 0.0


def _ou_stretches(p, n_runs, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_runs):
        cov = hf.increment_cov(n - 1, p)
        c = np.linalg.cholesky(cov)
        z = c @ rng.standard_normal((n - 1, 2))
        out.append(np.vstack([np.zeros(2), np.cumsum(z, axis=0)]))
    return out


def test_fit_recovers_a_known_wander_and_the_check_can_fail():
    p = {"drift_sd": 0.02, "drift_tau": 4.0, "vicon_sd": 0.0005}
    got = hf.fit(_ou_stretches(p, 40, 80, 0))
    assert got["drift_sd"] == pytest.approx(0.02, rel=0.3)
    assert got["drift_tau"] == pytest.approx(4.0, rel=0.5)
    runs = {f"r{i}": [s] for i, s in enumerate(_ou_stretches(p, 30, 80, 1))}
    assert hf.check(got, runs)["ks_p"] > 0.01
    wrong = dict(got, drift_sd=got["drift_sd"] * 4)  # four times the wander: every PIT low
    assert hf.check(wrong, runs)["ks_p"] < 0.01


@pytest.mark.slow
def test_the_shipped_wander_is_the_avoid_stop_fit_and_holds_out_of_sample():
    if flights.data_root() is None:
        pytest.skip("shared/data/thesis-flights is absent (set CATCHME_SHARED)")
    groups = hf.load()
    p = hf.fit([s for st in groups[hf.FIT_GROUP].values() for s in st])
    assert p["drift_sd"] == pytest.approx(FlightParams().drift_sd, abs=0.0005)
    assert p["drift_tau"] == pytest.approx(FlightParams().drift_tau, abs=0.1)
    held = {n: st for g, runs in groups.items() if g != hf.FIT_GROUP for n, st in runs.items()}
    assert len(held) >= 10
    assert hf.check(p, held)["ks_p"] > 0.05


def test_a_following_circle_keeps_its_radius_about_a_wandering_drone():
    from catchme.eval.sim.people import Circle
    for follow, near in ((True, True), (False, False)):
        c = Circle((0.0, 0.0), 1.0, 1.0, 0.0, 1e9, np.random.default_rng(0), PersonParams(), OPEN, follow=follow)
        d = []
        for k in range(2000):  # 20 s, the drone wandering 0.4 m off
            drone = (0.4 * math.sin(0.1 * k * 0.01), 0.0)
            c.step(k * 0.01, 0.01, drone)
            d.append(math.hypot(c.x - drone[0], c.y - drone[1]))
        assert (np.abs(np.array(d[500:]) - 1.0).max() < 0.1) == near
