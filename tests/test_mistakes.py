"""Issue 24: every path a researcher takes gives a clear, correct answer.

One table-driven test per bullet of the issue's Why list, so none of them
comes back: ``compare`` on an own room, broken plug-in policies, scenario
geometry, impossible sizes and bad output paths and store repairs, what the
quick start's verdicts mean, dropped recordings, and the papercuts. The
fixtures (scenario texts, broken plug-ins) are tests/mistakes.py's and
tests/plugin_broken.py's, which ``scripts/mistakes`` also runs as commands.
"""
import json
import math
import re

import numpy as np
import pytest

import mistakes
from catchme.eval import cli
from catchme.eval.errors import EXIT_USAGE
from catchme.eval.harness.protocols import PROTOCOLS, Cell
from catchme.eval.sim.scenario import SCENARIO_DIR, ScenarioError, load
from catchme.policy import Command


def call(argv, capsys):
    """``catchme ARGV`` in-process: (exit code, stdout, stderr); argparse's exits count."""
    capsys.readouterr()
    try:
        code = cli.main([str(a) for a in argv])
    except SystemExit as e:
        code = e.code
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def one_line(err: str) -> str:
    """The single line of a user mistake's stderr (none of a traceback's)."""
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """mistakes.SCENARIOS written out (1 s flights, to keep the runs short)."""
    w = tmp_path_factory.mktemp("mistakes")
    for name, text in mistakes.SCENARIOS.items():
        (w / name).write_text(text.replace("duration = 3.0", "duration = 1.0"))
    (w / "track.csv").write_text(mistakes.TRACK)
    return w


@pytest.fixture(scope="module")
def own(work):
    """The README's own-room workflow: the thesis's heuristic and a user's class on one room."""
    out = work / "own"
    code = cli.main(["reproduce", "--scenario", str(work / "myroom.toml"), "--policy", "thesis",
                     "--policy", "mine=plugin_policies:Hover", "--runs", "2", "--workers", "1", "--json",
                     "--out", str(out)])
    assert code == 0
    return out


# ------------------------------------------------ 1. compare on an own room
@pytest.mark.parametrize("args, code, says", [
    ([], 0, ["| myroom |", "| heuristic | mine |"]),
    (["--a", "thesis", "--b", "mine"], 0, ["| myroom |"]),
    (["--a", "avoid", "--b", "mine"], 0, ["| myroom |"]),  # the row name of `thesis` works too
    (["--a", "mine", "--b", "thesis"], 0, ["| myroom |"]),
    (["--a", "thesis", "--b", "mine", "--per-cell", "myroom"], 0, ["| myroom default |"]),
    (["--a", "thesis", "--b", "nope"], 2, ["no runs of policy 'nope'", "thesis (avoid), mine"]),
    (["--a", "thesis", "--b", "avoid"], 2, ["are the same runs"]),
    (["--a", "thesis", "--b", "mine", "--per-cell", "maze"], 2, ["not a protocol of", "give one of myroom"]),
])
def test_compare_works_on_an_own_room_with_the_typed_labels(own, capsys, args, code, says):
    got, out, err = call(["compare", own, *args], capsys)
    assert got == code
    text = out if code == 0 else one_line(err)
    assert all(s in text for s in says), text
    if code == 0:
        assert "[+0.000, +0.000]" not in out  # two hovering policies that both survive: no interval to print


def test_the_report_labels_rows_as_typed(own):
    """``--policy thesis`` rows are named by the variant the thesis flew (avoid); the report says both."""
    md = (own / "report.md").read_text()
    summary = json.loads((own / "summary.json").read_text())
    assert "| myroom | avoid (thesis) | 2 |" in md and "| myroom | mine | 2 |" in md
    assert "## myroom (avoid, from --policy thesis)" in md
    assert re.search(r"^\| myroom \| avoid \(thesis\) \| mine \| 2 \|", md, re.M)  # the paired comparison
    assert {s["policy"]: s["label"] for s in summary["protocols"]} == {"avoid": "thesis", "mine": "mine"}
    [c] = summary["comparisons"]
    assert (c["a"], c["label_a"], c["b"], c["label_b"]) == ("avoid", "thesis", "mine", "mine")


