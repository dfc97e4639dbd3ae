"""``catchme flights replay`` beyond the avoidance runs: the focus runs, windows of the
chase and maze logs, any flight with its room given, and the one-line errors of bad
input. Synthetic Vicon logs are written into tmp_path; the thesis's logs are read in
place (those tests skip with a message when they are absent)."""
import json
import math
import re
import tomllib

import numpy as np
import pytest

from catchme.eval.cli import main
from catchme.eval.data import flights as F
from catchme.eval.sim import ScenarioError, load, parse, run_episode
from catchme.eval.sim.replay import room_toml
from catchme.eval.sim.scenario import read_room, room_bounds
from catchme.eval.studies import readings_evidence as ev
from catchme.eval.studies import replay_groups as rg

ROOM = '[room]\nrectangle = [-3.0, -3.0, 6.0, 6.0]\nwalls = [[1.0, 2.0, 2.0, 2.0]]\n'


# --- synthetic logs ---------------------------------------------------------------------

def vicon(path, drone, helmet=None, dt=0.025):
    """Write a thesis-format log: ``drone(t) -> (x, y, z, yaw)`` and ``helmet(t) -> (x, y)``
    sampled every ``dt`` s over ``t`` in [0, T] (``drone.T``); None where untracked."""
    rows = []
    for body, fn in (("drone", drone), ("helmet", helmet)):
        if fn is None:
            continue
        for t in np.arange(0.0, fn.T + 1e-9, dt):
            p = fn(t)
            if p is None:
                continue
            x, y, z, yaw = (*p, 1.75, 0.0) if len(p) == 2 else p
            q = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
            for ch, v in zip(("posx", "posy", "posz", "qw", "qx", "qy", "qz"), (x, y, z, *q)):
                rows.append(f"{t * 1000:.0f},{body}_lukas_{ch},{v:.6f}")
    path.write_text("\n".join(rows) + "\n")
    return path


def fn(f, T, gap=None):
    """``f`` as a body track lasting ``T`` s, untracked inside ``gap`` = (a, b)."""
    def g(t):
        return None if gap and gap[0] < t < gap[1] else f(t)
    g.T = T
    return g


def drifting_drone(t):  # hovering at 1 m, drifting +x at 0.1 m/s, heading +y (Vicon yaw 90 - offset)
    return (0.1 * t - 1.0, 0.0, 1.0, math.radians(90.0 - F.YAW_OFFSET_DEG))


def walker(t):  # walks from (-1, 2.5) along +x at 0.4 m/s
    return (-1.0 + 0.4 * t, 2.5)


def circler(t):  # circles the drone's start at 1.5 m, 0.5 rad/s
    return (-1.0 + 1.5 * math.cos(0.5 * t), 1.5 * math.sin(0.5 * t))


@pytest.fixture
def room(tmp_path):
    p = tmp_path / "room.toml"
    p.write_text(ROOM)
    return p


def synthetic(tmp_path, name="mychase", T=12.0, helmet=walker, gap=None, drone=drifting_drone):
    return vicon(tmp_path / f"{name}.csv", fn(drone, T), None if helmet is None else fn(helmet, T, gap))


# --- rooms ------------------------------------------------------------------------------

@pytest.mark.parametrize("table, start", [
    ({"rectangle": [-3.0, -3.0, 3.0, 3.0]}, [1.0, 1.0]),
    ({"rectangle": [0.0, 0.0, 6.9, 6.9], "walls": [[1.0, 1.0, 2.0, 1.0]], "ceiling": 2.5}, [3.0, 3.0]),
    # Two walls only: an open room, which a scenario refuses (the drone must be
    # enclosed), but a room file may give for a replay's walls.
    ({"walls": [[0.0, 0.0, 4.0, 0.0], [4.0, 0.0, 4.0, 3.0]],
      "boxes": [{"centre": [1.0, 1.0], "size": [0.5, 0.5, 1.0], "yaw_deg": 30.0}], "wall_reflectance": 0.6}, None),
])
def test_room_table_round_trips_through_toml(table, start):
    assert tomllib.loads(room_toml(table))["room"] == table
    doc = tomllib.loads(room_toml(table) + "")
    assert len(room_bounds(doc["room"])) == 4
    if start is not None:
        sc = parse({"duration": 1.0, "room": doc["room"], "drone": {"start": start}})
        assert sc.world.bounds == room_bounds(table)


