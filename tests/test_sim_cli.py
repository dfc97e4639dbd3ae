"""``catchme sim``: writes the log, the summary, the plot and the animation."""
import json

import numpy as np
import pytest

from catchme.eval.cli import main


@pytest.mark.slow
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


CUSTOM = {"chaser_reaction": 0.8, "chaser_commit_distance": 0.5}


@pytest.mark.parametrize("which", ["packaged", "none", "custom"])
def test_sim_applies_and_records_the_calibration(tmp_path, which):
    from dataclasses import replace

    from catchme.eval.sim import calibration as cal
    from catchme.eval.sim import load, run_episode
    from catchme.policy import HeuristicPolicy, HeuristicSettings

    custom = tmp_path / "my-calibration.toml"
    custom.write_text("[values]\n" + "".join(f"{k} = {v}\n" for k, v in CUSTOM.items()))
    flag = {"packaged": [], "none": ["--no-calibration"], "custom": ["--calibration", str(custom)]}[which]
    out = tmp_path / "run"
    assert main(["sim", "--scenario", "cage", "--seed", "5", "--duration", "4", "--no-gif",
                 "--out", str(out)] + flag) == 0
    s = json.loads((out / "summary.json").read_text())["produced_by"]
    vals, path = {"packaged": (cal.values(), str(cal.PATH)), "none": ({}, None),
                  "custom": (CUSTOM, str(custom.resolve()))}[which]
    assert s["calibration"] == vals and s["calibration_file"] == path
    sc = cal.apply(load("cage"), vals)
    ref = run_episode(replace(sc, duration=4.0), HeuristicPolicy(HeuristicSettings.as_flown(), sc.variant), 5)
    z = np.load(out / "trajectory.npz")
    assert np.array_equal(z["people"], ref.people) and np.array_equal(z["pose"], ref.pose)


def test_a_custom_calibration_changes_the_flight(tmp_path):
    """The custom values above do reach the person: the chaser moves differently."""
    custom = tmp_path / "c.toml"
    custom.write_text("[values]\n" + "".join(f"{k} = {v}\n" for k, v in CUSTOM.items()))
    runs = {}
    for name, flag in (("packaged", []), ("custom", ["--calibration", str(custom)])):
        assert main(["sim", "--scenario", "cage", "--seed", "5", "--duration", "4", "--no-gif",
                     "--out", str(tmp_path / name)] + flag) == 0
        runs[name] = np.load(tmp_path / name / "trajectory.npz")["people"]
    assert not np.array_equal(runs["packaged"], runs["custom"])


def test_default_scenario_written_out_is_the_simulators():
    from catchme.eval.sim.scenario import DEFAULT_SCENARIO
    from catchme.eval.cli.sim import DEFAULT_SCENARIO as CLI_DEFAULT
    assert CLI_DEFAULT == DEFAULT_SCENARIO


@pytest.mark.parametrize("preset", ["as_flown", "as_written"])
def test_sim_flies_the_preset_it_names(tmp_path, preset):
    from dataclasses import replace

    from catchme.eval.sim import calibration as cal
    from catchme.eval.sim import load, run_episode
    from catchme.policy import HeuristicPolicy, HeuristicSettings

    out = tmp_path / preset
    assert main(["sim", "--scenario", "avoid-stop", "--seed", "3", "--duration", "5", "--no-gif",
                 "--preset", preset, "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["produced_by"]["preset"] == preset
    sc = replace(cal.apply(load("avoid-stop"), cal.values()), duration=5.0)
    ref = run_episode(sc, HeuristicPolicy(getattr(HeuristicSettings, preset)(), sc.variant), 3)
    assert np.array_equal(np.load(out / "trajectory.npz")["pose"], ref.pose)