# ------------------------------------------------ 2. plug-in policies
@pytest.mark.parametrize("cls, says", [
    ("NoStep", "has no step(frames, yaw, t) method"),
    ("NeedsArg", "builds a policy with no arguments"),
    ("FailsToBuild", "building it raised RuntimeError: no licence for the controller"),
    ("RaisesAtOnce", "step raised ZeroDivisionError: my bug"),
    ("InfCommand", "non-finite command (yaw_rate = inf)"),
    ("TupleCommand", "step returned a tuple"),
    ("TextCommand", "vx is 'fast', not a number"),
    ("NOT_A_CLASS", "is not a class"),
    ("Missing", "has no attribute 'Missing'"),
])
def test_a_broken_plugin_is_refused_before_the_sweep(work, tmp_path, capsys, cls, says):
    out = tmp_path / "o"
    code, _, err = call(["reproduce", "--scenario", work / "myroom.toml", "--policy", f"x=plugin_broken:{cls}",
                         "--runs", "1", "--workers", "1", "--out", out], capsys)
    assert code == EXIT_USAGE and says in one_line(err)
    assert not out.exists()  # refused before anything was run or written


@pytest.mark.parametrize("command, reason", [
    (Command(0.0, 0.0, 0.0), None),
    (None, None),  # no setpoint this frame
    (Command(np.float32(0.5), 0, -1), None),
    (Command(math.nan, 0.0, 0.0), "non-finite command (vx = nan)"),
    (Command(0.0, -math.inf, 0.0), "non-finite command (vy = -inf)"),
    ((0.0, 0.0, 0.0), "returned a tuple"),
    (np.zeros(3), "returned a ndarray"),
    (Command(True, 0.0, 0.0), "vx is True, not a number"),
])
def test_every_command_is_checked(command, reason):
    from catchme.eval.harness.policy_check import BadCommand, check_command

    if reason is None:
        check_command(command)
    else:
        with pytest.raises(BadCommand, match=re.escape(reason)):
            check_command(command)


def test_run_errors_reach_the_console_the_report_and_the_summary(work, tmp_path, capsys):
    """A policy that raises mid-run and one that returns NaN mid-run: each run
    an error with its reason, never a silent motor stop, said in all three places."""
    out = tmp_path / "o"
    code, _, err = call(["reproduce", "--scenario", work / "myroom.toml",
                         "--policy", "a=plugin_broken:RaisesMidRun", "--policy", "b=plugin_broken:NanCommand",
                         "--runs", "2", "--workers", "1", "--out", out], capsys)
    assert code == 1 and "Traceback" not in err
    why = {"a": "ZeroDivisionError: my bug after 0.5 s", "b": "non-finite command (vx = nan)"}
    for label, text in why.items():
        assert re.search(rf"catchme: myroom \({label}\): 2 of 2 runs errored", err)
        assert "2 x " in err and text in err
    md = (out / "report.md").read_text()
    summary = {s["policy"]: s for s in json.loads((out / "summary.json").read_text())["protocols"]}
    for label, text in why.items():
        assert text in md
        [group] = summary[label]["error_messages"]
        assert text in group["message"] and group["runs"] == 2 and group["cells"] == ["default"]
        assert summary[label]["verdict"] == "not measured"


