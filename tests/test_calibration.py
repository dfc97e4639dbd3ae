"""The frozen calibration and the fitting command's pieces (eval/calibrate_cli.py)."""
import math

import pytest

from eval import calibration as cal
from eval.calibrate_cli import nll, write_toml
from eval.harness import PROTOCOLS
from eval.harness.simhook import scenario_for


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


def test_commit_distance_reaches_the_chaser():
    sc = scenario_for(PROTOCOLS["maze"].make_cells()[0], {"chaser_commit_distance": 2.0})
    assert sc.people[0].options["commit_distance"] == 2.0


def test_unknown_value_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[values]\nnope = 1.0\n[provenance]\n")
    with pytest.raises(ValueError, match="nope"):
        cal.load(path)
