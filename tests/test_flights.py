"""catchme.eval.data.flights: the thesis's Vicon logs, their pitfalls, and bad files.

The tests on the real logs skip when ``shared/data/thesis-flights`` is absent
(set ``CATCHME_SHARED`` or ``CATCHME_FLIGHTS``); the pitfall tests run on
synthetic CSV text.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from catchme.eval.data import flights as F
from catchme.eval.studies import atlas as A
from catchme.eval.errors import UserError

ROOT = F.data_root()
needs_data = pytest.mark.skipif(
    ROOT is None, reason="thesis flight logs not found: set CATCHME_SHARED to the shared folder "
    "holding data/thesis-flights (or CATCHME_FLIGHTS to the folder holding vicon/)")
RUNS = F.list_runs() if ROOT is not None else []
CH = ("posx", "posy", "posz", "qw", "qx", "qy", "qz")


def _quat_yaw(yaw):
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _csv(tmp_path, samples, body="drone", name="synthvicon.csv", extra=""):
    """Write ``samples`` = [(t_ms, (x, y, z), (qw, qx, qy, qz)), ...] as a log."""
    lines = []
    for t, p, q in samples:
        for c, v in zip(CH, (*p, *q)):
            lines.append(f"{t},{body}_lukas_{c},{v}")
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


def _walk(n=50, dt_ms=25.0, speed=1.0, yaw=0.0):
    return [(i * dt_ms, (speed * i * dt_ms / 1000, 0.0, 1.0), _quat_yaw(yaw)) for i in range(n)]


def test_group_of_covers_the_readme_table():
    assert F.group_of("approach1") == "avoid-stop"
    assert F.group_of("approachThrough10") == "avoid-through"
    assert [F.group_of(n) for n in ("maze1", "general1", "test1", "test2", "yaw1", "yaw2")] == \
        ["maze", "open-space", "chase", "chase", "focus", "focus"]
    with pytest.raises(F.FlightLogError, match="unknown thesis run 'approach12'"):
        F.group_of("approach12")


@pytest.mark.parametrize("dt_ms", [20.0, 25.0, 45.0])
def test_speed_uses_logged_times_not_a_rate(tmp_path, dt_ms):
    f = F.parse(_csv(tmp_path, _walk(dt_ms=dt_ms, speed=1.5)))
    v = f.drone.horizontal_speed()
    assert np.nanmedian(v) == pytest.approx(1.5, rel=1e-9)


def test_irregular_sampling_still_gives_the_true_speed(tmp_path):
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(15, 60, 200))
    f = F.parse(_csv(tmp_path, [(ti, (0.8 * ti / 1000, 0.0, 1.0), _quat_yaw(0)) for ti in t]))
    assert np.nanmax(np.abs(f.drone.horizontal_speed() - 0.8)) < 1e-9


def test_stale_first_row_is_dropped(tmp_path):
    s = _walk()
    s[0] = (s[0][0], (0.5, 0.5, 0.02), s[0][2])  # on the ground, then a jump to the hover
    f = F.parse(_csv(tmp_path, s))
    assert f.drone.dropped["stale"] == 1 and f.drone.t[0] == pytest.approx(0.025)


@pytest.mark.parametrize("width", [1, 2])
def test_orientation_glitch_is_dropped(tmp_path, width):
    s = _walk(yaw=0.3)
    for i in range(20, 20 + width):
        s[i] = (s[i][0], s[i][1], _quat_yaw(0.3 + math.radians(90)))
    f = F.parse(_csv(tmp_path, s))
    assert f.drone.dropped["glitch"] == width and f.drone.t.size == 50 - width
    assert np.allclose(f.drone.yaw(), 0.3)


def test_a_real_turn_is_not_a_glitch(tmp_path):
    s = _walk()
    s = [(t, p, _quat_yaw(0.0 if i < 20 else math.radians(90))) for i, (t, p, _) in enumerate(s)]
    f = F.parse(_csv(tmp_path, s))
    assert f.drone.dropped["glitch"] == 0


def test_gaps_are_marked_and_never_bridged(tmp_path):
    s = [x for x in _walk(n=80) if not 500 < x[0] < 1500]  # 1 s without samples
    f = F.parse(_csv(tmp_path, s))
    assert f.drone.gaps.shape == (1, 2)
    assert f.drone.gaps[0] == pytest.approx([0.5, 1.5])
    p = f.drone.at([0.4875, 1.0, 1.6])
    assert p[0, 0] == pytest.approx(0.4875) and np.isnan(p[1]).all() and p[2, 0] == pytest.approx(1.6)
    v = f.drone.horizontal_speed()
    near = (f.drone.t > 0.4) & (f.drone.t < 1.6)
    assert np.isnan(v[near]).all() and np.nanmedian(v) == pytest.approx(1.0)


def test_late_helmet_track_is_nan_before_it_starts(tmp_path):
    drone = _csv(tmp_path, _walk(), name="a.csv").read_text()
    helmet = [(t + 1000, p, q) for t, p, q in _walk(n=20)]
    path = _csv(tmp_path, helmet, body="helmet", name="bvicon.csv", extra=drone)
    f = F.parse(path)
    assert f.name == "b" and f.helmet.t[0] == pytest.approx(1.0)
    assert np.isnan(f.helmet_at([0.5])).all() and np.isfinite(f.helmet_at([1.2])).all()


@pytest.mark.parametrize("text, match", [
    ("1.0,drone_lukas_posx\n", r"line 1: expected time_ms,channel,value"),
    ("abc,drone_lukas_posx,1.0\n", r"line 1: time or value is not a number"),
    ("1.0,helmet_lukas_posx,1.0\n", r"no drone_lukas_\* samples"),
    ("", r"no drone_lukas_\* samples"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, match):
    path = tmp_path / "badvicon.csv"
    path.write_text(text)
    with pytest.raises(F.FlightLogError, match=match) as info:
        F.parse(path)
    assert "\n" not in str(info.value) and isinstance(info.value, UserError)


def test_missing_run_and_missing_folder(tmp_path):
    with pytest.raises(F.FlightLogError, match="thesis flight logs not found"):
        F.load_run("approach1", root=tmp_path)
    (tmp_path / "vicon").mkdir()
    with pytest.raises(F.FlightLogError, match="no Vicon log for run 'nope'"):
        F.load_run("nope", root=tmp_path)


@needs_data
@pytest.mark.parametrize("name", RUNS)
def test_every_shared_log_loads_clean(name):
    f = F.load_run(name)
    assert f.group == F.group_of(name) and f.helmet is not None
    for b in (f.drone, f.helmet):
        assert np.all(np.diff(b.t) > 0) and b.pos.shape == (b.t.size, 3) and b.quat.shape == (b.t.size, 4)
        assert np.allclose(np.linalg.norm(b.quat, axis=1), 1.0)
        # no sample-to-sample rotation glitch survives inside a tracked stretch
        v = b.horizontal_speed()
        assert np.nanmax(v) < F.MAX_SPEED
    assert f.helmet.t[0] > f.drone.t[0]  # the README's late helmet tracks


def test_every_shared_log_is_listed():
    if ROOT is None:
        pytest.skip("thesis flight logs not found (CATCHME_SHARED)")
    assert len(RUNS) == 27 and set(RUNS) <= set(F.GROUPS)


@pytest.mark.slow
@needs_data
def test_yaw_offset_constant_matches_the_logs():
    e = F.estimate_yaw_offset()
    assert len(e["per_run"]) == 21
    assert e["mean_deg"] == pytest.approx(F.YAW_OFFSET_DEG, abs=0.05)
    assert e["std_deg"] < 15.0


@needs_data
def test_crash_rule_finds_the_thesis_avoid_stop_crashes():
    got = tuple(A.outcome(F.load_run(f"approach{i}"))["crashed"] for i in range(1, 12))
    assert got == F.THESIS_STOP_CRASHED


@pytest.mark.slow
@needs_data
def test_script_replica_reproduces_the_published_avoid_stop_speeds():
    cs = A.corrected_speeds()
    stop = [r for r in cs.values() if r["group"] == "avoid-stop"]
    assert len(stop) == 11 and len(cs) == 21
    err = np.array([r["thesis_metric"] - r["thesis"] for r in stop])
    # 7 of 11 within 0.1 (thesis units); the author's hand-set windows explain the rest
    assert np.sum(np.abs(err) < 0.1) >= 7 and np.median(np.abs(err)) < 0.07
    ratio = np.array([r["corrected"] / r["thesis_metric"] for r in cs.values()])
    assert np.all((ratio > 0.7) & (ratio < 0.85))  # 20 ms assumed, ~25 ms logged


def test_thesis_speed_on_a_synthetic_walk(tmp_path):
    """The replica divides cm steps by 20 ms; the correction by the logged 25 ms."""
    drone = [(i * 25.0, (0.0, 0.0, 1.0) if i * 25 < 2000 else (0.0, 0.2, 1.0), _quat_yaw(0))
             for i in range(120)]
    helmet = [(i * 25.0, (-3.0 + 1.2 * i * 0.025, 0.0, 1.8), _quat_yaw(0)) for i in range(100)]
    path = tmp_path / "walkvicon.csv"
    _csv(tmp_path, helmet, body="helmet", name="h.csv")
    path.write_text(_csv(tmp_path, drone, name="d.csv").read_text() + (tmp_path / "h.csv").read_text())
    s = F.thesis_speed(F.parse(path))
    assert s["corrected"] == pytest.approx(1.2, rel=1e-6)
    assert s["thesis_metric"] == pytest.approx(1.2 * 25 / 20, rel=0.05)


@pytest.mark.slow
@needs_data
def test_committed_corrected_scale_matches_the_logs():
    """The harness's corrected scale is committed numbers; recompute them here."""
    from catchme.eval.harness import protocols as P
    cs = A.corrected_speeds()
    stop = [cs[f"approach{i}"]["corrected"] for i in range(1, 12)]
    assert P._STOP_CORRECTED == pytest.approx(stop, abs=5e-4)
    assert P.SPEED_FACTOR == pytest.approx(A.bias_summary(cs)["corrected_over_published"]["median"], abs=5e-4)


