"""People fitted to the thesis's Vicon logs (catchme.eval.studies.people_fit): the statistics
on synthetic tracks with known answers, the Circle behaviour's new options, the
calibration hook, and the fit on the real focus runs (skipped without the logs)."""
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from catchme.eval.sim import calibration
from catchme.eval.data import flights
from catchme.eval.studies import people_fit as pf
from catchme.eval.sim.people import Circle, PersonParams
from catchme.eval.sim.scenario import load

ROOT = Path(__file__).resolve().parents[1]


def synthetic_flight(speed=1.0, radius=2.0, start=3.0, reverse_every=5.0, duration=30.0,
                     gap=None, hz=37.0):
    """A helmet walking in from ``start`` to a ``radius`` circle at ``speed``,
    reversing every ``reverse_every`` s, around a drone at (1, -1); irregular
    sampling (jittered ``hz``), optionally a tracking gap."""
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.6, 1.4, int(duration * hz)) / hz)
    t_in = (start - radius) / speed
    r = np.where(t < t_in, start - speed * t, radius)
    # angular position: integrate the tangential speed with reversals after the walk-in
    sense = np.where(((t - t_in) // reverse_every) % 2 == 0, 1.0, -1.0)
    omega = np.where(t < t_in, 0.0, sense * speed / radius)
    ang = np.concatenate([[0.0], np.cumsum(omega[1:] * np.diff(t))])
    centre = np.array([1.0, -1.0])
    pos = np.column_stack([centre[0] + r * np.cos(ang), centre[1] + r * np.sin(ang), np.full(t.size, 1.7)])
    if gap is not None:
        keep = (t < gap[0]) | (t > gap[1])
        t, pos = t[keep], pos[keep]
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (t.size, 1))
    helmet = flights.clean_body(t, pos, quat)
    dpos = np.tile([centre[0], centre[1], 1.0], (t.size, 1))
    drone = flights.clean_body(t, dpos, quat)
    return flights.Flight(name="synthetic", group="focus", path=Path("synthetic"), drone=drone, helmet=helmet)


@pytest.mark.parametrize("speed, radius, start, every, gap", [
    (1.0, 2.0, 3.0, 5.0, None),
    (0.7, 1.5, 2.5, 7.5, None),
    (0.8, 2.0, 2.8, 6.0, (12.0, 14.0)),
])
def test_circle_stats_recover_a_known_walker(speed, radius, start, every, gap):
    st = pf.circle_stats([pf.track_of(synthetic_flight(speed, radius, start, every, gap=gap))])
    assert st["speed_median"] == pytest.approx(speed, rel=0.03)
    assert st["dist_mean"] == pytest.approx(radius, abs=0.02)
    assert st["start_dist"] == pytest.approx(start, abs=0.05)
    assert st["dist_sd"] < 0.05
    assert st["lateral_accel_median"] == pytest.approx(speed ** 2 / radius, rel=0.06)
    circling = 30.0 - (start - radius) / speed
    lost = 0 if gap is None else 1  # a reversal inside the gap is not seen
    assert st["reversals"] in range(int(circling // every) - 1 - lost, int(circling // every) + 1)


def test_track_never_bridges_a_gap():
    tr = pf.track_of(synthetic_flight(gap=(12.0, 14.0)))
    inside = (tr.t > 12.1) & (tr.t < 13.9)
    outside = (tr.t < 11.9) | (tr.t > 14.1)
    assert np.isnan(tr.rel[inside]).all() and np.isfinite(tr.rel[outside]).all()


def test_timescale_of_an_ou_process():
    """The correlation time of a simulated OU distance is recovered."""
    rng = np.random.default_rng(1)
    tau, n = 1.5, 20000
    a = math.exp(-pf.DT / tau)
    x = np.zeros(n)
    for k in range(1, n):
        x[k] = a * x[k - 1] + math.sqrt(1 - a * a) * rng.standard_normal()
    assert pf._timescale(pf._acf([x - x.mean()], int(pf.ACF_MAX_LAG / pf.DT))) == pytest.approx(tau, rel=0.15)


# ------------------------------------------------------------------ Circle options


def circler(**kw):
    from catchme.eval.sim.world import World

    world = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))
    rng = np.random.default_rng(3)
    return Circle((0.0, 0.0), 2.0, 0.8, 0.0, 6.0, rng, PersonParams(), world, **kw), rng


def walk(p, seconds=60.0, dt=0.01):
    """Distances to the centre per step; ``p.flips`` counts the reversals."""
    r, p.flips, sense = [], 0, p.sense
    for k in range(int(seconds / dt)):
        p.step(k * dt, dt, (0.0, 0.0))
        r.append(math.hypot(*p.xy))
        p.flips += p.sense != sense
        sense = p.sense
    return np.array(r)


@pytest.mark.parametrize("kw, same_stream", [({}, True), ({"start_offset": 0.5}, True),
                                             ({"radius_sd_frac": 0.1}, False)])
def test_circle_defaults_draw_nothing_extra(kw, same_stream):
    """Without wander the generator sees only the reversal draws (old streams kept)."""
    p, rng = circler(**kw)
    walk(p)
    ref = np.random.default_rng(3)
    for _ in range(p.flips + 1):
        ref.exponential(6.0)
    assert (ref.random() == rng.random()) == same_stream


def test_circle_defaults_hold_the_radius():
    assert (Circle.DEFAULTS["radius_sd_frac"], Circle.DEFAULTS["start_offset"]) == (0.0, 0.0)
    p, _ = circler()
    assert np.abs(walk(p)[300:] - 2.0).max() < 0.05


@pytest.mark.parametrize("frac, tau", [(0.05, 1.0), (0.1, 1.0), (0.1, 3.0)])
def test_circle_radial_wander(frac, tau):
    p, _ = circler(radius_sd_frac=frac, radius_tau=tau)
    r = walk(p, 300.0)[500:]
    assert r.std() == pytest.approx(frac * 2.0, rel=0.35)
    assert abs(r.mean() - 2.0) < 0.1


@pytest.mark.parametrize("offset", [0.5, 0.8])
def test_circle_starts_outside_and_walks_in(offset):
    p, _ = circler(start_offset=offset)
    assert math.hypot(*p.xy) == pytest.approx(2.0 + offset)
    r = walk(p, 10.0)
    assert np.abs(r[-300:] - 2.0).max() < 0.05


@pytest.mark.parametrize("vals, want", [({"circle_speed": 0.78}, 0.78), ({}, 0.78)])
def test_calibration_sets_the_circle_speed(vals, want):
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.simhook import scenario_for

    cell = PROTOCOLS["focus"].make_cells()[0]
    sc = scenario_for(cell, vals or None)
    assert sc.people[0].options["speed"] == want
    assert sc.people[0].options["radius_sd_frac"] == load("focus").people[0].options["radius_sd_frac"]


def test_circle_speed_must_be_positive():
    with pytest.raises(calibration.CalibrationError, match=r"values\.circle_speed = 0 is outside \(0"):
        calibration.check({"values": {"circle_speed": 0}})


# ------------------------------------------------------------------ the real logs

needs_logs = pytest.mark.skipif(flights.data_root() is None,
                                reason="thesis flight logs not found (set CATCHME_SHARED)")


def _focus_fit():
    return pf.fit_focus([flights.load_run(n) for n in pf.FOCUS_RUNS])


@pytest.fixture(scope="module")
def focus_fit(study_cache):
    return study_cache(_focus_fit, modules=(pf.__name__,), data=flights.data_root())


@pytest.mark.slow
@needs_logs
@pytest.mark.parametrize("run, lo, hi", [("yaw1", 0.55, 0.8), ("yaw2", 0.85, 1.1)])
def test_focus_runs_speed(focus_fit, run, lo, hi):
    assert lo < focus_fit["runs"][run]["speed_median"] < hi


@pytest.mark.slow
@needs_logs
def test_focus_fit_is_what_ships(focus_fit):
    """The fitted options are the ones in focus.toml and the calibration file,
    and the simulated walker matches the held-in statistics."""
    opts = focus_fit["options"]
    shipped = tomllib.loads((ROOT / "eval/scenarios/focus.toml").read_text())["people"][0]
    for key, value in opts.items():
        assert shipped[key] == pytest.approx(value), key
    vals = calibration.values()
    assert vals["circle_speed"] == pytest.approx(opts["speed"])
    assert vals["circle_reversal_interval"] == pytest.approx(opts["reversal_interval"])
    assert vals["circle_lateral_accel"] == pytest.approx(focus_fit["lateral_accel_cap"])
    assert focus_fit["lateral_accel_cap"] == pytest.approx(
        max(r["lateral_accel_median"] for r in focus_fit["runs"].values()), abs=0.005)
    fit, held = focus_fit["fit"], focus_fit["pooled"]
    for key, rel in (("dist_sd_frac", 0.2), ("dist_tau", 0.25), ("speed_median", 0.05),
                     ("start_offset", 0.1), ("reversal_interval", 0.2)):
        assert fit[key] == pytest.approx(held[key], rel=rel), key


def test_cli_without_logs_is_one_line(tmp_path):
    env = {"CATCHME_FLIGHTS": str(tmp_path), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    res = subprocess.run([sys.executable, "-m", "catchme.eval.cli", "fit-people", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, cwd=ROOT, env=env)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "thesis flight logs not found" in res.stderr


# ------------------------------------------------------------------ approach profile


def synthetic_approach(peak=2.0, ramp=2.0, brake=1.0, stop_at=0.0, dt=0.027):
    """A known profile: from rest 5 m out, linear ramp to ``peak``, then constant
    deceleration ``peak / brake`` to stop ``stop_at`` m past the target (0, 0)."""
    a_brake = peak / brake
    t, x, v, out = 0.0, -5.0, 0.0, []
    while t < 12.0:
        to_stop = stop_at - x
        want = min(peak, peak * t / ramp, math.sqrt(2 * a_brake * max(to_stop, 0.0)))
        v = min(want, v + peak / ramp * dt)
        x += v * dt
        out.append((t, x, v))
        t += dt
    t, x, v = np.array(out).T
    return t, np.column_stack([x, np.zeros_like(x)]), v


@pytest.mark.parametrize("peak, ramp, brake, stop_at", [(2.0, 2.0, 1.0, 0.0), (1.5, 3.0, 0.8, 0.3),
                                                        (2.5, 2.5, 1.2, -0.2)])
def test_approach_stats_recover_a_known_profile(peak, ramp, brake, stop_at):
    t, xy, v = synthetic_approach(peak, ramp, brake, stop_at)
    st = pf.approach_stats(t, xy, v, (0.0, 0.0))
    assert st["peak"] == pytest.approx(peak, rel=0.01)
    assert st["ramp_time"] == pytest.approx(ramp, rel=0.05)
    assert st["brake_time"] == pytest.approx(brake, rel=0.1)
    assert st["stop_offset"] == pytest.approx(stop_at, abs=0.05)
    assert np.nanmax(st["profile"]) == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("name, inside", [("approach1", True), ("approach2", False),
                                          ("approachThrough9", True), ("approachThrough10", False)])
def test_held_in_subset_is_the_odd_runs(name, inside):
    assert pf.held_in(name) == inside


def walker(**kw):
    from catchme.eval.sim.people import Approach
    from catchme.eval.sim.world import World

    world = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))
    p = Approach((-5.0, 0.0), (0.0, 0.0), 2.0, 0.0, False, PersonParams(), world, **kw)
    xs, vs = [], []
    for k in range(1000):
        p.step(k * 0.01, 0.01, (0.0, 0.0))
        xs.append(p.x)
        vs.append(p.speed)
    return np.array(xs), np.array(vs)


@pytest.mark.parametrize("kw, t_peak, stop_x", [
    ({}, 2.0 / 3.0, 0.0),                                   # today: the acceleration limit
    ({"ramp_time": 2.0}, 2.0, 0.0),
    ({"ramp_time": 4.0, "peak_margin": 2.0}, 3.0, 0.0),      # 5 m run-up: ramp shortened to 3 s
    ({"ramp_time": 1.0, "stop_offset": 0.5}, 1.0, 0.5),
    ({"ramp_time": 1.0, "stop_offset": -0.5}, 1.0, -0.5),
])
def test_approach_profile_options(kw, t_peak, stop_x):
    x, v = walker(**kw)
    first = int(np.flatnonzero(v >= 2.0 - 1e-9)[0])
    assert first * 0.01 == pytest.approx(t_peak, abs=0.03)
    assert x[-1] == pytest.approx(stop_x, abs=0.02) and v[-1] == 0.0


def test_brake_time_sets_the_braking_distance():
    x_fast, v_fast = walker(ramp_time=1.0, brake_time=0.5)
    x_slow, v_slow = walker(ramp_time=1.0, brake_time=2.0)
    start_brake = [x[int(np.flatnonzero(v >= 2.0 - 1e-9)[-1])] for x, v in ((x_fast, v_fast), (x_slow, v_slow))]
    # braking distance v^2 / (2 v / T) = v T / 2: 0.5 m and 2 m
    assert start_brake == pytest.approx([-0.5, -2.0], abs=0.05)


@pytest.fixture(scope="module")
def approach_fit():
    return pf.fit_approach([flights.load_run(n) for n in pf.STOP_RUNS + pf.THROUGH_RUNS])


@pytest.mark.slow
@needs_logs
def test_approach_fit_is_what_ships(approach_fit):
    """The fitted profiles are in the avoid-* scenarios and the held-out runs
    agree with the held-in ones (medians within the stated tolerances)."""
    for scen, group in (("avoid-stop", "stop"), ("avoid-wall", "stop"), ("avoid-through", "through")):
        shipped = tomllib.loads((ROOT / f"eval/scenarios/{scen}.toml").read_text())["people"][0]
        for key, value in approach_fit["options"][group].items():
            assert shipped[key] == pytest.approx(value), (scen, key)
    med = approach_fit["medians"]
    assert med["stop, held out"]["brake_time"] == pytest.approx(med["stop, held in"]["brake_time"], rel=0.2)
    assert med["stop, held out"]["stop_offset"] == pytest.approx(med["stop, held in"]["stop_offset"], abs=0.1)
    assert med["stop, fit"]["s_peak"] == pytest.approx(med["stop, held in"]["s_peak"], abs=0.2)
    assert med["through, fit"]["s_peak"] == pytest.approx(med["through, held in"]["s_peak"], abs=0.3)
    assert len(approach_fit["held_in"]) == 11 and len(approach_fit["held_out"]) == 10


# ------------------------------------------------------------------ chase distributions


def test_chase_stats_of_a_known_track():
    """A person 2 m from the drone for 10 s, then walking straight at it at
    0.5 m/s for 2 s (to 1 m), then standing: known speeds, separations, closing."""
    t = np.arange(0.0, 20.0, 0.01)
    x = np.where(t < 10, -2.0, np.where(t < 12, -2.0 + 0.5 * (t - 10), -1.0))
    person = np.column_stack([x, np.zeros_like(x)])
    st = pf.chase_stats([pf.track_from_arrays(t, person, np.zeros_like(person))])
    assert st["tracked_s"] == pytest.approx(20.0, abs=0.1)
    assert st["speed_p"][1] == pytest.approx(0.0, abs=1e-6) and st["speed_p"][3] == pytest.approx(0.5, abs=0.01)
    assert st["closing_p"][3] == pytest.approx(0.5, abs=0.01)
    assert (st["sep_p"][0], st["sep_p"][2]) == pytest.approx((1.0, 2.0), abs=0.01)
    assert st["frac_close"] == [0.0, 0.0]
    assert st["close_speed_p50"] is None and st["close_still"] is None  # never within 1 m


def test_chase_stats_of_a_person_standing_close():
    """Walking at 0.5 m/s from 2 m to 0.5 m (3 s), then standing 3 s: within 1 m
    the person walks 1 s and stands 3 s."""
    t = np.arange(0.0, 6.0, 0.01)
    x = np.where(t < 3, -2.0 + 0.5 * t, -0.5)
    person = np.column_stack([x, np.zeros_like(x)])
    st = pf.chase_stats([pf.track_from_arrays(t, person, np.zeros_like(person))])
    assert st["close_still"] == pytest.approx(0.75, abs=0.03)
    assert st["close_speed_p50"] == pytest.approx(0.0, abs=1e-6)


@needs_logs
@pytest.mark.parametrize("run, speed_lo, speed_hi", [("general1", 0.4, 0.6), ("test2", 0.5, 0.7)])
def test_chase_logs_median_speed(run, speed_lo, speed_hi):
    st = pf.chase_stats([pf.track_of(flights.load_run(run))])
    assert speed_lo < st["speed_p"][1] < speed_hi
    assert st["tracked_s"] > 30


# ------------------------------------------------------------------ chase fit


def test_chase_speeds_of_a_known_walk():
    """Walking 1 m/s for a quarter of the time, 0.2 m/s otherwise: mean 0.4, p90 1.0."""
    t = np.arange(0.0, 40.0, 0.01)
    v = np.where(t % 4.0 < 1.0, 1.0, 0.2)
    x = np.concatenate([[0.0], np.cumsum(v[1:] * np.diff(t))])
    person = np.column_stack([x, np.zeros_like(x)])
    got = pf.chase_speeds(pf.track_from_arrays(t, person, np.zeros_like(person)))
    assert got == pytest.approx({"mean_speed": 0.4, "peak_speed": 1.0}, abs=0.02)


STATS = {"sep_p": [1.0, 1.5, 2.5, 3.0], "closing_p": [-0.5, 0.0, 0.5, 1.0], "frac_close": [0.2, 0.03],
         "speed_p": [0.05, 0.5, 0.8, 1.1]}


@pytest.mark.parametrize("change, want", [
    ({}, 0.0),
    ({"sep_p": [2.0, 1.5, 2.5, 3.0]}, 1.0),  # p10 twice the target
    ({"closing_p": [-0.5, 0.3, 0.5, 1.0]}, 1.0),  # median closing one scale off
    ({"frac_close": [0.1, 0.03]}, 1.0),  # time within 1 m one scale off
    ({"speed_p": [0.05, 1.0, 0.8, 1.1]}, 1.0),  # median speed twice the target
    ({"sep_p": [1.0, 1.5, 2.5, 9.0], "closing_p": [-0.5, 0.0, 0.5, 5.0], "frac_close": [0.2, 0.5],
      "speed_p": [0.0, 0.5, 2.0, 3.0]}, 0.0),
])
def test_chase_error_weighs_what_it_says(change, want):
    """Only the 10/50/90th percentiles of separation and closing speed, the
    time within 1 m and the median speed count, each in its documented unit."""
    assert pf.chase_error({**STATS, **change}, STATS) == pytest.approx(want)


def _named(name, **kw):
    from dataclasses import replace

    return replace(synthetic_flight(**kw), name=name)


def test_fit_chase_picks_the_candidate_that_matches_the_logs():
    """A fake simulator that returns the held-in tracks only for one candidate
    (and a far-off chase otherwise): the fit finds it, speeds come from general1."""
    logs = [_named("general1", speed=0.5, radius=1.5), _named("maze1", speed=0.7, radius=1.2)]
    held = [pf.track_of(f) for f in logs]
    far = [pf.track_of(_named("x", speed=1.5, radius=4.0))]
    want = (pf.CHASE_REACTION_GRID[1], pf.CHASE_COMMIT_GRID[-1], pf.CHASE_STANDOFF_GRID[2])
    seen = []

    def simulate(reaction, commit_distance, standoff, mean_speed, peak_speed):
        seen.append((mean_speed, peak_speed))
        return held if (reaction, commit_distance, standoff) == want else far

    res = pf.fit_chase(logs, simulate)
    assert tuple(res["options"].values()) == want and res["fit_error"] == pytest.approx(0.0, abs=1e-9)
    assert set(seen) == {tuple(res["speeds"]["open-space"].values())}
    assert res["speeds"]["open-space"]["mean_speed"] == pytest.approx(0.5, abs=0.03)
    assert res["speeds"]["maze"]["mean_speed"] == pytest.approx(0.7, abs=0.03)
    assert len(res["grid"]) == len(pf.CHASE_REACTION_GRID) * len(pf.CHASE_COMMIT_GRID) * len(pf.CHASE_STANDOFF_GRID)


def test_fit_chase_needs_the_held_in_runs():
    with pytest.raises(ValueError, match=r"missing \['maze1'\]"):
        pf.fit_chase([_named("general1")], lambda *a, **k: [])


def chaser(standoff, mean=0.5, peak=0.8, seed=0):
    from catchme.eval.sim.people import Chaser
    from catchme.eval.sim.world import World

    world = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))
    return Chaser((-3.0, 0.0), mean, peak, 2.0, 0.0, np.random.default_rng(seed),
                  PersonParams(reaction=0.0), world, None, commit_distance=0.5, standoff=standoff)


