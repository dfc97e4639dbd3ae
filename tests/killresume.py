"""Shared procedure of the kill-and-resume tests: run a sweep script in a
subprocess, SIGKILL it once some chunks are on disk, run it again."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from catchme.eval.harness.store import ResultStore


def kill_midway_then_resume(script_text: str, tmp_path: Path, chunks: int = 3, timeout: float = 30.0):
    """Returns (rows done before the kill, the second run's stdout words)."""
    script = tmp_path / "sweep.py"
    script.write_text(script_text)
    out = tmp_path / "res"
    env = {**os.environ, "PYTHONPATH": os.getcwd() + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, str(script), str(out)], env=env)
    deadline = time.time() + timeout

    def on_disk():
        return list(out.glob("**/*.parquet")) if out.exists() else []

    while time.time() < deadline and proc.poll() is None and len(on_disk()) < chunks:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = ResultStore(out, {}).read().num_rows
    again = subprocess.run([sys.executable, str(script), str(out)], env=env, capture_output=True,
                           text=True, check=True)
    return done, again.stdout.split()
