"""Issue 10: rows that cannot go stale, verdicts that can fail, user errors in
one line, and a plug-in policy, person behaviour and scenario end to end."""
import json
import shutil
import sys
import textwrap
from pathlib import Path

import pytest

from catchme.eval.sim import calibration
from catchme.eval import cli
from catchme.eval.harness import SweepSettings, run_sweep, simhook
from catchme.eval.harness.policies import POLICIES, PolicyEntry, register_policy
from catchme.eval.harness.protocols import scenario_protocol
from catchme.eval.harness.store import MixedTrees, ResultStore, check_trees, open_results

# A 2 s scene: a walker (a plug-in behaviour) walks at the hovering drone.
SCENARIO = textwrap.dedent("""
    name = "corridor-walk"
    description = "a person walks down a corridor at the drone"
    duration = 2.0
    variant = "avoid"
    [room]
    rectangle = [0.0, 0.0, 6.0, 3.0]
    [drone]
    start = [4.0, 1.5]
    [[people]]
    behaviour = "plugin_behaviours:Walker"
    start = [1.5, 1.5]
    speed = 1.5
""")
QUIET = dict(progress=False, chunk_size=2)


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "corridor.toml"
    path.write_text(SCENARIO)
    return path


def _cells(path, policy=None, ref=""):
    return scenario_protocol(path).make_cells(policy, policy_ref=ref)


def _sweep(cells, out, runs=2, **kw):
    return run_sweep(cells, "sim", out, SweepSettings(runs=runs, **QUIET, **kw), executor="serial")


# ------------------------------------------------------------ 1. no stale rows


def test_unchanged_inputs_reuse_every_row(scenario, tmp_path):
    first = _sweep(_cells(scenario), tmp_path / "r")
    again = _sweep(_cells(scenario), tmp_path / "r")
    assert (first.computed, again.computed, again.reused, again.stale) == (2, 0, 2, 0)


def test_changed_policy_setting_redoes_the_rows(scenario, tmp_path, monkeypatch):
    from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant

    speed = {"v": 1.0}
    register_policy("tuned", PolicyEntry(
        lambda cell: HeuristicPolicy(HeuristicSettings(velocity={"escape_speed": speed["v"]}), Variant.AVOID_ONLY)),
        replace=True)
    try:
        cells = _cells(scenario, "tuned")
        _sweep(cells, tmp_path / "r")
        speed["v"] = 0.05
        res = _sweep(cells, tmp_path / "r")
        assert (res.computed, res.reused, res.stale) == (2, 0, 2)
        assert len(list((tmp_path / "r" / "superseded").glob("*.parquet"))) == 1  # kept, not deleted
    finally:
        POLICIES._objs.pop("tuned", None)


def test_changed_policy_source_redoes_the_rows(scenario, tmp_path, monkeypatch):
    mod = tmp_path / "mine"
    mod.mkdir()
    (mod / "__init__.py").write_text(Path(__file__).with_name("plugin_policies.py").read_text())
    monkeypatch.syspath_prepend(str(tmp_path))
    cells = _cells(scenario, "mine", "mine:Hover")
    _sweep(cells, tmp_path / "r")
    (mod / "__init__.py").write_text((mod / "__init__.py").read_text() + "\n# a change\n")
    assert _sweep(cells, tmp_path / "r").computed == 2


def test_changed_calibration_redoes_the_rows(scenario, tmp_path, monkeypatch):
    _sweep(_cells(scenario), tmp_path / "r")
    vals = {**calibration.values(), "chaser_reaction": 0.123}
    monkeypatch.setattr(calibration, "values", lambda path=calibration.PATH: dict(vals))
    assert _sweep(_cells(scenario), tmp_path / "r").stale == 2


def test_changed_scenario_file_redoes_the_rows(scenario, tmp_path):
    _sweep(_cells(scenario), tmp_path / "r")
    scenario.write_text(SCENARIO.replace("speed = 1.5", "speed = 1.2"))
    assert _sweep(_cells(scenario), tmp_path / "r").computed == 2


FLAKY = {"fail": True}


def flaky(cell, seed):
    if FLAKY["fail"]:
        raise RuntimeError("transient")
    return {"outcome": "success", "success": True}