@pytest.mark.parametrize("standoff, v_draw, moves", [
    (0.0, 0.3, True),  # no stand-off: always presses on
    (2.0, 0.3, False),  # inside the stand-off, slow draw: holds, facing the drone
    (2.0, 0.7, True),  # inside the stand-off, fast draw: a burst
    (1.0, 0.3, True),  # stand-off smaller than the distance: presses on
])
def test_chaser_standoff(standoff, v_draw, moves):
    p = chaser(standoff)
    p.x = -1.5
    p.desired(0.0, (0.0, 0.0))  # first call draws the speed
    p.v = v_draw
    heading, speed = p.desired(0.01, (0.0, 0.0))
    assert heading == pytest.approx(0.0, abs=1e-9) and (speed > 0) == moves


def test_chaser_standoff_default_keeps_the_old_chaser():
    from catchme.eval.sim.people import Chaser

    assert Chaser.DEFAULTS["standoff"] == 0.0


@pytest.mark.parametrize("vals, want", [({}, 0.0), ({"chaser_standoff": 1.5}, 1.5)])
def test_calibration_sets_the_standoff(vals, want):
    sc = calibration.apply(load(ROOT / "eval/scenarios/open-space.toml"), vals)
    assert sc.people[0].options.get("standoff", 0.0) == want


