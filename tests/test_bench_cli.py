"""``catchme bench {policy,mpc,sim}`` on tiny sizes: the JSON each writes
(figures and what produced them). No assertion on any timing's value."""
import json
import math

import pytest

from catchme.eval import cli

PROVENANCE = ("command", "options", "git_commit", "code_version", "versions", "machine")


@pytest.mark.slow
@pytest.mark.parametrize("argv, expect, figures", [
    (["policy", "--steps", "20", "--repeats", "2", "--variant", "avoid"],
     {"steps": 40, "repeats": 2, "variant": "avoid"}, ("median_us", "p99_us")),
    (["mpc", "--quick", "--repeats", "1"],
     {"instances": 2 * 75 + 105, "repeats": 1, "quick": True, "sim": False},
     ("step_ms_median", "step_ms_p99", "step_ms_max", "osqp_ms_median", "osqp_ms_p99", "iterations_median")),
    (["sim", "--runs", "2", "--duration", "1", "--no-profile"],
     {"runs": 2, "duration_s": 1.0, "scenario": "open-space"}, ("realtime_median", "realtime_per_cpu_median")),
    (["sim", "--runs", "1", "--duration", "1", "--subrays", "2"],
     {"runs": 1, "subrays": 2}, ("realtime_median", "share sensor (ToFDeck.measure)")),
])
def test_bench_writes_figures_and_provenance(tmp_path, capsys, argv, expect, figures):
    dest = tmp_path / "bench.json"
    assert cli.main(["bench", *argv, "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    assert doc["bench"] == argv[0]
    assert {k: doc[k] for k in expect} == expect
    assert all(isinstance(doc[k], (int, float)) and math.isfinite(doc[k]) for k in figures)
    prov = doc["produced_by"]
    assert set(PROVENANCE) <= set(prov) and prov["versions"]["numpy"] and prov["machine"]["cpus"] >= 1
    # the recorded command parses back to the same options
    again = vars(cli.build_parser().parse_args(prov["command"].split()[1:]))
    assert {k: again[k] for k in prov["options"]} == prov["options"]
    assert figures[0] in capsys.readouterr().out


@pytest.mark.slow
def test_bench_mpc_instances_are_solved():
    """The residuals of the benchmarked solves (accuracy, not speed)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        assert cli.main(["bench", "mpc", "--quick", "--repeats", "1", "--json", f"{d}/m.json"]) == 0
        doc = json.loads(Path(d, "m.json").read_text())
    assert doc["primal_residual_max"] < 1e-3 and doc["dual_residual_rel_max"] < 1e-3


def test_bench_sim_profile_shares_and_runs(tmp_path):
    dest = tmp_path / "s.json"
    # 5 s: the open space hovers 3.6 s (its take-off hold) before the policy runs
    assert cli.main(["bench", "sim", "--runs", "2", "--duration", "5", "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    shares = [v for k, v in doc.items() if k.startswith("share ")]
    assert len(shares) == 7 and all(0 <= s <= 100 for s in shares) and sum(shares) <= 100 + 1e-6
    assert [r["seed"] for r in doc["per_run"]] == [0, 1]
    assert len({r["frames"] for r in doc["per_run"]}) == 1 and doc["per_run"][0]["frames"] >= 14  # 1.4 s at 15 Hz


def test_bench_sim_flies_the_c_step(tmp_path):
    """--policy thesis-c: the heuristic's step in C, profiled under its own name."""
    dest = tmp_path / "c.json"
    assert cli.main(["bench", "sim", "--policy", "thesis-c", "--runs", "1", "--duration", "5",
                     "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    assert doc["policy"] == "thesis-c" and doc["sensor_cast"] in ("native", "numpy")
    assert "share policy (CStepPolicy.step)" in doc and doc["per_run"][0]["frames"] >= 14
    assert doc["flight_loop"] in ("native", "python") and "share flight model, compiled (flightloop.c)" in doc
    assert doc["people_loop"] in ("native", "python") and "share people, compiled (peoplestep.c)" in doc


def test_bench_sim_flies_the_mpc_c_step(tmp_path):
    dest = tmp_path / "m.json"
    assert cli.main(["bench", "sim", "--policy", "mpc-c-step", "--runs", "1", "--duration", "5",
                     "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    assert doc["policy"] == "mpc-c-step" and "share policy (CMpcStepPolicy.step)" in doc


def test_bench_sim_c_step_refuses_the_prose_reading(capsys):
    assert cli.main(["bench", "sim", "--policy", "thesis-c", "--preset", "as_written", "--runs", "1",
                     "--duration", "1", "--no-profile"]) == 2
    err = capsys.readouterr().err.strip()
    assert "thesis-c" in err and "as_written" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("argv", [["bench"], ["bench", "policy", "--steps", "0"], ["bench", "mpc", "--repeats", "-1"],
                                  ["bench", "sim", "--duration", "0"], ["bench", "nope"]])
def test_bench_bad_arguments_exit_2(argv):
    with pytest.raises(SystemExit, match="2"):
        cli.main(argv)


def test_bench_sim_unknown_scenario_is_one_line(capsys):
    assert cli.main(["bench", "sim", "--scenario", "no-such-room", "--runs", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("catchme bench: ") and "no-such-room" in err and len(err.splitlines()) == 1


def test_bench_policy_defaults_to_the_reading_sim_flies():
    """Issue 24's papercut: bench policy, sim and reproduce default to the C app as flown."""
    import argparse

    from catchme.eval.cli import bench, sim

    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers()
    bench.register(sub)
    sim.register(sub)
    assert ap.parse_args(["bench", "policy"]).preset == "as_flown"
    assert ap.parse_args(["sim"]).preset == "as_flown"