@pytest.mark.parametrize("keep, computed", [(False, 4), (True, 0)])
def test_errors_are_retried_unless_kept(tmp_path, keep, computed):
    from catchme.eval.harness import all_cells

    FLAKY["fail"] = True
    cells = all_cells(["detection", "maze"])
    run_sweep(cells, flaky, tmp_path, SweepSettings(runs=2, **QUIET), executor="serial")
    FLAKY["fail"] = False
    res = run_sweep(cells, flaky, tmp_path, SweepSettings(runs=2, retry_errors=not keep, **QUIET), executor="serial")
    assert res.computed == computed and res.retried == (0 if keep else 4)
    assert {r["outcome"] for r in res.table.to_pylist()} == ({"error"} if keep else {"success"})


def test_rows_from_two_trees_are_an_error(scenario, tmp_path, capsys):
    from catchme.eval.harness.episode import RunSpec, run_one

    _sweep(_cells(scenario), tmp_path / "r")
    store = ResultStore(tmp_path / "r", {})
    row = open_results(tmp_path / "r").to_pylist()[0]
    cell = _cells(scenario)[0]
    spec = RunSpec(cell, 7, 1, row["settings_hash"], "other", tree="0123456789abcdef")
    store.write_chunk([run_one(lambda c, s: {"outcome": "success", "success": True}, spec)])
    with pytest.raises(MixedTrees, match="two source trees"):
        check_trees(open_results(tmp_path / "r"))
    assert cli.main(["report", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "two source trees" in err[0]


@pytest.fixture
def frozen():
    """Make folders read-only even for root (chattr +i); undone afterwards."""
    import os
    import subprocess

    done = []

    def freeze(path):
        for p in sorted(path.rglob("*"), reverse=True) + [path]:
            if os.geteuid() == 0:
                if subprocess.run(["chattr", "+i", str(p)], capture_output=True).returncode:
                    pytest.skip("running as root and chattr +i is unavailable: no folder is read-only")
                done.append(p)
            else:
                p.chmod(0o555 if p.is_dir() else 0o444)
    yield freeze
    for p in reversed(done):
        subprocess.run(["chattr", "-i", str(p)], check=True)


@pytest.mark.slow
def test_report_reads_a_read_only_folder(tmp_path, frozen, capsys):
    out = tmp_path / "o"
    assert cli.main(["reproduce", "--episode", "toy", "--protocol", "focus", "--runs", "3", "--out", str(out),
                     "--json"]) == 0
    before = {p: p.stat().st_mtime_ns for p in (out / "results").rglob("*")}
    frozen(out)
    capsys.readouterr()
    assert cli.main(["report", str(out)]) == 2  # nowhere to write the report: one line, say --out
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]
    assert cli.main(["report", str(out), "--out", str(tmp_path / "again")]) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "results").rglob("*")} == before
    assert (tmp_path / "again" / "report.md").read_text() == (out / "report.md").read_text()


# ------------------------------------------------------ 2. verdicts that fail


@pytest.mark.slow
def test_all_error_sweep_is_not_measured_and_fails(tmp_path, capsys):
    rc = cli.main(["reproduce", "--episode", "plugin_policies:always_raises", "--protocol", "detection,focus",
                   "--runs", "2", "--out", str(tmp_path), "--json"])
    assert rc == 1
    out = json.loads(capsys.readouterr().out)
    assert {s["verdict"] for s in out["protocols"]} == {"not measured"}
    assert all(s["consistent"] is None and s["errors"] == s["runs"] for s in out["protocols"])
    md = (tmp_path / "report.md").read_text()
    assert "not measured" in md and "| consistent" not in md


@pytest.mark.parametrize("argv, message", [
    (["--policy", "thesis", "--policy", "mcp"], "unknown policy 'mcp'"),
    (["--policy", "x=nosuchmodule:P"], "no module named 'nosuchmodule'"),
    (["--policy", "avoid=plugin_policies:Hover"], "is taken"),
    (["--runs", "0"], "--runs"),
    (["--runs", "-3"], "--runs"),
    (["--master-seed", "-1"], "--master-seed"),
    (["--workers", "-2"], "--workers"),
    (["--protocol", "mazee"], "unknown protocol"),
    (["--scenario", "nope.toml"], "nope.toml"),
    (["--episode", "nosuch:fn"], "--episode"),
])
def test_user_errors_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "o"
    with pytest.raises(SystemExit) if argv[0] in ("--runs", "--master-seed", "--workers") else _nothing() as e:
        rc = cli.main(["reproduce", "--quick", "--out", str(out), *argv])
    rc = e.value.code if hasattr(e, "value") else rc
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err
    assert not out.exists()  # checked before the first run


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@pytest.mark.parametrize("kind", ["file", "busy"])
def test_bad_out_folder_is_one_line(tmp_path, capsys, kind):
    import os

    out = tmp_path / "o"
    if kind == "file":
        out.write_text("x")
    else:
        (out / "results").mkdir(parents=True)
        (out / "results" / ".lock").write_text(str(os.getppid()))
    argv = ["reproduce", "--episode", "toy", "--protocol", "focus", "--runs", "2", "--out", str(out)]
    if kind == "file":
        with pytest.raises(SystemExit) as e:
            cli.main(argv)
        rc = e.value.code
    else:
        rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and ("file" in err if kind == "file" else "in use" in err)