# ------------------------------------------------ 3. scenario geometry
@pytest.mark.parametrize("name, says", [
    ("drone-in-box.toml", "drone.start: [2.5, 2] is inside room.boxes[0]"),
    ("drone-on-wall.toml", "drone.start: [0.03, 2] is 0.03 m from room.rectangle, closer than its radius 0.07 m"),
    ("drone-outside-l.toml", "drone.start: [4, 3.5] is outside the room"),
    ("person-on-drone.toml", "people[0].start: [2.6, 2] is 0.10 m from the drone's start, inside the capture"),
    ("person-outside.toml", "people[0].start: [7, 2] is outside the room"),
    ("person-in-box.toml", "people[0].start: [1, 1] is inside room.boxes[0]"),
    ("replay-outside.toml", "people[0].track: its path leaves the room at [8, 0.5] (point 3 of 3)"),
    ("circle-outside.toml", "people[0].circle_radius: [5.5, 2] is outside the room"),
])
def test_scenario_geometry_is_checked_at_load(work, capsys, name, says):
    with pytest.raises(ScenarioError) as e:
        load(work / name)
    assert says in str(e.value) and len(str(e.value).splitlines()) == 1
    code, _, err = call(["reproduce", "--scenario", work / name, "--runs", "1", "--out", work / "never"], capsys)
    assert code == EXIT_USAGE and says in one_line(err) and not (work / "never").exists()


def test_people_may_not_overlap_each_other(work):
    two = mistakes.room(people=mistakes.CHASER.format(start="[0.5, 0.5]") + mistakes.CHASER.format(start="[0.7, 0.5]"))
    (work / "two.toml").write_text(two)
    with pytest.raises(ScenarioError, match=re.escape("people[1].start: [0.7, 0.5] overlaps people[0]")):
        load(work / "two.toml")


def test_an_empty_room_is_refused_where_the_protocol_needs_people(work, capsys):
    load(work / "no-people.toml")  # a room on its own is a scenario (catchme sim flies it) ...
    code, _, err = call(["reproduce", "--scenario", work / "no-people.toml", "--runs", "1"], capsys)
    assert code == EXIT_USAGE and "the room has no people" in one_line(err)  # ... but not a protocol


