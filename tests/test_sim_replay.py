"""The ``replay`` person (track files, interpolation, frame transform, bad files),
the replay comparison metrics on synthetic tracks, and ``catchme flights replay`` on
two recorded runs (skipped without the thesis's flight logs)."""
import json
import math
import re
import tomllib

import numpy as np
import pytest

from catchme.eval.sim.people import PERSON_RADIUS

from catchme.eval.studies import flight_replay as fr
from catchme.eval.cli import main
from catchme.eval.sim import ScenarioError, load, parse
from catchme.eval.sim.replay import Replay, TrackError, read_track, transform
from catchme.eval.sim.runner import build_people

ROOM = """duration = 3.0
[room]
rectangle = [-5.0, -5.0, 5.0, 5.0]
[drone]
start = [-4.0, 4.0]           # away from the replayed person (a start on the person is refused)
[[people]]
behaviour = "replay"
track = "{track}"
{extra}
"""
TRACK = "t,x,y\n1.0,0.0,0.0\n2.0,1.0,0.0\n3.0,1.0,2.0\n"


def scenario(tmp_path, track=TRACK, extra="", name="walk.csv", sub="sc"):
    """A scenario file in ``tmp_path/sub`` whose person replays ``track`` (written beside it)."""
    folder = tmp_path / sub
    folder.mkdir(exist_ok=True)
    if track is not None:
        (folder / name).write_text(track)
    path = folder / "s.toml"
    path.write_text(ROOM.format(track=name, extra=extra))
    return path


def person(path):
    sc = load(path)
    return build_people(sc, np.random.default_rng(0))[0]


@pytest.mark.parametrize("t, want", [
    (0.0, (0.0, 0.0)),   # before the first sample: standing at it
    (1.0, (0.0, 0.0)),
    (1.5, (0.5, 0.0)),   # linear between samples
    (2.5, (1.0, 1.0)),
    (3.0, (1.0, 2.0)),
    (9.0, (1.0, 2.0)),   # after the last: standing still
])
def test_interpolates_and_stands_still_outside_the_track(tmp_path, t, want):
    assert person(scenario(tmp_path)).position(t) == pytest.approx(want)


def test_steps_follow_the_track_and_stop_after_the_last_sample(tmp_path):
    p = person(scenario(tmp_path))
    dt, xs = 0.01, []
    for k in range(400):
        p.step(k * dt, dt, (0.0, 0.0))
        xs.append((p.x, p.y, p.speed))
    xs = np.array(xs)
    assert xs[149] == pytest.approx((0.5, 0.0, 1.0))   # at t = 1.5 s, walking at 1 m/s
    assert xs[249, :2] == pytest.approx((1.0, 1.0)) and xs[249, 2] == pytest.approx(2.0)
    assert np.all(xs[310:, 2] == 0.0) and np.all(xs[310:, :2] == (1.0, 2.0))


@pytest.mark.parametrize("extra, t, want", [
    ("t_offset = 2.0", 3.5, (0.5, 0.0)),                      # sim time = track time + 2
    ("t_offset = -1.0", 0.5, (0.5, 0.0)),
    ("rotate_deg = 90.0", 2.0, (0.0, 1.0)),                   # counter-clockwise about the origin
    ("translate = [1.0, -2.0]", 3.0, (2.0, 0.0)),
    ("rotate_deg = 180.0\ntranslate = [1.0, 1.0]", 2.0, (0.0, 1.0)),  # rotate, then translate
])
def test_time_offset_and_frame_transform(tmp_path, extra, t, want):
    assert person(scenario(tmp_path, extra=extra)).position(t) == pytest.approx(want)


def test_transform_matches_the_person():
    tr = transform(np.array([[0.0, 1.0, 0.0]]), 1.0, 90.0, (0.0, 1.0))
    assert tr[0] == pytest.approx((1.0, 0.0, 2.0))


def test_relative_track_is_taken_from_the_scenario_folder(tmp_path, monkeypatch):
    path = scenario(tmp_path, sub="far")
    monkeypatch.chdir(tmp_path)  # the cwd holds no walk.csv
    sc = load(path)
    assert sc.people[0].options["track"] == str((tmp_path / "far" / "walk.csv").resolve())
    assert sc.people[0].behaviour == "replay"


def test_absolute_track_path_stays(tmp_path):
    other = tmp_path / "elsewhere.csv"
    other.write_text(TRACK)
    path = scenario(tmp_path, track=None, name=str(other))
    assert load(path).people[0].options["track"] == str(other.resolve())


def test_parse_without_a_file_resolves_from_the_cwd(tmp_path, monkeypatch):
    (tmp_path / "w.csv").write_text(TRACK)
    monkeypatch.chdir(tmp_path)
    sc = parse(tomllib.loads(ROOM.format(track="w.csv", extra="")))
    assert person_of(sc).position(2.0) == pytest.approx((1.0, 0.0))


def person_of(sc):
    return build_people(sc, np.random.default_rng(0))[0]


