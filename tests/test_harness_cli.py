import pytest
"""``catchme reproduce`` end to end on the toy episode."""
import json

from catchme.eval import cli
from catchme.eval.harness import simhook


@pytest.mark.slow
def test_reproduce_quick_toy_json(tmp_path, capsys):
    rc = cli.main(["reproduce", "--quick", "--episode", "toy", "--protocol", "focus,avoid-wall",
                   "--policy", "thesis", "--policy", "mpc", "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"] == 2 * (4 * 20 + 9 * 5) and out["computed"] == out["runs"]
    assert {(s["protocol"], s["policy"]) for s in out["protocols"]} == {
        ("focus", "focus-python"), ("focus", "mpc"), ("avoid-wall", "avoid"), ("avoid-wall", "mpc")}
    assert [c["b"] for c in out["comparisons"]] == ["mpc", "mpc"]
    assert (tmp_path / "report.md").exists() and (tmp_path / "results" / "manifest.json").exists()
    # second call resumes: nothing recomputed
    assert cli.main(["reproduce", "--quick", "--episode", "toy", "--protocol", "focus,avoid-wall",
                     "--policy", "thesis", "--policy", "mpc", "--out", str(tmp_path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["computed"] == 0


def test_reproduce_checks_every_cell_before_running(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(simhook, "wired", lambda cell: (False, "not yet"))
    assert cli.main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "not yet" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_report_of_some_policies_only(tmp_path, capsys):
    assert cli.main(["reproduce", "--quick", "--episode", "toy", "--protocol", "detection,avoid-wall",
                     "--policy", "thesis", "--policy", "thesis-written", "--policy", "mpc",
                     "--out", str(tmp_path / "run")]) == 0
    capsys.readouterr()
    assert cli.main(["report", str(tmp_path / "run"), "--policy", "thesis", "--policy", "mpc",
                     "--out", str(tmp_path / "rep")]) == 0
    s = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert {(e["protocol"], e["policy"]) for e in s["protocols"]} == {
        ("detection", "search"), ("detection", "mpc"), ("avoid-wall", "avoid"), ("avoid-wall", "mpc")}
    assert "written" not in (tmp_path / "rep" / "report.md").read_text()
    capsys.readouterr()
    assert cli.main(["report", str(tmp_path / "run"), "--policy", "mpc-c", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "'mpc-c' is not a policy of this sweep" in err and len(err.splitlines()) == 1
