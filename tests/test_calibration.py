"""The frozen calibration and the fitting command's pieces (eval/cli/calibrate.py)."""
import math

import pytest

from catchme.eval.sim import calibration as cal
from catchme.eval.cli.calibrate import GRID, nll, write_toml
from catchme.eval.errors import UserError
from catchme.eval.harness import PROTOCOLS
from catchme.eval.harness.simhook import scenario_for


def test_shipped_calibration_is_known_and_has_provenance():
    data = cal.load()
    assert data["values"] and set(data["values"]) <= set(cal.PARAMETERS)
    assert "command" in data["provenance"]


def test_loss_prefers_the_thesis_counts():
    thesis_like = {"r3.0": 0, "r2.0": 20, "r1.0": 20, "r0.5": 4}
    opposite = {"r3.0": 20, "r2.0": 0, "r1.0": 0, "r0.5": 20}
    assert nll("focus", thesis_like, 20) < nll("focus", opposite, 20)
    assert math.isfinite(nll("open-space", {"default": 0}, 10))


def test_write_toml_round_trip(tmp_path):
    path = tmp_path / "c.toml"
    write_toml({"chaser_reaction": 0.6, "circle_lateral_accel": 2.5}, {"command": "x", "loss": 1.5}, path)
    assert cal.values(path) == {"chaser_reaction": 0.6, "circle_lateral_accel": 2.5}
    assert cal.load(path)["provenance"]["loss"] == 1.5


def test_lateral_accel_caps_the_circle_speed():
    cells = {c.cell: c for c in PROTOCOLS["focus"].make_cells()}
    sc = scenario_for(cells["r0.5"], {"circle_lateral_accel": 2.0})
    assert sc.people[0].options["speed"] == pytest.approx(1.0)
    assert scenario_for(cells["r3.0"], {"circle_lateral_accel": 2.0}).people[0].options["speed"] == 2.0


def test_shipped_focus_cells_walk_a_tight_circle_slower():
    """The shipped cap slows the tight circles only: sqrt(0.5 m/s^2 * 0.5 m) = 0.5 m/s
    on the 0.5 m one, 0.71 m/s on the 1 m one; 2 m and 3 m keep the logs' 0.78 m/s."""
    vals = cal.values()
    cells = {c.cell: c for c in PROTOCOLS["focus"].make_cells()}
    speed = {k: scenario_for(c, vals).people[0].options["speed"] for k, c in cells.items()}
    assert speed["r0.5"] == pytest.approx(math.sqrt(vals["circle_lateral_accel"] * 0.5))
    assert speed["r0.5"] < speed["r1.0"] <= vals["circle_speed"]
    assert speed["r2.0"] == speed["r3.0"] == vals["circle_speed"]


def test_commit_distance_reaches_the_chaser():
    sc = scenario_for(PROTOCOLS["maze"].make_cells()[0], {"chaser_commit_distance": 2.0})
    assert sc.people[0].options["commit_distance"] == 2.0


def test_unknown_value_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[values]\nnope = 1.0\n[provenance]\n")
    with pytest.raises(ValueError, match="nope"):
        cal.load(path)


# --- checking a calibration file ------------------------------------------------------

@pytest.mark.parametrize("text, match", [
    ("[values]\nchaser_reaction = -0.1\n", r"values\.chaser_reaction = -0\.1 is outside \[0, 5\]"),
    ("[values]\nchaser_reaction = 6.0\n", r"values\.chaser_reaction = 6\.0 is outside \[0, 5\]"),
    ("[values]\nchaser_accel = 0.0\n", r"values\.chaser_accel = 0\.0 is outside \(0, 50\]"),
    ("[values]\ncircle_reversal_interval = inf\n", r"values\.circle_reversal_interval = inf is not a finite"),
    ("[values]\ncircle_lateral_accel = nan\n", r"values\.circle_lateral_accel = nan is not a finite"),
    ("[values]\nchaser_commit_distance = \"far\"\n", r"values\.chaser_commit_distance = 'far' is not a finite"),
    ("[values]\nchaser_commit_distance = true\n", r"values\.chaser_commit_distance = True is not a finite"),
    ("[values]\nnope = 1.0\n", r"unknown calibration value values\.nope"),
    ("[provenance]\ncommand = \"x\"\n", r"no \[values\] table"),
    ("[values]\n[extra]\n", r"unknown key 'extra'"),
    ("values = 1.0\n", r"values must be a table"),
    ("[values\n", r"not valid TOML"),
])
def test_bad_calibration_file_is_a_one_line_error(tmp_path, text, match):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(cal.CalibrationError, match=match) as e:
        cal.load(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, UserError)


@pytest.mark.parametrize("key", sorted(cal.PARAMETERS))
def test_every_parameter_has_bounds_containing_the_fit_grid(key):
    lo, hi = cal.BOUNDS[key]
    for part in GRID.values():
        for v in part.get(key, ()):
            cal.check({"values": {key: v}})
    assert lo < hi


def test_missing_file_and_folder_are_errors(tmp_path):
    with pytest.raises(cal.CalibrationError, match="no such calibration file"):
        cal.load(tmp_path / "nope.toml")
    with pytest.raises(cal.CalibrationError, match="cannot read it"):
        cal.load(tmp_path)


def test_an_edited_file_is_read_again(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[values]\nchaser_reaction = 0.5\n")
    assert cal.values(path) == {"chaser_reaction": 0.5}
    path.write_text("[values]\nchaser_reaction = 1.25\n")
    assert cal.values(path) == {"chaser_reaction": 1.25}


def test_write_toml_refuses_bad_values(tmp_path):
    with pytest.raises(cal.CalibrationError, match="chaser_reaction"):
        write_toml({"chaser_reaction": -1.0}, {}, tmp_path / "c.toml")
    assert not (tmp_path / "c.toml").exists()


# --- `catchme calibrate --write FILE` ----------------------------------------------------

def _fake_fit(runs, workers):
    """A fit result of the real shape, without flying (the grid search takes minutes)."""
    from catchme.eval.cli.calibrate import thesis_counts
    out = {}
    for pid, grid in GRID.items():
        cells = thesis_counts()[pid]
        row = {"values": {k: v[0] for k, v in grid.items()}, "successes": {c: 1 for c in cells},
               "runs": runs, "loss": 1.0, "time_ratio": 0.5}
        out[pid] = {"grid": [row], "best": row}
    return out


def _fake_confirm(best, runs, first, workers):
    return {pid: {"successes": dict(b["successes"]), "runs": runs, "loss": 2.0, "time_ratio": 0.5}
            for pid, b in best.items()}


@pytest.mark.parametrize("write", [None, "fitted/my-calibration.toml"])
def test_calibrate_writes_only_where_told(tmp_path, monkeypatch, write):
    import catchme.eval.cli.calibrate as cc
    from catchme.eval.cli import main

    monkeypatch.setattr(cc, "fit", _fake_fit)
    monkeypatch.setattr(cc, "confirm", _fake_confirm)
    monkeypatch.chdir(tmp_path)
    packaged = cal.PATH.read_bytes()
    argv = ["calibrate", "--runs", "2", "--confirm", "3", "--out", "fit"]
    assert main(argv + (["--write", write] if write else [])) == 0
    assert cal.PATH.read_bytes() == packaged
    assert (tmp_path / "fit" / "fit.json").exists()
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*.toml"))
    assert written == ([write] if write else [])
    if write:
        expected = {k: v[0] for grid in GRID.values() for k, v in grid.items()}
        assert cal.values(tmp_path / write) == expected
        assert cal.load(tmp_path / write)["provenance"]["grid_runs_per_cell"] == 2