@pytest.mark.parametrize("text, match", [
    (None, r"walk\.csv: cannot read it"),
    ("", r"walk\.csv: line 1: expected the header t,x,y"),
    ("time,x,y\n0,0,0\n", r"walk\.csv: line 1: expected the header t,x,y, got 'time,x,y'"),
    ("t,x,y\n", r"walk\.csv: no samples after the header"),
    ("t,x,y\n0,0,0\n1,a,0\n", r"walk\.csv: line 3: expected three finite numbers t,x,y, got '1,a,0'"),
    ("t,x,y\n0,0\n", r"walk\.csv: line 2: expected three finite numbers"),
    ("t,x,y\n0,0,0,4\n", r"walk\.csv: line 2: expected three finite numbers"),
    ("t,x,y\n0,nan,0\n", r"walk\.csv: line 2: expected three finite numbers"),
    ("t,x,y\n0,0,0\n1,0,0\n1,1,1\n", r"walk\.csv: line 4: time 1\.0 does not increase \(previous 1\.0\)"),
    ("t,x,y\n0,0,0\n\n-1,0,0\n", r"walk\.csv: line 4: time -1\.0 does not increase"),
])
def test_bad_track_file_is_a_one_line_scenario_error(tmp_path, text, match):
    path = scenario(tmp_path, track=text)
    with pytest.raises(ScenarioError, match=r"^people\[0\]: track .*" + match) as e:
        load(path)
    assert "\n" not in str(e.value)


def test_read_track_raises_track_error(tmp_path):
    with pytest.raises(TrackError, match="cannot read it"):
        read_track(tmp_path / "none.csv")
    (tmp_path / "ok.csv").write_text("t, x, y\n0,1,2\n\n")  # spaces in the header, trailing blank
    assert read_track(tmp_path / "ok.csv").tolist() == [[0.0, 1.0, 2.0]]