@pytest.mark.slow
def test_other_master_seed_is_one_line(tmp_path, capsys):
    base = ["reproduce", "--episode", "toy", "--protocol", "focus", "--runs", "2", "--out", str(tmp_path)]
    assert cli.main(base) == 0
    assert cli.main(base + ["--master-seed", "5"]) == 2
    assert "master_seed" in capsys.readouterr().err


# ------------------------------------------------- 5. open to extension


@pytest.mark.slow
def test_plugin_policy_behaviour_and_scenario_through_the_cli(scenario, tmp_path, capsys):
    rc = cli.main(["reproduce", "--scenario", str(scenario), "--policy", "thesis",
                   "--policy", "still=plugin_policies:Hover", "--runs", "3", "--workers", "1",
                   "--out", str(tmp_path / "o"), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    by_policy = {s["policy"]: s for s in out["protocols"]}
    assert set(by_policy) == {"avoid", "still"} and by_policy["still"]["verdict"] == "no thesis reference"
    rows = open_results(tmp_path / "o" / "results").to_pylist()
    still = [r for r in rows if r["policy"] == "still"]
    assert len(still) == 3 and all(r["outcome"] == "caught" for r in still)  # a hovering drone is walked into
    trees = check_trees(open_results(tmp_path / "o" / "results"))
    assert trees[("corridor-walk", "still")]["tree"] != trees[("corridor-walk", "avoid")]["tree"]
    [cmp_] = out["comparisons"]
    assert (cmp_["a"], cmp_["b"], cmp_["pairs"]) == ("avoid", "still", 3)


def test_plugin_policy_through_the_python_api(scenario, tmp_path):
    sys.modules.pop("plugin_policies", None)
    proto = scenario_protocol(scenario)
    cells = proto.make_cells() + proto.make_cells("still", policy_ref="plugin_policies:Hover")
    res = _sweep(cells, tmp_path / "api", runs=2)
    assert res.table.num_rows == 4 and set(res.table["policy"].to_pylist()) == {"avoid", "still"}


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path):
    import os
    import signal
    import subprocess
    import time

    out = tmp_path / "o"
    here = Path(__file__).parent
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(here.parent), str(here)])}
    argv = [sys.executable, "-m", "catchme.eval.cli", "reproduce", "--episode", "plugin_policies:slow_episode",
            "--protocol", "focus,maze", "--runs", "30", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # Ctrl-C at its default in the child: a suite started in the background
                            # hands its children SIGINT ignored (test_cli_errors.sigint_default)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline and len(list(out.glob("results/chunks/*.parquet"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C reaches the whole foreground group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    assert "run the same command again to resume" in err.strip().splitlines()[-1]
    done = ResultStore(out / "results", {}).read().num_rows  # what the interrupted sweep saved
    again = subprocess.run(argv + ["--json"], env=env, capture_output=True, text=True, timeout=120)
    res = json.loads(again.stdout)
    assert again.returncode == 0 and 0 < done < 150 and (res["reused"], res["runs"]) == (done, 150)


@pytest.mark.slow
def test_extra_cells_are_not_pooled_into_the_thesis_figure(tmp_path, capsys):
    assert cli.main(["reproduce", "--episode", "toy", "--protocol", "cage", "--extended", "--runs", "6",
                     "--out", str(tmp_path), "--json"]) == 0
    [cage] = json.loads(capsys.readouterr().out)["protocols"]
    assert len(cage["times"]) == 6 and [c["cell"] for c in cage["extra_cells"]] == ["v3.0", "chase-scale"]
    assert all(c["n"] == 6 and c["verdict"] == "no thesis reference" for c in cage["extra_cells"])


def test_read_only_out_is_one_line(tmp_path, frozen, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    frozen(ro)
    with pytest.raises(SystemExit) as e:
        cli.main(["reproduce", "--episode", "toy", "--protocol", "focus", "--runs", "2", "--out", str(ro / "o")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "not writable" in err and "Traceback" not in err