@pytest.mark.parametrize("text, match", [
    (None, r"room file .*nothere\.toml: cannot read it"),
    ("[room\nrectangle = [0, 0, 1, 1]\n", r"room file .*: not valid TOML"),
    ("name = 'x'\n", r"room file .*: no \[room\] table"),
    ("[room]\nrectangle = [0.0, 0.0, -1.0, 1.0]\n", r"room file .*: room.rectangle: expected \[xmin"),
    ("[room]\nfloor = 0.0\n", r"room file .*: room: needs a rectangle or walls"),
    ("[room]\nrectangle = [0, 0, 1, 1]\nwals = []\n", r"room file .*: room.wals: unknown field"),
])
def test_bad_room_file_is_one_line_naming_it(tmp_path, text, match):
    p = tmp_path / ("nothere.toml" if text is None else "room.toml")
    if text is not None:
        p.write_text(text)
    with pytest.raises(ScenarioError, match=match) as e:
        read_room(p)
    assert "\n" not in str(e.value) and str(p) in str(e.value)


# --- the drone started moving -----------------------------------------------------------

class Silent:
    """A policy that never sends a setpoint (the held one is "none yet")."""

    def step(self, frames, yaw, t):
        return None


class Hold:
    """A policy that always asks to hold still."""

    def step(self, frames, yaw, t):
        return (0.0, 0.0, 0.0)


def _sc(extra=""):
    return parse(tomllib.loads(f"duration = 0.5\n{ROOM}\n[drone]\nstart = [0.0, 0.0]\n{extra}"))


def test_scenario_velocity_starts_the_drone_moving():
    assert _sc().velocity == (0.0, 0.0)
    sc = _sc("velocity = [0.5, -0.2]\n[flight]\ndrift_sd = 0.0")  # no hover wander: the start alone
    traj = run_episode(sc, Silent(), 0, log_frames=False)
    assert traj.velocity[0] == pytest.approx((0.5, -0.2), abs=0.01)
    assert traj.pose[0, 0] > 0 and traj.pose[0, 1] < 0


@pytest.mark.parametrize("extra, match", [
    ("velocity = [9.0, 0.0]", r"drone.velocity: .* faster than 5 m/s"),
    ("velocity = [1.0]", r"drone.velocity: expected a list of 2 numbers"),
])
def test_bad_scenario_velocity(extra, match):
    with pytest.raises(ScenarioError, match=match):
        _sc(extra)


# --- windows ----------------------------------------------------------------------------

def test_windows_skip_gaps_and_start_from_the_recorded_state(tmp_path):
    f = F.parse(synthetic(tmp_path, T=20.0, gap=(6.0, 7.0)))
    starts = rg.find_windows(f, 3.0, 10)
    assert starts
    for t0 in starts:  # never across the helmet gap
        assert t0 + 3.0 <= 6.0 or t0 - rg.PRE >= 7.0
        assert rg.window_problem(f, t0, 3.0) is None
    w = rg.prepare_window(f, starts[1], 3.0, F.YAW_OFFSET_DEG, "chase")
    assert w.start == pytest.approx((0.1 * starts[1] - 1.0, 0.0), abs=1e-3)
    assert w.velocity == pytest.approx((0.1, 0.0), abs=1e-3) and w.height == pytest.approx(1.0)
    assert w.yaw_deg == pytest.approx(90.0, abs=0.01)
    assert w.helmet[0, 0] <= 0.0 <= w.helmet[-1, 0] and w.drone[0, 0] == 0.0
    m = rg.window_metrics(w)
    assert m["displacement_at"]["end"] == pytest.approx(0.3, abs=0.01)
    assert m["displacement_at"]["1"] == pytest.approx(0.1, abs=0.01)
    sc = load(rg.write_window(w, rg.default_room(), tmp_path / "sc"))
    assert sc.velocity == pytest.approx(w.velocity, abs=1e-4) and sc.variant == "full"


