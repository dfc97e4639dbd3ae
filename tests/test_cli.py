"""The command line."""
import subprocess
import sys

from eval.cli import main
from eval.demo import run_demo


def test_help_lists_commands(capsys):
    try:
        main(["--help"])
    except SystemExit as e:
        assert e.code == 0
    out = capsys.readouterr().out
    assert "demo" in out


def test_packages_import():
    subprocess.run([sys.executable, "-c", "import policy, mpc, codegen, eval"], check=True)


def test_demo_escapes_the_stopping_person(capsys):
    rows = run_demo("full", speed=1.5, duration=5.0)
    assert not any("event" in r for r in rows)
    assert any(r["state"] == "focus" for r in rows)
    assert min(r["separation"] for r in rows) > 0.3
    assert main(["demo", "--duration", "1"]) == 0
    assert "outcome" in capsys.readouterr().out
