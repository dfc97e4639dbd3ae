"""Runner and store: errors kept, resume without recomputing, corruption caught."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from catchme.eval.harness import ERROR, ResultStore, SweepSettings, all_cells, comparable_rows, run_sweep, toy_episode
from catchme.eval.harness.store import DirectoryBusy, DirectoryLock, ManifestMismatch
from killresume import kill_midway_then_resume

CELLS = all_cells(["detection", "focus", "maze"])  # 6 cells
QUIET = dict(progress=False, chunk_size=4)
CALLS = {"n": 0, "stop_at": None}


def counting_episode(cell, seed):
    CALLS["n"] += 1
    if CALLS["stop_at"] is not None and CALLS["n"] > CALLS["stop_at"]:
        raise KeyboardInterrupt  # a kill: not an Exception, so not an 'error' row
    return toy_episode(cell, seed)


def sweep(out, runs=10, **kw):
    return run_sweep(CELLS, counting_episode, out, SweepSettings(runs=runs, **QUIET), executor="serial", **kw)


@pytest.fixture(autouse=True)
def reset_calls():
    CALLS.update(n=0, stop_at=None)


def test_errors_are_rows_not_losses(tmp_path):
    def flaky(cell, seed):
        if seed % 3 == 0:
            raise RuntimeError("boom")
        if seed % 3 == 1:
            return {"outcome": "crash"}  # malformed: no 'success'
        return toy_episode(cell, seed)

    res = run_sweep(CELLS, flaky, tmp_path, SweepSettings(runs=12, **QUIET), executor="serial")
    t = res.table.to_pylist()
    assert len(t) == 6 * 12
    errors = [r for r in t if r["outcome"] == ERROR]
    assert errors and all(r["success"] is None for r in errors)
    assert any("RuntimeError: boom" in r["message"] for r in errors)
    assert any("ValueError" in r["message"] for r in errors)
    assert len(errors) == sum(1 for r in t if r["seed"] % 3 != 2)


def test_interrupted_sweep_resumes_without_recomputing(tmp_path):
    CALLS["stop_at"] = 23
    with pytest.raises(KeyboardInterrupt):
        sweep(tmp_path)
    persisted = ResultStore(tmp_path, {"master_seed": 20230601}).read().num_rows
    assert persisted == 20  # five whole chunks of 4; the sixth was in flight
    CALLS.update(n=0, stop_at=None)
    res = sweep(tmp_path)
    assert (res.computed, res.reused, CALLS["n"]) == (60 - 20, 20, 40)
    fresh = run_sweep(CELLS, toy_episode, tmp_path / "fresh", SweepSettings(runs=10, **QUIET), executor="serial")
    drop = ["wall_time", "settings_hash", "tree"]  # the episode function (name, source) is in both
    assert comparable_rows(res.table, drop) == comparable_rows(fresh.table, drop)
    CALLS["n"] = 0
    assert sweep(tmp_path).computed == 0 and CALLS["n"] == 0


def test_more_runs_and_changed_settings(tmp_path):
    sweep(tmp_path, runs=4)
    assert sweep(tmp_path, runs=6).computed == 6 * 2
    res = run_sweep(CELLS, counting_episode, tmp_path,
                    SweepSettings(runs=6, settings={"hover_height": 0.5}, **QUIET), executor="serial")
    assert res.computed == 36 and res.table.num_rows == 36


def test_other_master_seed_refused(tmp_path):
    sweep(tmp_path, runs=2)
    with pytest.raises(ManifestMismatch):
        run_sweep(CELLS, counting_episode, tmp_path, SweepSettings(master_seed=1, runs=2, **QUIET),
                  executor="serial")


def _chunks(root):
    return sorted((Path(root) / "chunks").glob("*.parquet")) if Path(root).exists() else []


@pytest.mark.parametrize("damage", ["flip", "truncate", "delete", "unlisted"])
def test_corrupt_or_partial_chunk_detected_and_redone(tmp_path, damage):
    first = sweep(tmp_path, runs=8).table
    victim = _chunks(tmp_path)[2]
    n_victim = pq.read_metadata(victim).num_rows
    if damage == "flip":
        data = bytearray(victim.read_bytes())
        data[len(data) // 2] ^= 0xFF
        victim.write_bytes(bytes(data))
    elif damage == "truncate":
        victim.write_bytes(victim.read_bytes()[:-100])
    elif damage == "delete":
        victim.unlink()
    else:  # a chunk written but never listed (killed between file and manifest)
        m = json.loads((tmp_path / "manifest.json").read_text())
        del m["chunks"][victim.name]
        (tmp_path / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(OSError):
        ResultStore(tmp_path, {}).read(strict=True)
    CALLS["n"] = 0
    with pytest.warns(UserWarning, match=victim.name):
        res = sweep(tmp_path, runs=8)
    assert len(res.problems) == 1 and res.computed == CALLS["n"] == n_victim
    assert comparable_rows(res.table) == comparable_rows(first)
    if damage != "delete":
        assert (tmp_path / "quarantine" / victim.name).exists()


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from catchme.eval.harness import SweepSettings, all_cells, run_sweep, toy_episode
    def slow(cell, seed):
        time.sleep(0.04)  # ~2.4 s in all: time to kill it midway on a loaded machine
        return toy_episode(cell, seed)
    res = run_sweep(all_cells(["detection", "focus", "maze"]), slow, sys.argv[1],
                    SweepSettings(runs=10, progress=False, chunk_size=4), executor="serial")
    print(res.computed, res.reused, res.table.num_rows)
""")


@pytest.mark.slow
def test_sigkill_midway_then_resume(tmp_path):
    done, words = kill_midway_then_resume(KILL_SCRIPT, tmp_path, chunks=3, timeout=30)
    assert 0 < done < 60
    assert words == [str(60 - done), str(done), "60"]


def test_directory_lock_refuses_a_live_owner_and_takes_over_a_dead_one(tmp_path):
    (tmp_path / ".lock").write_text(str(os.getppid()))  # a live process that is not us
    with pytest.raises(DirectoryBusy):
        sweep(tmp_path, runs=1)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / ".lock").write_text(dead)
    assert sweep(tmp_path, runs=1).computed == 6 and not (tmp_path / ".lock").exists()
    with DirectoryLock(tmp_path):
        assert (tmp_path / ".lock").read_text() == str(os.getpid())


def test_longest_cells_are_submitted_first():
    from types import SimpleNamespace

    from catchme.eval.harness.runner import _longest_first

    def chunk(name, duration=None):
        params = {} if duration is None else {"duration": duration}
        return [SimpleNamespace(cell=SimpleNamespace(key=(name,), params=params))]

    chunks = [chunk("a", 30.0), chunk("b"), chunk("c", 120.0), chunk("d", 120.0), chunk("e", 60.0)]
    order = [c[0].cell.key[0] for c in _longest_first(chunks)]
    assert order == ["c", "d", "e", "a", "b"]  # stable among equals; no duration = a short approach
