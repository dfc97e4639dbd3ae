"""The command line."""
import subprocess
import sys
from pathlib import Path

import pytest

from catchme.eval.cli import main
from catchme.eval.cli.demo import run_demo


def test_help_lists_commands(capsys):
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    assert "demo" in out


@pytest.mark.slow
def test_packages_import():
    subprocess.run([sys.executable, "-c", "import policy, mpc, codegen, eval"], check=True)


def test_demo_escapes_the_stopping_person(capsys):
    rows = run_demo("full", speed=1.5, duration=5.0)
    assert not any("event" in r for r in rows)
    assert any(r["state"] == "focus" for r in rows)
    assert min(r["separation"] for r in rows) > 0.3
    assert main(["demo", "--duration", "1"]) == 0
    assert "outcome" in capsys.readouterr().out


HEAVY = ("numpy", "scipy", "statsmodels", "pandas", "pyarrow", "matplotlib", "casadi")


def test_building_the_parser_imports_nothing_heavy():
    """``catchme --help`` must start fast (issue 10, point 7): command modules keep
    numpy & co. inside their command functions. A guard on what is imported, not a timing."""
    code = ("import sys, catchme.eval.cli; catchme.eval.cli.build_parser(); "
            f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))")
    repo = Path(__file__).resolve().parent.parent
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=repo)
    assert r.stdout.split() == [], f"loaded by build_parser(): {r.stdout.strip()}"
    assert r.stderr == ""  # no command module failed to import


def test_demo_variants_written_out_are_the_policys():
    from catchme.eval.cli import demo
    from catchme.policy import Variant

    assert demo.VARIANTS == tuple(v.value for v in Variant)


def test_a_broken_command_module_leaves_the_others(monkeypatch, capsys):
    import catchme.eval.cli as cli
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("eval.no_such_module", "catchme.eval.cli.demo"))
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    cap = capsys.readouterr()
    assert "demo" in cap.out
    assert cap.err.startswith("catchme: eval.no_such_module failed to import (ModuleNotFoundError")


def test_scenarios_lists_every_shipped_file(capsys):
    from catchme.eval.cli.scenarios import rows
    shipped = sorted(p.stem for p in (Path(__file__).parent.parent / "eval" / "scenarios").glob("*.toml"))
    table = rows()
    assert [r["name"] for r in table] == shipped and not any("error" in r for r in table)
    cage = next(r for r in table if r["name"] == "cage")
    assert (cage["duration"], cage["variant"], cage["people"]) == (60.0, "avoid", ["chase"])
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in shipped)
    assert "3 x 3 m cardboard cage" in out


def test_demo_accepts_a_duration_shorter_than_a_frame(capsys):
    assert main(["demo", "--duration", "0.01"]) == 0
    assert "outcome: escaped" in capsys.readouterr().out
