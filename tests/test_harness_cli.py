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


@pytest.mark.parametrize("step, builds, flies, says", [
    ("python", None, "thesis", ""),
    ("auto", None, "thesis-c", "flies its step in C"),
    ("c", None, "thesis-c", "flies its step in C"),
    ("auto", "FileNotFoundError: gcc", "thesis", "flies the Python policy: the C step does not build here"),
])
def test_step_picks_what_flies_the_thesis_label(monkeypatch, step, builds, flies, says):
    from catchme.eval.cli import reproduce

    monkeypatch.setattr(reproduce, "c_step_builds", lambda: builds)
    out, note = reproduce.with_step([("thesis", ""), ("mpc", "")], step)
    assert out == [(flies, ""), ("mpc", "")]
    assert (says in note) if says else note == ""


def test_step_c_without_a_compiler_is_one_line(tmp_path, capsys, monkeypatch):
    from catchme.eval.cli import reproduce

    monkeypatch.setattr(reproduce, "c_step_builds", lambda: "FileNotFoundError: gcc")
    code = cli.main(["reproduce", "--quick", "--protocol", "detection", "--step", "c", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--step c: the C step does not build here" in err[0]


def test_c_step_builds_names_a_failing_compiler(monkeypatch, tmp_path):
    from catchme.codegen import build
    from catchme.eval.cli import reproduce

    def fail(*a, **k):
        raise FileNotFoundError("[Errno 2] No such file or directory: 'gcc'")
    monkeypatch.setattr(build, "host_library", fail)
    monkeypatch.setattr("catchme.codegen.step.cache_root", lambda: tmp_path)
    assert reproduce.c_step_builds().startswith("FileNotFoundError: [Errno 2]")


def test_step_keeps_an_asked_for_pair_of_python_and_c(monkeypatch):
    from catchme.eval.cli import reproduce
    from catchme.eval.errors import UserError

    monkeypatch.setattr(reproduce, "c_step_builds", lambda: None)
    pair = [("thesis", ""), ("thesis-c", "")]
    assert reproduce.with_step(pair, "auto") == (pair, "")
    with pytest.raises(UserError, match="fly it twice"):
        reproduce.with_step(pair, "c")
