"""The approach walker's run-in speed (the thesis's speed measure) and its
speed-dependent stop point (catchme.eval.sim.people, catchme.eval.studies.people_fit)."""
import math

import numpy as np
import pytest

from catchme.eval.data import flights
from catchme.eval.sim import scenario as scen
from catchme.eval.sim.people import Approach, PersonParams, run_in_peak, run_in_speed
from catchme.eval.sim.scenario import ScenarioError
from catchme.eval.sim.world import World
from catchme.eval.studies import people_fit as pf

OPEN = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0))
STOP = dict(ramp_time=2.4, peak_margin=2.06, brake_time=1.02, stop_offset=0.19)


def _walker(peak, **kw):
    return Approach((-5.0, 0.0), (0.0, 0.0), peak, 0.0, False, PersonParams(), OPEN, **{**STOP, **kw})


@pytest.mark.parametrize("speed", [0.8, 1.2, 1.6, 1.95, 2.5])
@pytest.mark.parametrize("window", [(3.08, 0.59), (2.0, 0.3)])
def test_run_in_peak_gives_the_asked_run_in_speed(speed, window):
    peak = run_in_peak((-5.0, 0.0), (0.0, 0.0), speed, window, False, PersonParams(), OPEN, **STOP)
    assert peak >= speed - 1e-9
    assert run_in_speed(_walker(peak), window) == pytest.approx(speed, abs=0.01)


def test_a_fast_walker_brakes_inside_the_window_so_its_peak_is_higher():
    """At 1 m/s the walker has ramped up and not yet braked over [3.08, 0.59]:
    run-in speed = peak; at 2.5 m/s it brakes inside it: the peak is higher."""
    lo = run_in_peak((-5.0, 0.0), (0.0, 0.0), 1.0, (3.08, 0.59), False, PersonParams(), OPEN, **STOP)
    hi = run_in_peak((-5.0, 0.0), (0.0, 0.0), 2.5, (3.08, 0.59), False, PersonParams(), OPEN, **STOP)
    assert lo == pytest.approx(1.0, abs=0.01)
    assert hi > 2.5 * 1.05


@pytest.mark.parametrize("window, what", [((0.5, 1.0), "far > near"), ((1.0, 1.0), "far > near"),
                                          ((6.0, 0.5), "only 5.00 m long")])
def test_bad_run_in_is_refused(window, what):
    with pytest.raises(ValueError, match=what):
        run_in_peak((-5.0, 0.0), (0.0, 0.0), 1.5, window, False, PersonParams(), OPEN, **STOP)


def test_a_speed_the_run_up_cannot_give_is_refused():
    with pytest.raises(ValueError, match="lengthen the run-up"):
        run_in_peak((-3.2, 0.0), (0.0, 0.0), 9.0, (3.08, 0.59), False, PersonParams(), OPEN, **STOP)


def test_scenario_with_a_bad_run_in_names_it(tmp_path):
    text = (scen.SCENARIO_DIR / "avoid-stop.toml").read_text().replace("run_in = [3.08, 0.59]", "run_in = [0.5, 2.0]")
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=r"people\[0\].*run_in = \[0.5, 2\]"):
        scen.load(str(p))


def _built(name, seed, **opts):
    sc = scen.load(name)
    spec = sc.people[0]
    o = {**spec.options, **opts}
    return Approach.build(o, spec.params, sc, np.random.default_rng(seed), {})


def test_stop_point_spread_and_slope():
    """Per run the stop point is drawn about stop_offset + slope (speed - ref)."""
    a = np.array([_built("avoid-stop", s, speed=1.49).stop_offset for s in range(400)])
    b = np.array([_built("avoid-stop", s, speed=1.99).stop_offset for s in range(400)])
    assert a.mean() == pytest.approx(0.19, abs=0.04) and a.std() == pytest.approx(0.27, rel=0.15)
    assert b.mean() - a.mean() == pytest.approx(0.67 * 0.5, abs=0.06)


def test_without_spread_the_stop_point_is_fixed_and_no_draw_is_taken():
    """stop_sd = 0 draws nothing more: the generator is where a walker without
    the option leaves it (files without it keep every other draw)."""
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    sc = scen.load("avoid-stop")
    spec = sc.people[0]
    o = {**spec.options, "stop_sd": 0.0, "stop_slope": 0.0, "run_in": None}
    w = Approach.build(o, spec.params, sc, r1, {})
    r2.uniform(*o["t_start"])
    assert w.stop_offset == pytest.approx(0.19)
    assert r1.random() == r2.random()


