"""``catchme sim``: writes the log, the summary, the plot and the animation."""
import json

import numpy as np
import pytest

from eval.cli import main


@pytest.mark.parametrize("policy, gif", [("heuristic", False), ("hover", True)])
def test_sim_writes_outputs(tmp_path, policy, gif):
    out = tmp_path / "run"
    argv = ["sim", "--scenario", "cage", "--policy", policy, "--seed", "3",
            "--duration", "1.5", "--out", str(out)] + ([] if gif else ["--no-gif"])
    assert main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["seed"] == 3 and s["produced_by"]["policy"] == policy
    assert s["produced_by"]["scenario_file"].endswith("cage.toml")
    z = np.load(out / "trajectory.npz")
    assert z["frames"].shape[1:] == (4, 8, 8) and len(z["t"]) == len(z["pose"])
    if policy == "heuristic":
        assert z["diag_smoothed"].shape[1] == 32
    assert (out / "topdown.png").stat().st_size > 1000
    assert (out / "episode.gif").exists() == gif


def test_sim_bad_scenario_exit_code(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('duration = "long"\n[room]\nrectangle = [0, 0, 3, 3]\n[drone]\nstart = [1, 1]\n')
    assert main(["sim", "--scenario", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert 'duration: expected a number, got "long"' in capsys.readouterr().err


@pytest.mark.parametrize("flag", [[], ["--no-calibration"]])
def test_sim_applies_the_harness_calibration(tmp_path, flag):
    from eval import calibration as cal
    from eval.sim import load, run_episode
    from policy import HeuristicPolicy

    out = tmp_path / "run"
    assert main(["sim", "--scenario", "cage", "--seed", "5", "--duration", "4", "--no-gif",
                 "--out", str(out)] + flag) == 0
    s = json.loads((out / "summary.json").read_text())
    vals = {} if flag else cal.values()
    assert s["produced_by"]["calibration"] == vals
    sc = cal.apply(load("cage"), vals)
    from dataclasses import replace
    ref = run_episode(replace(sc, duration=4.0), HeuristicPolicy(variant=sc.variant), 5)
    assert s["outcome"] == ref.outcome and s["flight_time"] == pytest.approx(ref.flight_time)