@needs_logs
@pytest.mark.parametrize("protocol, run", [("open-space", "general1"), ("maze", "maze1")])
def test_long_chase_speeds_are_the_logs(protocol, run):
    """The protocols' pursuer speeds are the logged chase's (the logs outrank the prose)."""
    from catchme.eval.harness.protocols import PROTOCOLS

    got = pf.chase_speeds(pf.track_of(flights.load_run(run)))
    params = PROTOCOLS[protocol].make_cells()[0].params
    assert (params["pursuer_speed"], params["pursuer_peak_speed"]) == (got["mean_speed"], got["peak_speed"])


def test_cage_speeds_are_the_thesis_on_the_corrected_scale():
    from catchme.eval.harness.protocols import PROTOCOLS, SPEED_FACTOR

    params = PROTOCOLS["cage"].make_cells()[0].params
    assert (params["pursuer_speed"], params["pursuer_peak_speed"]) == pytest.approx(
        (2.5 * SPEED_FACTOR, 3.0 * SPEED_FACTOR), abs=0.005)


def test_chase_fit_is_what_ships():
    """The committed chase fit (docs/people-fit/chase.json) is the calibration file's chaser."""
    import json

    fit = json.loads((ROOT / "docs/people-fit/chase.json").read_text())
    vals = calibration.values()
    for key, value in fit["options"].items():
        if key == "reach":  # a scenario option of the chasers, not a calibration value
            for name in ("open-space", "maze", "cage"):
                assert list(load(ROOT / f"eval/scenarios/{name}.toml").people[0].options["reach"]) == value, name
            continue
        assert vals[key] == pytest.approx(value), key
    assert "general1, maze1" in calibration.load()["provenance"]["chaser"]
