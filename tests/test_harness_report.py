"""Analysis and report on toy data: verdicts, paired comparisons, files."""
import json

import numpy as np
import pytest

from catchme.eval.harness import SweepSettings, all_cells, run_sweep
from catchme.eval.harness.analysis import compare_policies, summarise
from catchme.eval.harness.report import write_report


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    cells = all_cells() + all_cells(["open-space", "detection"], policy="mpc")
    runs = {"avoid-stop": 15, "avoid-through": 15, "avoid-wall": 15}
    res = run_sweep(cells, "toy", tmp_path_factory.mktemp("toy"),
                    SweepSettings(runs={**runs, **{p: 40 for p in ("detection", "focus", "open-space", "maze", "cage")}},
                                  progress=False, chunk_size=50), executor="serial")
    return res.table


@pytest.mark.slow
def test_summaries_cover_every_protocol_and_policy(toy):
    s = {(x["protocol"], x["policy"]): x for x in summarise(toy)}
    assert len(s) == 10 and s[("detection", "mpc")]["thesis_policy"] is False
    det = s[("detection", "search")]["cells"][0]
    assert det["thesis"] == {"successes": 8, "trials": 10, "rate": 0.8} and det["n"] == 40
    wall = s[("avoid-wall", "avoid")]
    assert 1.6 < wall["v50"]["speed"] < 2.2 and len(wall["cells"]) == 9
    cage = s[("cage", "avoid")]
    assert cage["thesis"]["ratio"] == pytest.approx(0.815) and 0 < cage["ratio"] <= 1


@pytest.mark.slow
def test_errors_are_counted_not_estimated(toy):
    t = toy.to_pylist()
    t[0] = {**t[0], "outcome": "error", "success": None}
    import pyarrow as pa
    s = summarise(pa.Table.from_pylist(t, schema=toy.schema))
    first = next(x for x in s if x["protocol"] == t[0]["protocol"] and x["policy"] == t[0]["policy"])
    assert first["errors"] == 1 and sum(c["n"] for c in first["cells"]) == first["runs"] - 1


def test_paired_comparison_sees_the_better_policy(toy):
    c = compare_policies(toy, "detection", "mpc", "search")
    assert c["pairs"] == 40 and c["only_b"] == 0  # toy mpc wins on the same draws, never loses
    f = compare_policies(toy, "open-space", "mpc", "full")
    assert f["time_ratio_ci"][0] >= 1.0 - 1e-12 and "wilcoxon_p" in f


@pytest.mark.slow
def test_report_files(toy, tmp_path):
    s = summarise(toy)
    path = write_report(s, tmp_path, [compare_policies(toy, "detection", "mpc", "search")])
    md = path.read_text()
    assert "## focus (focus-python)" in md and "Boschloo" in md and "McNemar" in md
    assert {p.name for p in (tmp_path / "figures").iterdir()} >= {
        "avoid_crash_vs_speed.png", "focus_focus-python_vs_radius.png", "maze_avoid_flight_times.png"}
    data = json.loads((tmp_path / "summary.json").read_text())
    assert len(data["protocols"]) == 10 and np.isfinite(data["protocols"][0]["cells"][0]["rate"])


def test_report_names_its_rows_provenance_in_one_line():
    """The report's provenance is one line (code versions with row counts); the
    per-group tree digests stay in summary.json, not in the prose."""
    from catchme.eval.harness.report import _trees_md

    trees = {("maze", "avoid"): {"tree": "a" * 16, "code_versions": {"abc1234": 100}},
             ("cage", "avoid"): {"tree": "b" * 16, "code_versions": {"abc1234": 40, "def5678": 60}}}
    md = [l for l in _trees_md(trees) if l]
    assert len(md) == 1 and md[0].startswith("Provenance: rows computed at `abc1234` (140 rows), `def5678` (60 rows);")
    assert "a" * 16 not in md[0]


def test_summary_json_states_the_code_versions_once(tmp_path):
    """summary.json names each code version once, with its rows; each group keeps only its tree digest."""
    from catchme.eval.harness.report import write_report

    trees = {("maze", "avoid"): {"tree": "a" * 16, "code_versions": {"abc1234": 100}},
             ("cage", "avoid"): {"tree": "b" * 16, "code_versions": {"abc1234": 40, "def5678": 60}}}
    write_report([], tmp_path, trees=trees)
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["code_versions"] == {"abc1234": 140, "def5678": 60}
    assert data["trees"] == [{"protocol": "maze", "policy": "avoid", "tree": "a" * 16},
                             {"protocol": "cage", "policy": "avoid", "tree": "b" * 16}]


def test_time_per_protocol_sums_each_runs_wall_time(tmp_path):
    import pyarrow as pa

    from catchme.eval.harness.report import _run_times_md, run_times
    t = pa.table({"protocol": ["maze", "focus", "maze"], "policy": ["avoid", "focus", "avoid"],
                  "wall_time": [1.5, 2.0, 2.5]})
    times = run_times(t)
    assert times == {("maze", "avoid"): (2, 4.0), ("focus", "focus"): (1, 2.0)}
    md = _run_times_md(times, 2, [("focus", "focus"), ("maze", "avoid")])
    assert md[4:6] == ["| focus | focus | 1 | 2.0 | 1.0 |", "| maze | avoid | 2 | 4.0 | 2.0 |"]
    assert run_times(pa.table({"protocol": ["maze"], "policy": ["avoid"]})) == {} and _run_times_md({}, 2) == []
    write_report([], tmp_path, times={("cage", "avoid"): (1, 0.25)})
    assert "| cage | avoid | 1 | 0.2 | 0.2 |" in (tmp_path / "report.md").read_text()
    assert "0.25" not in (tmp_path / "summary.json").read_text()  # timings stay out of the summary