def test_run_in_sets_the_peak_the_walker_flies():
    w = _built("avoid-stop", 0, speed=2.5)
    assert w.v > 2.6  # solved peak, above the cell's run-in speed
    w0 = _built("avoid-stop", 0, speed=2.5, run_in=None)
    assert w0.v == pytest.approx(2.5)


@pytest.mark.parametrize("v, d, slope, icpt", [
    ((1.0, 1.5, 2.0), (0.0, 0.5, 1.0), 1.0, 0.5),
    ((1.0, 1.2, 1.4, 1.6), (0.2, 0.2, 0.2, 0.2), 0.0, 0.2),
])
def test_overshoot_fit_recovers_a_line(v, d, slope, icpt):
    rows = [{"run_in_speed": a, "past_hover": b} for a, b in zip(v, d)]
    f = pf.overshoot_fit(rows)
    assert f["stop_slope"] == pytest.approx(slope, abs=0.01)
    assert f["stop_offset"] == pytest.approx(icpt, abs=0.01)
    chk = pf.overshoot_check(f, {"x": {"run_in_speed": f["stop_ref"] + 1.0, "past_hover": icpt + slope + 0.3}})
    assert chk["residuals"]["x"] == pytest.approx(0.3, abs=0.02)


needs_logs = pytest.mark.skipif(flights.data_root() is None,
                                reason="thesis flight logs not found (set CATCHME_SHARED)")


@needs_logs
@pytest.mark.parametrize("run, speed, past", [("approach5", 1.95, 0.56), ("approach3", 0.80, -0.30),
                                              ("approach10", 1.89, 0.49)])
def test_run_in_stats_of_recorded_runs(run, speed, past):
    st = pf.run_in_stats(flights.load_run(run))
    assert st["run_in_speed"] == pytest.approx(speed, abs=0.01)
    assert st["past_hover"] == pytest.approx(past, abs=0.02)
    assert 2.5 < st["run_in_far"] < 3.6 and 0.2 < st["reaction_distance"] < 1.0


@needs_logs
def test_overshoot_line_holds_on_the_held_out_runs():
    """Fitted on the odd runs, the line predicts the even ones within its own
    spread (held-out RMS below the held-in residual sd)."""
    runs = {n: {**pf.run_in_stats(flights.load_run(n)), "held_in": pf.held_in(n)} for n in pf.STOP_RUNS}
    fit = pf.overshoot_fit([r for r in runs.values() if r["held_in"]])
    out = pf.overshoot_check(fit, {n: r for n, r in runs.items() if not r["held_in"]})
    assert fit["stop_slope"] > 0.3
    assert out["rms"] < fit["stop_sd"]


def test_approach_effect_variants_change_the_walker():
    """Each variant of the effect study flies another walker (one run, one speed)."""
    from catchme.eval.studies import approach_effect as ae

    got = ae.crash_counts("avoid-stop", runs=1, speeds=(2.0,))
    assert set(got) == set(ae.VARIANTS) and all(set(r) == {2.0} for r in got.values())
    assert ae.markdown("avoid-stop", got, 1).count("\n") == 1 + len(ae.VARIANTS)


def test_approach_effect_bad_arguments_are_one_line(capsys):
    from catchme.eval.studies import approach_effect as ae

    assert ae.main(["--protocol", "maze"]) == 2
    assert "not maze" in capsys.readouterr().err


def test_approach_effect_variants_are_the_walkers_they_name():
    from catchme.eval.studies import approach_effect as ae

    w = {n: _built("avoid-stop", 1, speed=2.5, **o) for n, o in ae.VARIANTS.items()}
    assert w["neither"].v == pytest.approx(2.5) and w["neither"].stop_offset == pytest.approx(-0.04)
    assert w["run-in speed only"].v > 2.55 and w["run-in speed only"].stop_offset == pytest.approx(-0.04)
    assert w["stop point only"].v == pytest.approx(2.5) and w["stop point only"].stop_offset != pytest.approx(-0.04)
    assert w["both (shipped)"].v > 2.55