@pytest.mark.parametrize("path", sorted(SCENARIO_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_still_loads(path):
    assert load(path).name == path.stem


# ------------------------------------------------ 4. bounds, output paths, store repairs
@pytest.mark.parametrize("argv, says", [
    (["reproduce", "--runs", "1000000000"], "--runs: 1000000000 is above the limit 100000"),
    (["reproduce", "--protocol", "all", "--runs", "100000", "--episode", "toy"], "above the limit of 1000000"),
    (["reproduce", "--workers", "100000"], "--workers: 100000 is above the limit 1024"),
    (["sim", "--duration", "1e9"], "--duration: 1e9 is above the limit 3600"),
    (["demo", "--duration", "1e9"], "--duration: 1e9 is above the limit 3600"),
    (["bench", "sim", "--duration", "1e5"], "--duration: 1e5 is above the limit 3600"),
    (["calibrate", "--runs", "1000000"], "--runs: 1000000 is above the limit 10000"),
    (["codegen", "--out", "/proc/catchme-c"], "--out: /proc is not writable"),
    (["reproduce", "--episode", "toy", "--out", "/proc/catchme-r"], "--out: /proc is not writable"),
    (["report", "{w}", "--out", "/proc/catchme-report"], "--out: /proc is not writable"),
    (["compare", "{w}", "--json", "/proc/catchme.json"], "--json: /proc is not writable"),
    (["flights", "atlas", "--out", "/proc/catchme-atlas"], "--out /proc is not writable"),
    (["codegen", "bench", "--json", "/proc/catchme.json"], "--json /proc is not writable"),
    (["codegen", "bench", "--step", "--json", "{w}"], "is a folder; give a file path"),
])
def test_impossible_sizes_and_unwritable_outputs_are_one_line(tmp_path, capsys, argv, says):
    code, out, err = call([a.replace("{w}", str(tmp_path)) for a in argv], capsys)
    assert code == EXIT_USAGE and says in one_line(err) and out == ""


@pytest.mark.parametrize("command", ["report", "compare"])
def test_a_results_folder_without_runs_is_said(tmp_path, capsys, command):
    """A manifest and no chunks/ (a first sweep killed before its first chunk)."""
    from catchme.eval.harness.store import FORMAT

    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "manifest.json").write_text(json.dumps({"format": FORMAT, "chunks": {}}))
    code, _, err = call([command, tmp_path], capsys)
    assert code == EXIT_USAGE and "holds no runs" in one_line(err)


TOY = ["reproduce", "--episode", "toy", "--protocol", "detection", "--runs", "3", "--workers", "1", "--json"]


def _damage(d, kind):
    """Damage a finished toy sweep in ``d`` the way a crash or a disk would; returns the file concerned."""
    chunks = d / "results" / "chunks"
    if kind == "corrupt":  # the right size, the wrong bytes
        chunk = sorted(chunks.glob("*.parquet"))[0]
        chunk.write_bytes(chunk.read_bytes()[:-20] + b"\0" * 20)
        return chunk
    if kind == "lock":  # left by a sweep that was killed (pid 2**22 + 1 is above Linux's pid_max)
        (d / "results" / ".lock").write_text(str(2 ** 22 + 1))
        return d / "results" / ".lock"
    tmp = chunks / ".part-x.parquet.1.tmp"  # an interrupted write
    tmp.write_bytes(b"half")
    return tmp


@pytest.mark.parametrize("kind, command, code, says", [
    ("corrupt", "report", 2, ["SHA-256 differs", "nothing was changed",
                              "To repair it, run catchme reproduce --episode toy"]),
    ("corrupt", "compare", 2, ["SHA-256 differs", "To repair it, run catchme reproduce"]),
    ("corrupt", "rerun", 0, ["SHA-256 differs", "moved to", "quarantine/, its 3 run(s) are redone by this sweep"]),
    ("lock", "rerun", 0, ["took over the lock of sweep process 4194305, which is no longer running"]),
    ("tmp", "rerun", 0, [".part-x.parquet.1.tmp: the remains of an interrupted write, removed"]),
])
def test_store_repairs_say_what_they_did_and_what_to_run(tmp_path, capsys, kind, command, code, says):
    d = tmp_path / "d"
    argv = TOY + ["--out", str(d)]
    assert cli.main(argv) == 0
    damaged = _damage(d, kind)
    got, _, err = call(argv if command == "rerun" else [command, d], capsys)
    line = one_line(err)
    assert got == code and all(s in line for s in says), line
    assert "UserWarning" not in err and line.startswith(f"catchme {'reproduce' if command == 'rerun' else command}: ")
    if kind == "corrupt":
        assert (d / "results" / "quarantine" / damaged.name).exists() == (command == "rerun")
    else:
        assert not damaged.exists()


# ------------------------------------------------ 5. what the quick start's verdicts mean
def test_the_quick_report_says_its_power_and_its_cell_sizes(tmp_path, capsys):
    code, out, _ = call(["reproduce", "--episode", "toy", "--quick", "--protocol", "detection,avoid-stop",
                         "--workers", "1", "--out", tmp_path], capsys)
    assert code == 0 and "quick mode: 20 runs per cell (5 per speed step), little power" in out
    md = (tmp_path / "report.md").read_text()
    for text in ("**Quick mode: little power.**", "- detection (search): 1 cell of 20 runs",
                 "- avoid-stop (avoid): 9 cells of 5 runs", "| verdict | full reproduction |"):
        assert text in md
    # the row is labelled as typed (thesis: its variant); the toy episode is no
    # simulator, so no row claims to match the full reproduction
    assert re.search(r"^\| detection \| search \(thesis\) \|.*\| - \|$", md, re.M)
    assert "## detection (search, from --policy thesis)" in md
    code, out, _ = call(["report", tmp_path], capsys)  # a re-rendered report keeps it
    assert code == 0 and "little power" in out and "**Quick mode" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("verdict, episode, full", [
    ("inconsistent", "catchme.eval.harness.simhook:simulator_episode", "same (100 runs)"),
    ("consistent", "catchme.eval.harness.simhook:simulator_episode", "**differs**: inconsistent (100 runs)"),
    ("consistent", "catchme.eval.harness.episode:toy_episode", "-"),
])
def test_each_row_says_whether_the_full_reproduction_agrees(verdict, episode, full):
    from catchme.eval.harness.reference import annotate, committed
    from catchme.eval.harness.report import _full

    assert committed()[("cage", "avoid")] == {"verdict": "inconsistent", "runs": 100}
    [s] = annotate([{"protocol": "cage", "policy": "avoid", "verdict": verdict}], episode=episode)
    assert _full(s) == full


@pytest.mark.parametrize("protocol, verdict, full", [
    ("cage", "inconsistent", "same (100 runs of the Python rows)"),
    ("focus", "inconsistent", "**differs**: consistent (400 runs of the Python rows)"),  # focus-python's rows
    ("not-a-protocol", "consistent", "-"),
])
def test_the_c_twin_is_set_beside_the_python_rows(protocol, verdict, full):
    from catchme.eval.harness.reference import annotate
    from catchme.eval.harness.report import _full

    [s] = annotate([{"protocol": protocol, "policy": "thesis-c", "verdict": verdict}])
    assert _full(s) == full


@pytest.mark.parametrize("pair, text", [
    ((1.0, 1.0), "(no interval: every run gave the same)"),
    ((0.25, 0.5), "[25.0 %, 50.0 %]"),
    ((float("nan"), float("nan")), "[-, -]"),
])
def test_zero_width_intervals_are_not_printed_as_intervals(pair, text):
    from catchme.eval.harness.report import _ci

    assert _ci(pair) == text


def _crash_summary(protocol, policy):
    from catchme.eval.harness.analysis import summarise
    import pyarrow as pa
    from catchme.eval.harness.store import SCHEMA

    rows = []
    for k, v in enumerate(np.repeat([1.0, 1.5, 2.0, 2.5, 3.0], 6)):
        crash = bool((k % 6) < (v - 1.0) * 3)
        rows.append({"protocol": protocol, "cell": f"v{v:.2f}", "policy": policy, "run_index": k % 6, "seed": k,
                     "outcome": "crash" if crash else "success", "success": not crash, "flight_time": 8.0,
                     "possible_time": math.nan, "min_separation": 0.5, "compute_time_per_step": 0.0,
                     "fallbacks": None, "message": "", "extra": "", "params": json.dumps({"approach_speed": v}),
                     "settings_hash": "h", "tree": "t", "code_version": "v", "wall_time": 0.0})
    return summarise(pa.Table.from_pylist(rows, schema=SCHEMA))[0]


def test_every_mark_of_the_crash_figure_is_in_its_legend(tmp_path, monkeypatch):
    """Two protocols (two shaded onset ranges), two policies on one of them:
    every shaded band, error bar set, curve and marker kind has a legend entry."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from catchme.eval.harness.report import make_figures

    seen = []
    real = Figure.savefig

    def spy(fig, *a, **k):
        ax = fig.axes[0]
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        bands = [p for p in ax.patches if p.get_alpha() and p.get_alpha() > 0]
        seen.append((labels, len(bands), len(ax.containers), len([x for x in ax.lines if len(x.get_xdata()) > 50])))
        return real(fig, *a, **k)

    monkeypatch.setattr(Figure, "savefig", spy)
    summaries = [_crash_summary("avoid-stop", "avoid"), _crash_summary("avoid-stop", "mpc"),
                 _crash_summary("avoid-wall", "avoid")]
    make_figures(summaries, tmp_path)
    [(labels, bands, bars, curves)] = seen
    assert bands == 2 and sum("thesis onset range" in x for x in labels) == 2
    assert bars == 3 and sum("crash rate, 95 % Wilson" in x for x in labels) == 3
    assert sum("logistic fit" in x for x in labels) == curves
    assert any(x.startswith("thesis runs") for x in labels)


# ------------------------------------------------ 6. dropped inputs are said
@pytest.mark.parametrize("vicon, why", [
    ("", "its state_Vicon.csv holds no samples (an empty motion-capture file"),
    (None, "it has no state_Vicon.csv"),
    ("Drone,100,0,0,0.5,1,0,0,0\n", "its state_Vicon.csv has the bodies Drone, not Surface"),
])
@pytest.mark.parametrize("command", ["check", "validate-sensor", "perception"])
def test_a_recording_left_out_says_why(tmp_path, capsys, vicon, why, command):
    """Every ``catchme recordings`` command names the run it leaves out, and why
    (its run lists come from ``recording_runs.from_args``, which prints the notes)."""
    import argparse

    from catchme.eval.cli.recordings import COMMANDS
    from catchme.eval.data.recording_runs import from_args
    from test_recordings import BOTH, _folder

    root = _folder(tmp_path, {"A1": vicon, "R3": BOTH, "O2": None})
    roles = COMMANDS[command][1]
    args = argparse.Namespace(data=str(root), **{r: None for r in roles})
    capsys.readouterr()
    runs = from_args(args, f"catchme recordings {command}", roles)
    err = capsys.readouterr().err
    assert runs.approach == []
    assert f"catchme recordings {command}: approach run A1 left out of that role: {why}" in err


@pytest.mark.parametrize("damage, says", [
    ({}, None),
    ({"error": 1}, "detection: 1 pair(s) with an error on either side"),
    ({"drop": 2}, "detection: 2 run(s) without a partner on the same seed"),
    ({"error": 1, "drop": 1}, "1 pair(s) with an error on either side, 1 run(s) without a partner"),
])
def test_pairs_left_out_of_a_comparison_are_said(tmp_path, damage, says):
    import pyarrow as pa

    from catchme.eval.harness import SweepSettings, all_cells, analysis, run_sweep
    from catchme.eval.harness.store import SCHEMA

    cells = all_cells(["detection"]) + all_cells(["detection"], policy="mpc")
    rows = run_sweep(cells, "toy", tmp_path, SweepSettings(runs=6, progress=False), executor="serial").table.to_pylist()
    b = [i for i, r in enumerate(rows) if r["policy"] == "mpc"]
    for i in b[:damage.get("error", 0)]:
        rows[i] = {**rows[i], "outcome": "error", "success": None, "message": "boom"}
    drop = set(b[len(b) - damage.get("drop", 0):])
    table = pa.Table.from_pylist([r for i, r in enumerate(rows) if i not in drop], schema=SCHEMA)
    [e] = analysis.headline(table, "thesis", "mpc")
    md = analysis.headline_markdown([e])
    assert e["pairs"] == 6 - damage.get("error", 0) - damage.get("drop", 0)
    assert ("Left out of the pairs" in md) == (says is not None) and (says is None or says in md)


# ------------------------------------------------ 7. papercuts
def test_the_focus_description_gives_the_simulated_speed():
    from catchme.eval.sim import calibration

    speed = calibration.values()["circle_speed"]
    assert f"{speed:g} m/s" in PROTOCOLS["focus"].description


def test_fit_people_writes_outside_the_tracked_docs_by_default():
    import argparse

    from catchme.eval.cli import fit_people

    sub = argparse.ArgumentParser().add_subparsers()
    fit_people.register(sub)
    args = sub.choices["fit-people"].parse_args([])
    assert not str(args.out).startswith("docs")


def test_the_policy_preflight_never_runs_a_cell(monkeypatch):
    """The preflight builds and steps the policy only: no scenario, no episode."""
    from catchme.eval.harness import policy_check, simhook

    monkeypatch.setattr(simhook, "scenario_for", lambda *a, **k: pytest.fail("a scenario was built"))
    policy_check.preflight(Cell("myroom", "default", "mine", policy_ref="plugin_policies:Hover"), "mine")