@pytest.mark.parametrize("t0, match", [
    (5.0, r"crosses a helmet tracking gap \(6\.0-7\.0 s\)"),
    (18.5, r"outside the drone track"),
    (0.05, r"outside the (drone|helmet) track"),
])
def test_window_problems_are_named(tmp_path, t0, match):
    f = F.parse(synthetic(tmp_path, T=20.0, gap=(6.0, 7.0)))
    with pytest.raises(rg.ReplayInputError, match=rf"mychase: window {t0:.1f}-.* s " + match):
        rg.check_window(f, t0, 3.0)


def test_a_grounded_drone_is_no_window(tmp_path):
    f = F.parse(vicon(tmp_path / "low.csv", fn(lambda t: (0.0, 0.0, 0.3, 0.0), 10.0), fn(walker, 10.0)))
    assert "below 0.5 m" in rg.window_problem(f, 2.0, 3.0)
    with pytest.raises(rg.ReplayInputError, match=r"low: too short to replay"):
        rg.find_windows(f, 3.0, 4)


def test_simulated_window_metrics_compare_with_the_recorded_drone(tmp_path):
    f = F.parse(synthetic(tmp_path, T=8.0))
    w = rg.prepare_window(f, 2.0, 3.0, F.YAW_OFFSET_DEG, "chase")
    traj = run_episode(load(rg.write_window(w, rg.default_room(), tmp_path / "sc")), Hold(), 0,
                       log_frames=False)
    m = rg.window_metrics(w, traj)
    assert set(m["error_at"]) == {"1", "2", "end"} and m["sim_outcome"] == "survived"
    # asked to hold: the drone brakes from its start velocity, the recorded one drifted on at 0.1 m/s
    assert m["error_at"]["1"] < 0.1 and all(v >= 0 for v in m["error_at"].values())
    s = rg.summarise_windows([{"flight": "mychase", "recorded": rg.window_metrics(w), "simulated": m}])
    assert s["windows"] == 1 and s["error_at_end"] == m["error_at"]["end"]
    assert s["displacement_at_end"] == pytest.approx(0.3, abs=0.01)


# --- the command on synthetic flights ---------------------------------------------------

def test_any_flight_with_its_room_chase_windows(tmp_path, room):
    log = synthetic(tmp_path, T=12.0)
    out = tmp_path / "out"
    assert main(["flights", "replay", "--flight", str(log), "--room", str(room), "--group", "chase",
                 "--windows", "2", "--preset", "as_flown", "--out", str(out)]) == 0
    res = json.loads((out / "replay.json").read_text())
    rows = res["groups"]["chase"]["as_flown"]["rows"]
    assert len(rows) == 2 and {r["flight"] for r in rows} == {"mychase"}
    assert res["room_file"] == str(room) and "presets" not in res
    sc = load(out / "scenarios" / f"mychase-{rows[0]['t0']:.1f}.toml")
    assert sc.world.bounds == (-3.0, -3.0, 6.0, 6.0) and len(sc.world.seg) == 5  # the room file's walls
    md = (out / "replay.md").read_text()
    assert "## chase" in md and "| as_flown | 2 (mychase) |" in md


def test_any_flight_with_its_room_focus(tmp_path, room):
    log = synthetic(tmp_path, name="mycircle", T=10.0, helmet=circler, drone=lambda t: (-1.0, 0.0, 1.0, 0.0))
    out = tmp_path / "out"
    assert main(["flights", "replay", "--flight", str(log), "--room", str(room), "--group", "focus",
                 "--preset", "as_written", "--out", str(out)]) == 0
    res = json.loads((out / "replay.json").read_text())
    (row,) = res["groups"]["focus"]["as_written"]["rows"]
    assert row["run"] == "mycircle" and row["recorded"]["entered_focus"] is True
    assert 0 <= row["simulated"]["front_share"] <= 1
    assert load(out / "scenarios" / "mycircle.toml").variant == "focus"