@pytest.mark.parametrize("pid", ["avoid-stop", "avoid-through", "avoid-wall"])
def test_harness_keeps_both_scales(pid):
    from catchme.eval.harness.protocols import PROTOCOLS, SPEED_FACTOR
    ref = PROTOCOLS[pid].thesis["*"]
    assert [c for _, c in ref.runs_corrected] == [c for _, c in ref.runs]
    ratio = np.array([a for a, _ in ref.runs_corrected]) / np.array([a for a, _ in ref.runs])
    assert np.all((ratio > 0.6) & (ratio < 0.87)) and ref.corrected_note
    if pid != "avoid-stop":  # no matching logs: the stated assumption, one factor
        assert ratio == pytest.approx(SPEED_FACTOR, abs=2e-3)
    assert ref.threshold_range_corrected == pytest.approx(np.array(ref.threshold_range) * SPEED_FACTOR, abs=1e-3)


@pytest.mark.parametrize("argv, match", [
    (["--out", "FILE"], r"catchme flights: --out .* is a file; give a folder"),
    (["--out", "DIR", "--data", "NOWHERE"], r"catchme flights: --data .* has no vicon/ folder"),
])
def test_atlas_cli_mistakes_are_one_line(tmp_path, capsys, argv, match):
    from catchme.eval.cli import main
    (tmp_path / "FILE").write_text("x")
    argv = [str(tmp_path / a) if a in ("FILE", "DIR", "NOWHERE") else a for a in argv]
    assert main(["flights", "atlas", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and __import__("re").search(match, err)


@pytest.mark.slow
@needs_data
def test_atlas_cli_writes_markdown_json_and_figures(tmp_path):
    import json
    from catchme.eval.cli import main
    out = tmp_path / "thesis-flights"
    assert main(["flights", "atlas", "--out", str(out)]) == 0
    res = json.loads((out / "atlas.json").read_text())
    assert len(res["avoidance"]) == 21 and set(res["chases"]) == {"maze1", "general1", "test1", "test2"}
    assert {p.name for p in out.glob("*.png")} == {"tracks-avoid-stop.png", "tracks-avoid-through.png",
                                                     "tracks-chases.png", "crash-vs-speed.png", "distributions.png"}
    md = (tmp_path / "thesis-flights.md").read_text()
    assert "| approach5 | avoid-stop |" in md and f"**{F.YAW_OFFSET_DEG:.1f} deg**" in md
