"""The sensor and flight models against the real recordings (skipped without
them). The fitted values are those stated in docs/simulator.md."""
import numpy as np
import pytest

from catchme.eval.data.recording_runs import resolve
from catchme.eval.studies import sensor_validation as v
from catchme.eval.sim.flight import RANDOMISED, FlightParams
from catchme.eval.sim.sensor import SensorParams
from catchme.eval.data.recordings import data_root, list_runs, load_run

F = v.FITTED
needs_data = pytest.mark.skipif(
    data_root() is None,
    reason="real recordings absent: ../shared/data/matrix-tof-flights (or $CATCHME_DATA) not found")


@pytest.fixture(scope="module")
def runs():
    """The runs per role, from the data folder (catchme.eval.data.recording_runs)."""
    return resolve(data_root(), {})


@pytest.fixture(scope="module")
def approach(runs):
    return [load_run(n) for n in runs.approach]


@pytest.fixture(scope="module")
def zones(approach):
    return v.panel_zones(approach, F["delay"])


@pytest.fixture(scope="module")
def table(zones):
    return v.distance_table(zones)


@pytest.mark.parametrize("name, value, tol", [
    ("noise_abs", F["noise_abs"], 0.0005), ("noise_rel", F["noise_rel"], 0.0005),
    ("p_dropout", F["p_dropout"], 0.005), ("limit_width", F["width"], 0.005),
    ("near_drop", F["near_drop"], 0.005), ("near_range", F["near_range"], 0.005),
    ("latency", F["delay"], 0.005),
])
def test_sensor_defaults_are_the_fit(name, value, tol):
    assert getattr(SensorParams(), name) == pytest.approx(value, abs=tol)


@pytest.mark.parametrize("a, b, st", [(0.004, 0.002, 0.02), (0.0, 0.006, 0.04), (0.002, 0.0, 0.0)])
def test_timing_fit_recovers_synthetic_split(a, b, st):
    rows = [{"mid": d, "rate_rms": q, "n": 200, "sigma": float(np.hypot(a + b * d, st * q))}
            for d in (0.3, 0.7, 1.2, 2.0) for q in (0.0, 0.2, 0.5, 0.8)]
    f = v.timing_fit(rows)
    assert (f["noise_abs"], f["noise_rel"], f["timing_sd"]) == pytest.approx((a, b, st), abs=1e-4)
    assert f["rms"] < 1e-5


def test_wall_range_limit_near_the_panel_fit():
    p = SensorParams()
    assert p.range_white * np.sqrt(0.8 / 0.88) == pytest.approx(F["limit"], abs=0.1)


def test_flight_drag_in_range_of_the_fit():
    lo, hi = RANDOMISED["drag"]
    assert lo <= F["drag"] <= hi
    assert FlightParams().drag == pytest.approx(F["drag"], abs=0.005)


@pytest.mark.slow
@needs_data
def test_default_approach_runs_are_those_with_vicon(runs):
    assert runs.approach == ["A0", "A1", "A2", "A3", "A4", "A6", "A7"]  # A5 has no Vicon file
    assert runs.rotate == ["R0", "R1"]


@pytest.mark.slow
@needs_data
def test_delay(approach):
    best, spreads = v.fit_delay(approach, grid=np.arange(0.07, 0.1001, 0.005))
    assert best == pytest.approx(F["delay"], abs=0.006)
    assert spreads.min() < 0.012


@needs_data
def test_panel_spread_fit(table):
    """The spread on the panel (sensor, pose and timing together): the old noise line."""
    (a, b), rms = v.fit_noise(table)
    assert a == pytest.approx(F["panel_abs"], abs=0.001)
    assert b == pytest.approx(F["panel_rel"], abs=0.001)
    assert rms <= F["rms_noise"] + 0.0005


@pytest.fixture(scope="module")
def still(approach, runs):
    return v.still_noise(approach + [load_run(n) for n in runs.rotate])


@needs_data
def test_still_noise_fit(still):
    """The same zone frame to frame, drone still: a few millimetres, the simulator's noise."""
    (a, b), rms = v.fit_still(still)
    assert a == pytest.approx(F["noise_abs"], abs=0.001)
    assert b == pytest.approx(F["noise_rel"], abs=0.0005)
    assert rms <= F["rms_still"] + 0.0005
    air = {r["lo"]: r for r in still if r["where"] == "air"}
    assert air[0.6]["n"] > 500 and 0.002 < air[0.6]["sigma"] < 0.005


@needs_data
def test_panel_spread_grows_with_range_rate(zones):
    """The spread beyond the sensor's own is a timing error times the range rate."""
    rows = v.rate_table(zones, dist_bins=(0.2, 2.5))
    slow, fast = rows[0], next(r for r in rows if r["rlo"] == 0.6)
    assert fast["sigma"] > 3 * slow["sigma"]
    f = v.timing_fit(v.rate_table(zones))
    assert f["timing_sd"] == pytest.approx(F["timing_sd"], abs=0.003)
    assert f["noise_abs"] == pytest.approx(F["split_abs"], abs=0.001)
    assert f["noise_rel"] == pytest.approx(F["split_rel"], abs=0.001)
    assert f["rms"] < 0.002