def test_any_flight_with_its_room_avoid_stop(tmp_path, room):
    def helmet(t):  # walks at the hovering drone from 3 m, at 1 m/s from 2 s, stops 0.3 m short
        return None if t < 2.0 else (0.0, max(3.0 - (t - 2.0), 0.3))

    def drone(t):  # hovers, then backs off along +x at 0.5 m/s once the person is within 0.8 m
        return (0.5 * max(t - 4.2, 0.0), 0.0, 1.0, 0.0)

    log = vicon(tmp_path / "myavoid.csv", fn(drone, 9.0), fn(helmet, 9.0))
    room.write_text("[room]\nrectangle = [-3.0, -3.0, 3.0, 3.5]\n")
    out = tmp_path / "out"
    assert main(["flights", "replay", "--flight", str(log), "--room", str(room), "--group", "avoid-stop",
                 "--preset", "as_flown", "--out", str(out)]) == 0
    res = json.loads((out / "replay.json").read_text())
    (row,) = res["groups"]["avoid-stop"]["as_flown"]["rows"]
    # 0.1 m moved (the reaction) at 4.4 s, the person then 0.6 m away
    assert row["recorded"]["reaction_distance"] == pytest.approx(0.6, abs=0.05)
    assert res["presets"]["as_flown"]["summary"]["runs"] == 1
    assert load(out / "scenarios" / "myavoid.toml").world.bounds == (-3.0, -3.0, 3.0, 3.5)


def _one_line(capsys, argv, match):
    assert main(["flights", "replay", *argv]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert re.search(match, err), err
    assert "Traceback" not in err


def _bad_input(tmp_path, kind):
    """(argv, expected message) of one bad input."""
    room = tmp_path / "room.toml"
    room.write_text(ROOM)
    good = synthetic(tmp_path, T=12.0, gap=(6.0, 7.0))
    out = ["--out", str(tmp_path / "out")]
    if kind == "not a vicon log":
        p = tmp_path / "bad.csv"
        p.write_text("t,x,y\n0,1,2\n")
        return ["--flight", str(p), "--room", str(room), "--group", "chase", *out], r"bad\.csv: no drone_lukas_\* samples"
    if kind == "wrong fields":
        p = tmp_path / "two.csv"
        p.write_text("0,drone_lukas_posx\n")
        return ["--flight", str(p), "--room", str(room), "--group", "chase", *out], r"two\.csv: line 1: expected time_ms"
    if kind == "non-numeric value":
        p = tmp_path / "nan.csv"
        p.write_text("0,drone_lukas_posx,abc\n")
        return ["--flight", str(p), "--room", str(room), "--group", "chase", *out], r"nan\.csv: line 1: time or value"
    if kind == "missing file":
        return (["--flight", str(tmp_path / "gone.csv"), "--room", str(room), "--group", "chase", *out],
                r"gone\.csv: cannot read the Vicon log")
    if kind == "no helmet":
        p = synthetic(tmp_path, name="alone", helmet=None)
        return ["--flight", str(p), "--room", str(room), "--group", "chase", *out], r"alone: no helmet track"
    if kind == "too short (chase)":
        p = synthetic(tmp_path, name="short", T=1.5)
        return ["--flight", str(p), "--room", str(room), "--group", "maze", *out], r"short: too short to replay"
    if kind == "too short (focus)":
        p = synthetic(tmp_path, name="blink", T=1.5, helmet=circler)
        return ["--flight", str(p), "--room", str(room), "--group", "focus", *out], r"blink: .*too short"
    if kind == "no reaction (avoid)":
        late = synthetic(tmp_path, name="mychase", T=12.0, gap=(-1.0, 2.0))  # the person comes at 2 s
        return (["--flight", str(late), "--room", str(room), "--group", "avoid-stop", *out],
                r"mychase: the recorded drone never moved")
    if kind == "room not TOML":
        room.write_text("[room\n")
        return ["--flight", str(good), "--room", str(room), "--group", "chase", *out], r"--room: room file .*not valid TOML"
    if kind == "room without walls":
        room.write_text("[room]\nceiling = 3.0\n")
        return ["--flight", str(good), "--room", str(room), "--group", "chase", *out], r"--room: room file .*needs a rectangle"
    if kind == "drone outside the room":
        room.write_text("[room]\nrectangle = [5.0, 5.0, 9.0, 9.0]\n")
        return (["--flight", str(good), "--room", str(room), "--group", "chase", *out],
                r"--room .*room\.toml: mychase: drone.start: .* outside the room")
    if kind == "window in a gap":
        return (["--flight", str(good), "--room", str(room), "--group", "chase", "--at", "5", *out],
                r"mychase: window 5\.0-8\.0 s crosses a helmet tracking gap \(6\.0-7\.0 s\)")
    if kind == "bad --at":
        return ["--flight", str(good), "--room", str(room), "--group", "chase", "--at", "x", *out], r"--at x: expected"
    if kind == "window too short":
        return ["--flight", str(good), "--room", str(room), "--window", "1", *out], r"--window 1: at least 2 s"
    if kind == "flight without room":
        return ["--flight", str(good), "--group", "chase", *out], r"--flight needs --room"
    if kind == "unknown kind of flight":
        return ["--flight", str(good), "--room", str(room), *out], r"--flight .*mychase\.csv: give --group"
    if kind == "--at with avoid runs":
        return ["--flight", str(good), "--room", str(room), "--group", "focus", "--at", "3", *out], r"--at: .*chase and maze"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", [
    "not a vicon log", "wrong fields", "non-numeric value", "missing file", "no helmet", "too short (chase)",
    "too short (focus)", "no reaction (avoid)", "room not TOML", "room without walls",
    "drone outside the room", "window in a gap", "bad --at", "window too short", "flight without room",
    "unknown kind of flight", "--at with avoid runs",
])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, kind):
    argv, match = _bad_input(tmp_path, kind)
    _one_line(capsys, argv, match)


