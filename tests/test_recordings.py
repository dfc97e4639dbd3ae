"""Loader for the real VL53L5CX recordings and the perception checks on them.

Synthetic-file tests always run; tests on the real recordings skip when the
folder (``$CATCHME_DATA`` or ``../shared/data/matrix-tof-flights``) is absent.
The figures pinned here are those of ``catchme recordings check`` and
``catchme recordings perception`` quoted in docs/recordings.md.
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from catchme.eval.studies import recordings_check as chk
from catchme.eval.studies import recordings_perception as perc
from catchme.eval.cli import main as cli
from catchme.eval.data.recording_runs import parse_list, resolve
from catchme.eval.data import recordings as R

ROOT = R.data_root()
needs_data = pytest.mark.skipif(
    ROOT is None,
    reason="real recordings not found: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights",
)

STATE_HEAD = "timeStamp,stateEstimate.x,stateEstimate.y,stateEstimate.z,stateEstimate.vx,stateEstimate.vy,stateEstimate.vz"
ATT_HEAD = "timeStamp,stateEstimate.roll,stateEstimate.pitch,stateEstimate.yaw"
VICON_HEAD = "name,timeStamp,posx,posy,posz,qw,qx,qy,qz"


def _roles():
    """The default runs per role of the real folder (taken from the folder)."""
    return resolve(ROOT, {})


# ------------------------------------------------------- synthetic files
def _tof_block(ts, dist, status):
    return [f"{ts},0,0"] + [f"{d},1,{s}" for d, s in zip(dist, status)]


def _write_run(d: Path, tof_lines, state_extra="", att_head=ATT_HEAD, vicon=None):
    d.mkdir(parents=True, exist_ok=True)
    (d / "state_ToF.csv").write_text("\n".join(tof_lines) + "\n")
    (d / "state_Crazyflie_group00.csv").write_text(
        STATE_HEAD + "\n100,0,0,0.3,0,0,0\n200,0.1,0,0.3,1,0,0\n" + state_extra)
    extra = ",4000" if att_head != ATT_HEAD else ""
    (d / "state_Crazyflie_group01.csv").write_text(
        f"{att_head}\n100,0,0,170{extra}\n200,0,0,-170{extra}\n")
    if vicon is not None:
        (d / "state_Vicon.csv").write_text(VICON_HEAD + "\n" + vicon)
    return d


def _two_frames():
    dist = np.arange(64) * 10 + 100  # zone k reads 100 + 10 k mm
    status = np.full(64, 5)
    status[1], status[2], status[3] = 9, 255, 4  # 9 valid; 255 and 4 invalid
    return _tof_block(1000, dist, status) + _tof_block(1066, dist + 1, status)


@pytest.mark.parametrize("att_head", [ATT_HEAD, ATT_HEAD + ",pm.vbatMV"])
def test_synthetic_run_shapes_nan_and_units(tmp_path, att_head):
    lines = _two_frames() + ["1133,0,0", "5,1,5"]  # truncated third block is dropped
    vicon = "Drone,100,1,2,3,1,0,0,0\nSurface,100,4,5,6,1,0,0,0\nDrone,120,1,2,3,1,0,0,0\n"
    rec = R.load_run(_write_run(tmp_path / "A9", lines, att_head=att_head, vicon=vicon))
    assert rec.name == "A9"
    assert rec.frames.shape == (2, 8, 8) and rec.raw_status.shape == (2, 64)
    np.testing.assert_allclose(rec.t, [1.0, 1.066])
    flat = rec.frames[0].ravel()[np.argsort(R.DRIVER_TO_CANONICAL)]  # back to driver order
    assert np.isnan(flat[[2, 3]]).all()
    np.testing.assert_allclose(flat[[0, 1, 4, 63]], [0.1, 0.11, 0.14, 0.73])
    assert rec.raw_status[0, 2] == 255
    np.testing.assert_allclose(rec.attitude.yaw, np.deg2rad([170, -170]))
    assert set(rec.vicon) == {"Drone", "Surface"} and rec.vicon["Drone"].pos.shape == (2, 3)
    assert rec.vicon["Surface"].quat.shape == (1, 4)
    with pytest.raises(ValueError):
        rec.frames[0, 0, 0] = 1.0  # read-only


def test_yaw_at_unwraps_across_pi(tmp_path):
    rec = R.load_run(_write_run(tmp_path / "R9", _two_frames()))
    # 170 deg -> -170 deg is +20 deg through 180, not -340 deg through 0
    assert np.rad2deg(rec.yaw_at(0.15)) == pytest.approx(180.0)


def test_missing_vicon_is_none(tmp_path):
    rec = R.load_run(_write_run(tmp_path / "O9", _two_frames(), vicon=""))
    assert rec.vicon is None
    assert R.load_run(_write_run(tmp_path / "O8", _two_frames())).vicon is None


def test_repeated_stamps_are_spread_back():
    t = R._respace(np.array([1.0, 1.133, 1.133, 1.2]))
    np.testing.assert_allclose(t, [1.0, 1.0665, 1.133, 1.2])


@pytest.mark.parametrize("flip_rows, flip_cols, zone0_at", [
    (False, False, (0, 0)),
    (True, False, (7, 0)),
    (False, True, (0, 7)),
    (True, True, (7, 7)),
])
def test_reordering(flip_rows, flip_cols, zone0_at):
    z = np.zeros(64)
    z[0], z[1] = 1.0, 2.0  # driver zones 0 and 1: neighbours in one driver row
    f = R.to_canonical(z, flip_rows, flip_cols)
    assert f.shape == (8, 8)
    assert tuple(np.argwhere(f == 1.0)[0]) == zone0_at
    r, c = np.argwhere(f == 2.0)[0]
    assert r == zone0_at[0] and abs(c - zone0_at[1]) == 1


def test_found_mapping_is_driver_order():
    # docs/recordings.md: floor in high driver rows, left in low driver columns
    assert not R.DRIVER_FLIP_ROWS and not R.DRIVER_FLIP_COLS
    np.testing.assert_array_equal(R.DRIVER_TO_CANONICAL, np.arange(64))
    z = np.arange(64)
    np.testing.assert_array_equal(R.to_canonical(z)[2], z[16:24])


def _corrupt(lines, i, text):
    out = list(lines)
    out[i] = text
    return out


@pytest.mark.parametrize("target, mutate, match", [
    ("tof", lambda l: _corrupt(l, 5, "12,x,5"), r"state_ToF\.csv, line 6: not an integer"),
    ("tof", lambda l: _corrupt(l, 7, "12,5"), r"state_ToF\.csv, line 8: expected 3 fields"),
    ("tof", lambda l: _corrupt(l, 65, "1066,1,255"), r"state_ToF\.csv, line 66: expected a frame header"),
    ("tof", lambda l: _corrupt(l, 65, "900,0,0"), r"state_ToF\.csv, line 66: .*goes backwards"),
    ("tof", lambda l: l[:1] + l[2:], r"state_ToF\.csv, line 65: frame header inside a frame block"),
])
def test_malformed_tof_names_file_and_line(tmp_path, target, mutate, match):
    d = _write_run(tmp_path / "A9", mutate(_two_frames()))
    with pytest.raises(ValueError, match=match):
        R.load_run(d)


@pytest.mark.parametrize("name, text, match", [
    ("state_Crazyflie_group00.csv", STATE_HEAD + "\n100,0,0,zz,0,0,0\n",
     r"group00\.csv, line 2: not a number"),
    ("state_Crazyflie_group00.csv", STATE_HEAD + "\n100,0,0\n", r"group00\.csv, line 2: expected 7 fields"),
    ("state_Crazyflie_group01.csv", "timeStamp,stateEstimate.roll\n1,2\n",
     r"group01\.csv, line 1: missing column"),
    ("state_Vicon.csv", VICON_HEAD + "\nDrone,1,2,3\n", r"Vicon\.csv, line 2: expected 9 fields"),
    ("state_Vicon.csv", VICON_HEAD + "\nDrone,1,2,3,4,5,6,7,x\n", r"Vicon\.csv, line 2: not a number"),
])
def test_malformed_logs_name_file_and_line(tmp_path, name, text, match):
    d = _write_run(tmp_path / "A9", _two_frames())
    (d / name).write_text(text)
    with pytest.raises(ValueError, match=match):
        R.load_run(d)


def test_data_root_honours_env(tmp_path, monkeypatch):
    monkeypatch.setenv("CATCHME_DATA", str(tmp_path))
    assert R.data_root() == tmp_path
    monkeypatch.setenv("CATCHME_DATA", str(tmp_path / "absent"))
    assert R.data_root() is None


# ------------------------------------------------------- real recordings
@needs_data
def test_list_runs():
    runs = R.list_runs()
    assert {"A0", "A5", "R0", "R1", "O16"} <= set(runs)
    assert runs.index("A7") < runs.index("R0") < runs.index("O0") < runs.index("O2") < runs.index("O10")


@needs_data
@pytest.mark.parametrize("name", ["A0", "A5", "R1", "O16"])
def test_real_run_shapes_and_nan(name):
    rec = R.load_run(name)
    n = len(rec.t)
    assert n > 200 and rec.frames.shape == (n, 8, 8) and rec.raw_status.shape == (n, 64)
    assert np.all(np.diff(rec.t) > 0)
    valid = R.to_canonical(np.isin(rec.raw_status, R.VALID_STATUS))
    np.testing.assert_array_equal(np.isfinite(rec.frames), valid)
    assert np.nanmax(rec.frames) < 5.0
    assert np.abs(rec.attitude.yaw).max() <= np.pi + 1e-9  # radians
    if name == "A5":
        assert rec.vicon is None
    else:
        assert rec.vicon["Drone"].pos.shape[1] == 3 and rec.vicon["Drone"].quat.shape[1] == 4


@needs_data
def test_floor_in_bottom_rows_of_low_hover_frame():
    # A3 hovering 0.3-0.45 m high with the panel more than 2.5 m ahead
    rec = R.load_run("A3")
    pos, _ = chk.pose_at(rec.vicon["Drone"], rec.t)
    far = rec.vicon["Surface"].pos[:, 0].mean() - pos[:, 0] > 2.5
    k = np.flatnonzero((pos[:, 2] > 0.3) & (pos[:, 2] < 0.45) & far)[0]
    f = rec.frames[k]
    assert np.nanmedian(f[7]) < 1.3  # the floor, about 0.9 m
    assert np.all(np.nan_to_num(f[:4], nan=9.0) > 2.5)  # nothing near in the top half


@pytest.mark.slow
@needs_data
def test_floor_rows_statistics():
    frac, n = chk.floor_rows(_roles().approach)
    assert n > 500
    assert frac[6] > 0.95 and frac[7] > 0.95
    assert frac[:4].max() < 0.01


@pytest.mark.slow
@needs_data
@pytest.mark.parametrize("run", ["R0", "R1"])
def test_panel_side_and_sweep_direction(run):
    d = chk.panel_columns(_roles().rotate)[run]
    assert d["left_lo"] > 3 * d["left_hi"]  # panel left of heading -> low columns
    assert d["right_hi"] > 2 * d["right_lo"]
    assert d["slope"] < -0.05  # centroid column falls as the bearing grows (CCW)
    assert d["sweep_corr"] > 0.5  # CCW yaw sweeps the scene toward column 7


@pytest.mark.slow
@needs_data
def test_ranges_are_perpendicular_depth():
    # reported: edge-column ratio RMS depth 0.0184, slant 0.0469
    r = chk.range_models(_roles().approach)["ratio"]
    assert r["rms_depth"] < 0.0184 + 0.002
    assert r["rms_slant"] > 0.0469 - 0.005
    assert r["rms_depth"] < 0.5 * r["rms_slant"]
    for j in (0, 7):  # the outer columns read like depth, not 1/cos-longer
        c = r["per_col"][j]
        assert abs(c["measured"] - c["depth"]) < abs(c["measured"] - c["slant"])


# Reported in docs/recordings.md: 7 false detections in 1.17 min on R0 + R1
# (5.96 per minute). Margin: one detection (+0.85 per minute, limit 6.8).
ROTATE_FALSE_REPORTED = 7
ROTATE_FALSE_MARGIN = 1


@pytest.mark.slow
@needs_data
def test_rotate_false_detection_rate_does_not_rise():
    rotate = _roles().rotate
    rows = chk.detection_table(rotate)
    count, minutes, per_min = chk.pooled(rows, rotate)
    limit = (ROTATE_FALSE_REPORTED + ROTATE_FALSE_MARGIN) / minutes
    assert per_min <= limit, f"{count} false detections in {minutes:.2f} min on the Rotate runs"


@needs_data
def test_o16_person_is_detected():
    rows = chk.detection_table(["O16"])
    o = rows["O16"]
    assert o["count"] >= 10
    inside = chk.near_in_time(o["rec"].t[o["hits"]], o["rec"].t[chk.person_frames(o["rec"])])
    assert inside.mean() > 0.5  # most detections come while the person is in view


# ------------------------------------------------- run roles from the folder
def _folder(tmp_path, runs, table=None):
    """A synthetic recordings folder with the given runs (name -> Vicon text)."""
    for name, vicon in runs.items():
        group = {"A": "Approach", "R": "Rotate", "O": "Object"}[name[0]]
        _write_run(tmp_path / group / name, _two_frames(), vicon=vicon)
    if table:
        (tmp_path / "runs.csv").write_text("run,group,description,vicon\n" + "".join(
            f'{n},x,"{d}",Yes\n' for n, d in table.items()))
    return tmp_path


BOTH = "Drone,100,0,0,0.5,1,0,0,0\nSurface,100,3,0,0.3,1,0,0,0\n"
DRONE = "Drone,100,0,0,0.5,1,0,0,0\n"


@pytest.mark.parametrize("text, expected", [
    (None, None), ("", []), ("A0", ["A0"]), (" A0, R1 ,,O16", ["A0", "R1", "O16"]),
])
def test_parse_list(text, expected):
    assert parse_list(text) == expected


@pytest.mark.parametrize("asked, roles, notes", [
    ({}, {"approach": ["A1"], "rotate": ["R3"], "object": ["O2"], "person": ["O7"]},
     [r"approach run A4 left out of that role: its state_Vicon.csv has the bodies Drone, not Surface"]),
    ({"approach": ["A0", "A1"], "person": ["O2"]},
     {"approach": ["A1"], "rotate": ["R3"], "object": ["O2"], "person": []},
     [r"approach runs not in .*: A0; going on without them",
      r"person run O2 left out of that role: it has no state_Vicon.csv"]),
    ({"rotate": [], "object": ["O2", "O2", "O9"]},
     {"approach": ["A1"], "rotate": [], "object": ["O2"], "person": ["O7"]},
     [r"object runs not in .*: O9", r"approach run A4 left out of that role"]),
])
def test_roles_come_from_the_folder(tmp_path, asked, roles, notes):
    root = _folder(tmp_path, {"A1": BOTH, "A4": DRONE, "R3": BOTH, "O2": None, "O7": DRONE},
                   table={"O7": "a human walks in front", "O2": "chairs"})
    runs = resolve(root, asked)
    assert {k: runs.role(k) for k in roles} == roles
    assert len(runs.notes) == len(notes)
    for pattern in notes:
        assert any(re.search(pattern, n) for n in runs.notes), (pattern, runs.notes)


def test_no_runs_csv_means_no_person_role(tmp_path):
    runs = resolve(_folder(tmp_path, {"O2": None, "O7": DRONE}), {})
    assert runs.person == [] and runs.object == ["O2", "O7"]


@pytest.mark.parametrize("argv, match", [
    (["recordings", "check", "--data", "{tmp}/absent"], r"catchme recordings: recordings folder .*absent not found"),
    (["recordings", "perception", "--data", "{tmp}", "--presets", "bogus"],
     r"--presets: unknown preset\(s\) bogus; choose from as_written, as_flown"),
    (["recordings", "check", "--data", "{tmp}", "--approach", "A7", "--rotate", "", "--object", "",
      "--person", ""], r"approach runs not in .*: A7.*\n.*no runs left to check"),
    (["recordings", "perception", "--data", "{tmp}", "--presets", "as_written", "--object", "O5"],
     r"catchme recordings: .*O5/state_ToF\.csv, line 6: not an integer.*; fix the file or leave its run out"),
])
def test_cli_mistakes_are_one_line(tmp_path, capsys, argv, match):
    _folder(tmp_path, {"O2": None})
    bad = _write_run(tmp_path / "Object" / "O5", _corrupt(_two_frames(), 5, "12,x,5"))
    assert bad.is_dir()
    assert cli([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert "Traceback" not in err


# ---------------------------------------- the commands on a subset of the data
SUBSET = {"Approach": ["A1", "A2"], "Rotate": ["R1"], "Object": ["O3", "O16"]}


@pytest.fixture(scope="module")
def subset(tmp_path_factory):
    """A folder with some of the real runs, their files symlinked (no copies)."""
    root = tmp_path_factory.mktemp("subset")
    for group, names in SUBSET.items():
        for n in names:
            (root / group / n).mkdir(parents=True)
            for f in (ROOT / group / n).iterdir():
                (root / group / n / f.name).symlink_to(f)
    (root / "runs.csv").symlink_to(ROOT / "runs.csv")
    return root


@pytest.mark.slow
@needs_data
@pytest.mark.parametrize("command, extra, expect", [
    ("check", [], [r"== 1\. Rows", r"R1: sweep", r"Rotate pooled: \d+ false", r"O16 \(person\)"]),
    ("validate-sensor", [], [r"## Panel zones: \d+ zones in 2 runs \(A1, A2\)", r"yaw-rate steps from rest \(R1\)",
                             r"A person in front \(O16"]),
    ("perception", ["--presets", "as_written"], [r"\| R1 \| rotate \|", r"\| O16 \| person \|", r"\| \*\*all\*\* \|"]),
])
def test_commands_run_on_a_subset_without_a0(subset, capsys, command, extra, expect):
    code = cli(["recordings", command, "--data", str(subset), "--approach", "A0,A1,A2", *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err.strip().splitlines() == [f"catchme recordings {command}: approach runs not in {subset}: A0; "
                                        "going on without them"]
    for pattern in expect:
        assert re.search(pattern, out), (pattern, out[-2000:])


# ------------------------------------------------ perception, both presets
def _figures():
    return perc.figures(_roles())


@pytest.fixture(scope="module")
def figs(study_cache):
    return study_cache(_figures, modules=(perc.__name__,), data=R.data_root())


@pytest.mark.slow
@needs_data
@pytest.mark.parametrize("preset", perc.PRESETS)
def test_perception_figures_finite_and_counted(figs, preset):
    runs = _roles()
    rows = figs[preset]
    for role in ("rotate", "object", "person"):
        count, minutes, per_min = perc._pool(rows, runs.role(role))
        assert minutes > 0 and math.isfinite(per_min) and count >= 0
    for n, r in rows.items():
        assert set(r.counts) >= {"floor_object", "floor_moving", "ceiling_low", "board_merged"}
        for k, c in r.counts.items():
            assert 0 <= c <= r.bases[k], (n, k)
    assert "person_wall" in rows["O16"].counts and rows["O16"].bases["person_wall"] > 0
    assert any(r.bases["board_merged"] > 0 for r in rows.values())


# docs/recordings.md section 4, as_written column (catchme recordings perception):
# false detections Rotate 7, Object 109, person run 34 (29 in view); label
# checks over all runs: floor as object, floor as moving, obstacle as ceiling,
# board merged with floor, close person as wall.
AS_WRITTEN = {"rotate": 7, "object": 109, "person": 34, "in_view": 29,
              "floor_object": 175, "floor_moving": 4, "ceiling_low": 267, "board_merged": 27, "person_wall": 14}


@pytest.mark.slow
@needs_data
def test_as_written_perception_figures_are_pinned(figs):
    runs, rows = _roles(), figs["as_written"]
    got = {role: perc._pool(rows, runs.role(role))[0] for role in ("rotate", "object", "person")}
    got["in_view"] = rows["O16"].person_in_view
    for k in perc.CHECKS:
        got[k] = sum(r.counts.get(k, 0) for r in rows.values())
    assert got == AS_WRITTEN


@pytest.mark.slow
@needs_data
def test_perception_table_lists_both_presets(figs):
    lines = perc.tables(_roles(), figs)
    assert any("cells: as_written / as_flown" in ln for ln in lines)
    assert any(ln.startswith("| **Rotate pooled (all false)** |") and " / " in ln for ln in lines)


@pytest.mark.parametrize("command", ["check", "perception"])
def test_commands_run_on_a_synthetic_folder(tmp_path, capsys, command):
    """No real data needed: two-frame runs, every role filled, A4 lacking Vicon."""
    root = _folder(tmp_path, {"A1": BOTH, "A4": DRONE, "R3": BOTH, "O2": None, "O7": DRONE},
                   table={"O7": "a human walks in front"})
    extra = ["--presets", "as_written"] if command == "perception" else ["--approach", ""]
    assert cli(["recordings", command, "--data", str(root), *extra]) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if command == "perception":
        assert re.search(r"\| O7 \| person \| [\d.]+ \| 0 \(in view: 0\) \| 0\.00 \|", out), out
        assert "| **all** |" in out
    else:
        assert "== 1. skipped: no approach runs" in out and "O7 (person): 0 detections" in out
