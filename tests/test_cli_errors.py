"""User mistakes on the command line: one line naming the option, exit code 2,
no traceback, nothing written (issue 10, point 4); and Ctrl-C: one line, 130."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from catchme.eval import cli
from catchme.eval.errors import EXIT_INTERRUPTED, EXIT_USAGE, Interrupted, UserError

REPO = Path(__file__).resolve().parent.parent

# {file}: an existing file; {ro}: a folder nobody may write (root included);
# {cal:TEXT}: a calibration file with TEXT. The last stderr line must hold
# every string of `says`.
CASES = [
    (["sim", "--seed", "-1"], ["catchme sim: error", "--seed", ">= 0"]),
    (["sim", "--seed", "two"], ["--seed", "not a whole number"]),
    (["sim", "--duration", "0"], ["--duration", "> 0"]),
    (["sim", "--duration", "-3"], ["--duration", "> 0"]),
    (["sim", "--duration", "nan"], ["--duration", "finite"]),
    (["sim", "--duration", "inf"], ["--duration", "finite"]),
    (["sim", "--out", "{file}"], ["--out", "is a file"]),
    (["sim", "--out", "{file}/run"], ["--out", "is a file"]),
    (["sim", "--out", "{ro}"], ["--out", "not writable"]),
    (["sim", "--out", "{ro}/run"], ["--out", "not writable"]),
    (["sim", "--scenario", "nope"], ["catchme sim: --scenario nope", "shipped: "]),
    (["sim", "--calibration", "{cal:[values]\nnope = 1.0\n}"], ["catchme sim:", "values.nope"]),
    (["sim", "--calibration", "{cal:[values]\nchaser_reaction = -1.0\n}"],
     ["values.chaser_reaction = -1.0 is outside [0, 5]"]),
    (["sim", "--calibration", "{cal:[values]\ncircle_lateral_accel = nan\n}"],
     ["values.circle_lateral_accel", "not a finite number"]),
    (["sim", "--calibration", "{cal:[values]\nchaser_accel = \"fast\"\n}"], ["values.chaser_accel"]),
    (["sim", "--calibration", "{cal:[value]\n}"], ["unknown key 'value'"]),
    (["sim", "--calibration", "{cal:values = 3\n}"], ["values must be a table"]),
    (["sim", "--calibration", "{cal:[values\n}"], ["not valid TOML"]),
    (["sim", "--calibration", "missing.toml"], ["missing.toml: no such calibration file"]),
    (["sim", "--calibration", "{file}", "--no-calibration"], ["--no-calibration", "not allowed"]),
    (["demo", "--duration", "0"], ["catchme demo: error", "--duration", "> 0"]),
    (["demo", "--duration", "nan"], ["--duration", "finite"]),
    (["demo", "--speed", "0"], ["--speed", "> 0"]),
    (["demo", "--speed", "-1.5"], ["--speed", "> 0"]),
    (["calibrate", "--runs", "0"], ["catchme calibrate: error", "--runs", ">= 1"]),
    (["calibrate", "--runs", "-3"], ["--runs", ">= 1"]),
    (["calibrate", "--confirm", "0"], ["--confirm", ">= 1"]),
    (["calibrate", "--workers", "0"], ["--workers", ">= 1"]),
    (["calibrate", "--workers", "-2"], ["--workers", ">= 1"]),
    (["calibrate", "--write"], ["--write", "expected one argument"]),
    (["calibrate", "--write", "{ro}"], ["--write", "is a folder"]),
    (["calibrate", "--write", "{file}/c.toml"], ["--write", "is a file"]),
    (["calibrate", "--write", "{ro}/c.toml"], ["--write", "not writable"]),
    (["calibrate", "--out", "{file}"], ["--out", "is a file"]),
    (["codegen", "--iters", "-5"], ["catchme codegen: error", "--iters", ">= 1"]),
    (["codegen", "--iters", "0"], ["--iters", ">= 1"]),
    (["codegen", "bench", "--instances", "0"], ["--instances", ">= 1"]),
    (["codegen", "--tol", "-1"], ["--tol", ">= 0"]),
    (["codegen", "--out", "{file}"], ["--out", "is a file"]),
    (["codegen", "--out", "{ro}/c"], ["--out", "not writable"]),
    (["codegen"], ["catchme codegen: --out DIR is required"]),
]


@pytest.fixture
def ro_dir(tmp_path):
    """A folder that cannot be written, even by root (immutable where chmod is not enough)."""
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    immutable = False
    if os.geteuid() == 0:
        immutable = subprocess.run(["chattr", "+i", str(d)], capture_output=True).returncode == 0
        if not immutable:
            pytest.skip("running as root and chattr +i is unavailable: no folder is read-only")
    yield d
    if immutable:
        subprocess.run(["chattr", "-i", str(d)], check=True)
    d.chmod(0o755)


def _tree(root):
    return sorted((str(p.relative_to(root)), p.stat().st_mtime_ns) for p in root.rglob("*"))


def _expand(argv, work, ro):
    out = []
    for a in argv:
        if a.startswith("{cal:"):
            path = work / f"cal{len(out)}.toml"
            path.write_text(a[5:-1])
            a = str(path)
        out.append(a.replace("{file}", str(work / "a-file")).replace("{ro}", str(ro)))
    return out


@pytest.mark.parametrize("argv, says", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_user_error_is_one_line_and_exit_2(argv, says, tmp_path, ro_dir, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    (work / "a-file").write_text("not a folder\n")
    argv = _expand(argv, work, ro_dir)
    monkeypatch.chdir(work)  # the default outputs (sim-out, out/calibration ...) would land here
    before = _tree(tmp_path)
    try:
        code = cli.main(argv)
    except SystemExit as e:  # argparse's own exit
        code = e.code
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert code == EXIT_USAGE
    assert "Traceback" not in cap.err and cap.out == ""
    # one line: argparse's usage block is replaced by a pointer to --help
    assert len(lines) == 1 and all(s in lines[0] for s in says), lines
    assert _tree(tmp_path) == before


def test_cli_subprocess_user_error_has_no_traceback(tmp_path):
    """The same through the installed entry point's path (a fresh interpreter)."""
    r = subprocess.run([sys.executable, "-m", "catchme.eval.cli", "sim", "--duration", "0"], cwd=tmp_path,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == EXIT_USAGE and "Traceback" not in r.stderr
    assert r.stderr.splitlines()[-1].startswith("catchme sim: error: argument --duration:")
    assert list(tmp_path.iterdir()) == []


def _command(monkeypatch, behaviour):
    """Make ``catchme scenarios`` run ``behaviour(args)`` instead."""
    import catchme.eval.cli.scenarios as mod
    monkeypatch.setattr(mod, "run", behaviour)


def _raise(exc):
    def run(args):
        raise exc
    return run


def _set_hint_then_interrupt(args):
    args.resume_hint = "resume with: catchme reproduce --out R"
    raise KeyboardInterrupt


@pytest.mark.parametrize("behaviour, code, err", [
    (_raise(UserError("--out R is busy; wait for the other run or give another --out")), EXIT_USAGE,
     "catchme scenarios: --out R is busy; wait for the other run or give another --out"),
    (_raise(KeyboardInterrupt()), EXIT_INTERRUPTED, "catchme scenarios: interrupted"),
    (_raise(Interrupted("resume with: catchme reproduce --out R")), EXIT_INTERRUPTED,
     "catchme scenarios: interrupted; resume with: catchme reproduce --out R"),
    (_set_hint_then_interrupt, EXIT_INTERRUPTED,
     "catchme scenarios: interrupted; resume with: catchme reproduce --out R"),
])
def test_main_turns_user_errors_and_ctrl_c_into_one_line(monkeypatch, capsys, behaviour, code, err):
    _command(monkeypatch, behaviour)
    assert cli.main(["scenarios"]) == code
    assert capsys.readouterr().err == err + "\n"


def test_other_errors_still_raise(monkeypatch):
    """Only user mistakes are shortened: a bug keeps its traceback."""
    _command(monkeypatch, _raise(ZeroDivisionError("bug")))
    with pytest.raises(ZeroDivisionError):
        cli.main(["scenarios"])


def sigint_default() -> None:
    """In the child before exec: Ctrl-C at its default. A suite started in the
    background (``pytest &`` from a script) hands its children SIGINT ignored,
    and a Python started so never sees KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_until_busy(p, cpu_s: float = 1.5, timeout: float = 60.0) -> None:
    """Until the child has run ``cpu_s`` of CPU (its imports are done by then),
    however loaded the machine; 3 s of wall time where /proc is missing."""
    stat = Path(f"/proc/{p.pid}/stat")
    if not stat.exists():
        time.sleep(3)
        return
    tick = os.sysconf("SC_CLK_TCK")
    end = time.monotonic() + timeout
    while time.monotonic() < end and p.poll() is None:
        fields = stat.read_text().rsplit(")", 1)[1].split()
        if (int(fields[11]) + int(fields[12])) / tick >= cpu_s:  # utime + stime
            return
        time.sleep(0.1)


@pytest.mark.slow
def test_ctrl_c_during_a_sim_is_one_line_and_writes_nothing(tmp_path):
    """A real SIGINT into a long episode (an empty room for an hour of simulated time)."""
    sc = tmp_path / "empty.toml"
    sc.write_text('duration = 3600.0\n[room]\nrectangle = [0.0, 0.0, 7.0, 7.0]\n'
                  '[drone]\nstart = [3.5, 3.5]\n')
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "catchme.eval.cli", "sim", "--scenario", str(sc), "--out", str(out)],
                         cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, preexec_fn=sigint_default)
    try:
        _wait_until_busy(p)  # any moment after the interpreter is up will do: main covers the imports too
        assert p.poll() is None, p.communicate()
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:  # never leave an hour-long episode running behind a failure
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == EXIT_INTERRUPTED, stderr
    assert stderr == "catchme sim: interrupted\n" and stdout == ""
    assert not out.exists()