@needs_data
def test_validity_fit(table):
    p, rms = v.fit_validity(table)
    for k in ("p_dropout", "limit", "width", "near_drop", "near_range"):
        assert p[k] == pytest.approx(F[k], abs=0.02), k
    assert rms <= F["rms_valid"] + 0.005


@needs_data
def test_bias_small_and_constant(table):
    b = [r["bias"] for r in table if r["n"] >= 100]
    assert max(abs(x) for x in b) < 0.015


@needs_data
def test_depth_not_slant(zones):
    m = v.mode_comparison(zones)
    assert m["depth"][1] == pytest.approx(F["depth_mad"], abs=0.001)
    assert m["slant"][1] == pytest.approx(F["slant_mad"], abs=0.001)
    assert SensorParams().depth_mode == "perpendicular"


@pytest.mark.slow
@needs_data
def test_flight_facts_agree_with_model():
    f = v.flight_facts([load_run(n) for n in list_runs()])
    assert f["drag_from_steady_tilt"] == pytest.approx(F["drag"], abs=0.01)
    assert f["rise_10_90_median"] == pytest.approx(F["rise_10_90_median"], abs=0.01)
    assert -1.1 < f["acc_vs_gtanpitch_slope"] < -0.85  # a = g tan(tilt); log pitch nose-up positive
    assert f["tilt_max"] < FlightParams().tilt_max  # never beyond the firmware limit
    m = v.model_step(0.75)
    lo, hi = f["rise_10_90_iqr"]
    assert lo - 0.03 <= m["rise_10_90"] <= hi + 0.03


@needs_data
def test_floor_rows_known_residual(approach):
    """The bottom rows see the floor; the closest-sub-ray model reads it
    0.10-0.17 m short (docs/simulator.md: a doubt, not fitted away)."""
    rows = {r["row"]: r for r in v.floor_rows(approach, F["delay"])}
    assert rows[7]["near_fraction"] > 0.7 and rows[2]["near_fraction"] == 0.0
    assert rows[7]["measured"] == pytest.approx(0.829, abs=0.01)
    assert rows[7]["predicted"] == pytest.approx(0.730, abs=0.01)
    for r in (6, 7):
        assert 0.05 < rows[r]["measured"] - rows[r]["predicted"] < 0.2


@needs_data
def test_person_counts_follow_the_recorded_person(runs):
    """O16 (the person run): a person walks up to the hovering drone and away; beyond 1.5 m the
    model's zone counts follow the recorded ones, and close up a person reads
    in nearly every zone (no near-range loss for people)."""
    assert runs.person == ["O16"]
    rows = v.person_counts(load_run(runs.person[0]))
    close = rows[0]
    assert close["measured"] > 35 and close["model"] > 35
    for r in rows:
        if r["lo"] >= 1.5 and r["frames"] >= 5:
            assert abs(r["model"] - r["measured"]) < 2.5, r
    assert SensorParams().person_near_drop == 0.0
    assert SensorParams().range_white * np.sqrt(SensorParams().person_reflectance / 0.88) == \
        pytest.approx(2.5, abs=0.01)


@needs_data
def test_yaw_steps_no_faster_than_model(runs):
    """The pilot's yaw steps (a ramped stick) rise no faster than the model's lag."""
    y = v.yaw_steps([load_run(n) for n in runs.rotate])
    assert y["steps"] >= 2
    assert y["rise_10_90_median"] == pytest.approx(0.455, abs=0.02)
    assert 0.25 < y["model_rise_10_90"] <= y["rise_10_90_median"]


needs_flights = pytest.mark.skipif(
    __import__("catchme.eval.data.flights", fromlist=["data_root"]).data_root() is None,
    reason="thesis flights absent: ../shared/data/thesis-flights (or its variable) not found")


@needs_flights
@pytest.mark.parametrize("run, events, first_t, close", [
    ("approach1", 0, None, None),     # a clean dodge
    ("approach7", 1, 5.39, 0.19),     # tilt past 25 deg right after the closest pass, then the floor
    ("approachThrough5", 1, 7.72, 0.23),
])
def test_loss_of_control_events(run, events, first_t, close):
    import catchme.eval.data.flights as fl
    ev = v.loss_of_control(fl.load_run(run))
    assert len(ev) == events
    if events:
        assert ev[0]["t"] == pytest.approx(first_t, abs=0.05)
        assert ev[0]["sep_min"] == pytest.approx(close, abs=0.02)
        assert ev[0]["floor"]