# --- the thesis's logs, read in place ---------------------------------------------------

needs_data = pytest.mark.skipif(F.data_root() is None, reason=(
    "thesis flight logs absent: set CATCHME_SHARED to the folder holding data/thesis-flights "
    "(or CATCHME_FLIGHTS to the folder holding vicon/)"))


@needs_data
def test_thesis_chase_windows_never_cross_a_gap():
    for name in ("general1", "test1", "test2", "maze1"):
        f = F.load_run(name)
        starts = rg.find_windows(f, rg.WINDOW, rg.WINDOWS)
        assert 1 <= len(starts) <= rg.WINDOWS
        for t0 in starts:
            for b in (f.drone, f.helmet):
                assert not [g for g in b.gaps if g[0] < t0 + rg.WINDOW and g[1] > t0 - rg.PRE]
            w = rg.prepare_window(f, t0, rg.WINDOW, F.YAW_OFFSET_DEG, "chase")
            assert np.hypot(*np.subtract(w.start, f.drone.at([t0])[0, :2])) < 1e-9


@needs_data
@pytest.mark.parametrize("argv, match", [
    (["--runs", "general1", "--at", "15"], r"general1: window 15\.0-18\.0 s crosses a helmet tracking gap"),
    (["--runs", "maze1", "--at", "500"], r"maze1: window 500\.0-503\.0 s outside the drone track"),
    (["--group", "focus", "--runs", "general1"], r"--runs: general1 not among the focus runs"),
])
def test_thesis_bad_windows_are_one_line(tmp_path, capsys, argv, match):
    _one_line(capsys, [*argv, "--out", str(tmp_path)], match)


@needs_data
def test_a_room_file_replaces_the_thesis_runs_room(tmp_path, room):
    assert main(["flights", "replay", "--runs", "approach1", "--room", str(room), "--preset", "as_flown",
                 "--out", str(tmp_path)]) == 0
    sc = load(tmp_path / "scenarios" / "approach1.toml")
    assert sc.world.bounds == (-3.0, -3.0, 6.0, 6.0) and len(sc.world.seg) == 5


@pytest.mark.slow
@needs_data
def test_thesis_focus_and_chase_groups(tmp_path):
    assert main(["flights", "replay", "--group", "focus", "--preset", "as_written", "--out", str(tmp_path / "f")]) == 0
    res = json.loads((tmp_path / "f" / "replay.json").read_text())
    rows = res["groups"]["focus"]["as_written"]["rows"]
    assert [r["run"] for r in rows] == ["yaw1", "yaw2"]
    for r in rows:  # the recorded side is the evidence study's statistic of the log
        real = ev.focus_stats(ev.from_flight(F.load_run(r["run"])))
        assert r["recorded"]["front_share"] == pytest.approx(real["front_share"])
        assert r["recorded"]["front_share"] > 0.8
    assert main(["flights", "replay", "--runs", "test1", "--windows", "2", "--preset", "as_flown",
                 "--out", str(tmp_path / "c")]) == 0
    res = json.loads((tmp_path / "c" / "replay.json").read_text())
    assert list(res["groups"]) == ["chase"] and res["groups"]["chase"]["as_flown"]["summary"]["windows"] == 2