def test_track_is_required(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(ROOM.format(track="x", extra="").replace('track = "x"\n', ""))
    with pytest.raises(ScenarioError, match=r"people\[0\]\.track: missing required field"):
        load(path)


def test_replay_is_registered():
    from catchme.eval.sim.behaviours import behaviour_class
    assert behaviour_class("replay") is Replay


# --- the comparison metrics on synthetic runs ----------------------------------------

def synthetic(escape_deg=30.0, react_at=3.0, speed=1.0, t_end=6.0, x0=-3.0):
    """The helmet walks along +x at 1 m/s from (-3, 0) toward a drone hovering at
    the origin (from ``x0`` instead with it); at ``react_at`` the drone leaves at ``speed`` in the direction
    ``escape_deg`` from +x (the walking direction)."""
    t = np.arange(0.0, t_end, 0.02)
    helmet = np.column_stack([t, x0 + t, np.zeros_like(t)])
    a = math.radians(escape_deg)
    s = np.clip(t - react_at, 0.0, None) * speed
    drone = np.column_stack([s * math.cos(a), s * math.sin(a)])
    return t, drone, helmet


@pytest.mark.parametrize("escape_deg, speed", [(30.0, 1.0), (-60.0, 0.8), (0.0, 2.0), (170.0, 1.0)])
def test_metrics_on_a_synthetic_run(escape_deg, speed):
    t, drone, helmet = synthetic(escape_deg, speed=speed)
    m = fr.metrics(t, drone, helmet)
    tr = 3.0 + fr.MOVED / speed  # the drone is 0.1 m out
    assert m["reaction_time"] == pytest.approx(tr, abs=0.02)
    a = math.radians(escape_deg)
    hx = -3.0 + tr
    want = math.hypot(fr.MOVED * math.cos(a) - hx, fr.MOVED * math.sin(a))
    assert m["reaction_distance"] == pytest.approx(want, abs=0.03)
    assert m["escape_angle_deg"] == pytest.approx(escape_deg, abs=0.5)
    assert m["peak_speed"] == pytest.approx(speed, rel=0.02)
    # Closest: found on the 10 ms grid, minus the body radius.
    g = np.arange(0.0, t[-1] + 1e-9, fr.GRID)
    d = np.hypot(np.interp(g, t, drone[:, 0]) - (-3.0 + g), np.interp(g, t, drone[:, 1]))
    assert m["min_separation"] == pytest.approx(d.min() - PERSON_RADIUS, abs=1e-9)


def test_metrics_without_a_reaction():
    t, drone, helmet = synthetic(react_at=99.0)
    m = fr.metrics(t, drone, helmet)
    assert m["reaction_time"] is None and m["escape_angle_deg"] is None and m["peak_speed"] is None
    assert m["min_separation"] == pytest.approx(-PERSON_RADIUS, abs=0.02)  # walked through it


def test_escape_angle_is_undefined_when_the_window_ends_first():
    t, drone, helmet = synthetic(react_at=3.0, t_end=4.0)
    assert fr.metrics(t, drone, helmet)["escape_angle_deg"] is None


def test_drift_before_the_approach_is_not_a_reaction():
    t, drone, helmet = synthetic(react_at=4.0, t_end=8.0, x0=-5.0)
    # 0.3 m off until 1.5 s, then at the origin: the person is within NEAR
    # (2 m) from 3 s, so the hover point is the origin and the drift no reaction.
    drone = drone + np.column_stack([np.where(t < 1.5, -0.3, 0.0), np.zeros_like(t)])
    m = fr.metrics(t, drone, helmet)
    assert m["reaction_time"] == pytest.approx(4.1, abs=0.02)
    assert m["escape_angle_deg"] == pytest.approx(30.0, abs=0.5)


@pytest.mark.parametrize("rec, sim, want", [
    ({"reaction_distance": 0.5, "escape_angle_deg": 170.0, "crashed": False},
     {"reaction_distance": 0.7, "escape_angle_deg": -170.0, "crashed": False}, (0.2, 20.0, True)),
    ({"reaction_distance": 0.5, "escape_angle_deg": None, "crashed": True},
     {"reaction_distance": None, "escape_angle_deg": 10.0, "crashed": False}, (None, None, False)),
])
def test_compare(rec, sim, want):
    c = fr.compare(rec, sim)
    got = (c["reaction_error"], c["escape_error_deg"], c["outcome_agrees"])
    assert got[0] == (pytest.approx(want[0]) if want[0] is not None else None)
    assert got[1] == (pytest.approx(want[1]) if want[1] is not None else None)
    assert got[2] is want[2]


def row(err, esc, agree, rec_esc=0.0):
    return {"reaction_error": err, "escape_error_deg": esc, "outcome_agrees": agree,
            "recorded": {"escape_angle_deg": rec_esc}}


@pytest.mark.parametrize("rows, median, share, agreement, meets", [
    ([row(0.1, 10, True), row(0.2, 40, True), row(0.05, 20, True)], 0.1, 2 / 3, 1.0, (True, False, True)),
    ([row(None, None, False), row(0.1, 5, True)], math.inf, 0.5, 0.5, (False, False, False)),
    # A recorded crash before 1.5 s has no angle: left out of the escape share.
    ([row(0.1, 5, True), row(0.1, None, True, rec_esc=None)], 0.1, 1.0, 1.0, (True, True, True)),
])
def test_summarise_against_the_targets(rows, median, share, agreement, meets):
    s = fr.summarise(rows)
    assert (s["median_reaction_error"], s["escape_within_30_share"], s["outcome_agreement"]) == \
        pytest.approx((median, share, agreement))
    assert tuple(s["meets"].values()) == meets


# --- catchme flights replay on the thesis's logs ----------------------------------------------

def _root():
    from catchme.eval.data.flights import data_root
    return data_root()


needs_data = pytest.mark.skipif(_root() is None, reason=(
    "thesis flight logs absent: set CATCHME_SHARED to the folder holding data/thesis-flights "
    "(or CATCHME_FLIGHTS to the folder holding vicon/)"))


@pytest.mark.slow
@needs_data
def test_replay_command_on_two_runs(tmp_path, capsys):
    from catchme.eval.data import flights
    runs = ["approach1", "approachThrough1"]
    assert main(["flights", "replay", "--runs", ",".join(runs), "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "replay.json").read_text())
    assert set(res["presets"]) == {"as_flown", "as_python_controller", "as_written"}  # --preset all, the default
    assert res["yaw_offset_deg"] == flights.YAW_OFFSET_DEG
    for p in res["presets"].values():
        assert [r["run"] for r in p["runs"]] == runs and p["summary"]["runs"] == 2
    # The written scenarios load again, their tracks relative to their folder.
    sc = load(tmp_path / "scenarios" / "approach1.toml")
    assert sc.people[0].behaviour == "replay" and 0.85 < sc.height < 1.0
    assert sc.world.bounds[3] == res["room"][3] and res["room"][3] < 3.5  # the measured wall
    # The recorded reactions agree with the flight atlas's rule (catchme.eval.data.flights.reaction).
    for r in res["presets"]["as_flown"]["runs"]:
        atlas = flights.reaction(flights.load_run(r["run"]))
        assert r["recorded"]["reaction_distance"] == pytest.approx(atlas.distance, abs=0.1)
        assert r["recorded"]["crashed"] is False and r["recorded"]["cause"] is None  # both avoided
    assert res["command"].startswith("catchme flights replay --group all --runs approach1,approachThrough1 "
                                      "--preset all")
    assert set(res["groups"]) == {"avoid-stop", "avoid-through"}
    md = (tmp_path / "replay.md").read_text()
    assert "| approach1 |" in md and "as_written" in md


@needs_data
@pytest.mark.parametrize("argv, match", [
    (["--group", "avoid-stop", "--runs", "maze1"], r"--runs: maze1 not among the avoid-stop runs"),
    (["--data", "/nonexistent"], r"--data /nonexistent: no vicon/ folder"),
])
def test_replay_command_mistakes_are_one_line(tmp_path, capsys, argv, match):
    assert main(["flights", "replay", *argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(match, err)