# --- the lead-in: the drone led along the recorded path first -----------------------------

LEAD = "t,x,y,yaw_deg\n0.0,0.0,0.0,0.0\n1.0,1.0,0.0,90.0\n"


def _led(tmp_path, lead=LEAD, person=True):
    (tmp_path / "lead.csv").write_text(lead)
    (tmp_path / "p.csv").write_text("t,x,y\n0.0,0.5,0.0\n")
    people = '[[people]]\nbehaviour = "replay"\ntrack = "p.csv"\n' if person else ""
    path = tmp_path / "led.toml"
    path.write_text(f'duration = 2.0\n{ROOM}\n[drone]\nstart = [0.0, 0.0]\nlead_track = "lead.csv"\n{people}')
    return path


def test_a_led_drone_follows_its_track_then_flies(tmp_path):
    sc = load(_led(tmp_path))
    traj = run_episode(sc, Hold(), 0, log_frames=False)
    led = traj.t <= 1.0 + 1e-9
    assert np.allclose(traj.pose[led, 0], traj.t[led], atol=1e-9) and np.allclose(traj.pose[led, 1], 0.0)
    assert np.degrees(traj.pose[led, 3][-1]) == pytest.approx(90.0)
    # through the standing person while led: the recording is what happened, no contact
    assert traj.outcome == "survived" and traj.min_separation > 0.2
    free = traj.t > 1.0 + 1e-9
    assert traj.velocity[free][0, 0] == pytest.approx(1.0, abs=0.05)  # released at the track's speed
    assert traj.pose[free, 0].min() > 1.0 and abs(traj.velocity[-1, 0]) < 0.2  # then brakes


@pytest.mark.parametrize("lead, match", [
    ("t,x,y\n0,0,0\n1,1,0\n", r"line 1: expected the header t,x,y,yaw_deg"),
    ("t,x,y,yaw_deg\n0,0,0,0\n0,1,0,0\n", r"line 3: time 0.0 does not increase"),
    ("t,x,y,yaw_deg\n0,0,0,0\n", r"needs at least two samples from time 0"),
    ("t,x,y,yaw_deg\n0,0,0,0\n1,1,nan,0\n", r"line 3: expected four finite numbers"),
])
def test_bad_lead_track_is_a_one_line_scenario_error(tmp_path, lead, match):
    with pytest.raises(ScenarioError, match=r"drone.lead_track: lead track .*lead\.csv: " + match) as e:
        load(_led(tmp_path, lead))
    assert "\n" not in str(e.value)


def test_windows_with_a_lead_in(tmp_path, room, capsys):
    log = synthetic(tmp_path, T=14.0, gap=(6.0, 7.0))
    f = F.parse(log)
    for t0 in rg.find_windows(f, 3.0, 10, lead=2.0):  # window and lead-in clear of the gap
        assert t0 + 3.0 <= 6.0 or t0 - 2.0 - rg.PRE >= 7.0
    out = tmp_path / "out"
    assert main(["flights", "replay", "--flight", str(log), "--room", str(room), "--group", "chase", "--lead", "2",
                 "--at", "10", "--preset", "as_flown", "--out", str(out)]) == 0
    sc = load(out / "scenarios" / "mychase-10.0.toml")
    assert sc.duration == pytest.approx(5.0) and sc.lead_track.endswith("mychase-10.0-lead.csv")
    res = json.loads((out / "replay.json").read_text())
    (row,) = res["groups"]["chase"]["as_flown"]["rows"]
    assert row["simulated"]["error_at"]["1"] < 0.15 and res["windows"]["lead"] == 2.0
    assert "--lead 2" in res["command"]
    capsys.readouterr()
    _one_line(capsys, ["--flight", str(log), "--room", str(room), "--group", "chase", "--lead", "2", "--at", "8",
                       "--out", str(out)],
              r"mychase: window 8\.0-11\.0 s with its 2 s lead-in crosses a helmet tracking gap \(6\.0-7\.0 s\)")
