"""``catchme bench sim --against REV``: the pairing, the ratio statistics, the
errors, and one tiny run against HEAD. No assertion on any timing's value."""
import json
import shutil
import subprocess
from pathlib import Path

import pytest

from catchme.eval import cli
from catchme.eval.harness import simbench
from catchme.eval.harness.simbench import RevisionError, SimOptions

HAS_GIT = shutil.which("git") is not None and simbench._git(
    ["rev-parse", "--is-inside-work-tree"], simbench.HERE).returncode == 0
needs_git = pytest.mark.skipif(not HAS_GIT, reason="needs git and a git checkout")


def test_alternate_runs_each_seed_here_then_there():
    order = []

    def side(label):
        def run(seed):
            order.append((label, seed))
            return {"label": label, "seed": seed}
        return run

    seen = []
    pairs = simbench.alternate(side("A"), side("B"), range(3), lambda s, a, b: seen.append(s))
    assert order == [("A", 0), ("B", 0), ("A", 1), ("B", 1), ("A", 2), ("B", 2)]
    assert [(a["seed"], b["seed"], a["label"], b["label"]) for a, b in pairs] == [(k, k, "A", "B") for k in range(3)]
    assert seen == [0, 1, 2]


def test_ratio_summary_median_iqr_and_bootstrap():
    r = [1.0, 2.0, 3.0, 4.0, 5.0]
    s = simbench.ratio_summary(r)
    assert s["pairs"] == 5 and s["ratio_median"] == 3.0
    assert (s["ratio_q25"], s["ratio_q75"]) == (2.0, 4.0) and (s["ratio_min"], s["ratio_max"]) == (1.0, 5.0)
    assert 1.0 <= s["ratio_ci_low"] <= 3.0 <= s["ratio_ci_high"] <= 5.0
    assert simbench.ratio_summary(r) == s  # a fixed bootstrap seed: the same interval every time
    assert simbench.ratio_summary([2.0, 2.0, 2.0])["ratio_ci_low"] == 2.0
    one = simbench.ratio_summary([1.5])
    assert one["ratio_median"] == one["ratio_ci_low"] == one["ratio_ci_high"] == 1.5


@pytest.mark.parametrize("bad", [[], [1.0, float("nan")], [0.0, 1.0], [-1.0]])
def test_ratio_summary_refuses_what_is_no_ratio(bad):
    with pytest.raises(ValueError, match="finite and positive"):
        simbench.ratio_summary(bad)


def test_summarise_pairs_this_tree_over_the_revision():
    def run(cpu, digest, wall=1.0):
        return {"duration_s": 10.0, "cpu_s": cpu, "wall_s": wall, "digest": digest, "outcome": "survived"}

    pairs = [(run(0.5, "a"), run(1.0, "a")), (run(1.0, "b"), run(1.0, "c")), (run(0.25, "d"), run(1.0, "d"))]
    s = simbench.summarise(pairs)
    assert s["realtime_per_cpu_median"] == 20.0 and s["against_realtime_per_cpu_median"] == 10.0
    assert s["ratio_median"] == 2.0 and s["ratio_min"] == 1.0 and s["ratio_max"] == 4.0
    assert s["identical_runs"] == 2 and s["pairs"] == 3
    assert s["flight_loop"] == s["against_flight_loop"] == "python"  # runs that do not say: the Python steps


@needs_git
@pytest.mark.parametrize("rev, says", [
    ("no-such-rev", "--against no-such-rev: no such commit in"),
    ("--force", "not a git revision"),
    ("HEAD~100000", "no such commit"),
])
def test_bad_revision_is_one_line(capsys, rev, says):
    assert cli.main(["bench", "sim", "--runs", "1", "--duration", "1", f"--against={rev}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("catchme bench: ") and says in err and len(err.splitlines()) == 1, err


def _repo(tmp_path: Path, files: dict) -> Path:
    repo = tmp_path / "repo"
    repo.mkdir()
    for name, text in files.items():
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        (repo / name).write_text(text)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "add", "-A"], cwd=repo, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "x"], cwd=repo, check=True)
    return repo


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_revision_without_a_simulator_and_no_repository(tmp_path):
    repo = _repo(tmp_path, {"__init__.py": "", "policy/__init__.py": ""})
    with pytest.raises(RevisionError, match=r"has no simulator \(eval/sim\)"):
        with simbench.checkout("HEAD", repo):
            pass
    outside = tmp_path / "plain"
    outside.mkdir()
    with pytest.raises(RevisionError, match="is not in a git repository"):
        simbench.resolve_revision("HEAD", outside)


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_checkout_is_clean_and_removed(tmp_path):
    repo = _repo(tmp_path, {"__init__.py": "", "eval/sim/__init__.py": "", "a.txt": "committed"})
    (repo / "a.txt").write_text("dirty")  # the working tree's change is not exported
    (repo / "b.txt").write_text("untracked")
    with simbench.checkout("HEAD", repo) as (root, sha):
        assert (root / "catchme" / "a.txt").read_text() == "committed"
        assert not (root / "catchme" / "b.txt").exists() and len(sha) == 40
    assert not root.exists()
    assert subprocess.run(["git", "worktree", "list"], cwd=repo, capture_output=True, text=True).stdout.count("\n") == 1


def test_worker_failure_is_one_line(tmp_path):
    (tmp_path / "catchme").mkdir()
    (tmp_path / "catchme" / "__init__.py").write_text("raise ImportError('this revision is broken')\n")
    with pytest.raises(RevisionError, match="^REV: the benchmark worker failed: .*this revision is broken"):
        simbench.Worker("REV", tmp_path, SimOptions(duration=0.2))


@needs_git
def test_tiny_run_against_head(tmp_path):
    dest = tmp_path / "a.json"
    assert cli.main(["bench", "sim", "--runs", "2", "--duration", "0.3", "--no-profile", "--against", "HEAD",
                     "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=simbench.HERE, capture_output=True,
                          text=True).stdout.strip()
    assert doc["against"] == head and doc["pairs"] == 2 and doc["policy"] == "heuristic"
    assert [p["seed"] for p in doc["per_pair"]] == [0, 1]
    assert all(p["this"]["seed"] == p["against"]["seed"] for p in doc["per_pair"])
    assert Path(doc["this_catchme"]).resolve().is_relative_to(simbench.HERE)
    assert not Path(doc["against_catchme"]).exists()  # the export is gone
    assert doc["ratio_q25"] <= doc["ratio_median"] <= doc["ratio_q75"]
    assert doc["ratio_ci_low"] <= doc["ratio_median"] <= doc["ratio_ci_high"]
    assert doc["sensor_cast"] in ("native", "numpy") and doc["against_sensor_cast"]
    assert doc["flight_loop"] in ("native", "python") and doc["against_flight_loop"]


@needs_git
def test_c_step_against_head_flies_the_same_runs(tmp_path):
    """--policy thesis-c on both sides (the worker builds the C step itself)."""
    dest = tmp_path / "c.json"
    assert cli.main(["bench", "sim", "--policy", "thesis-c", "--runs", "1", "--duration", "4", "--no-profile",
                     "--against", "HEAD", "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    assert doc["policy"] == "thesis-c" and doc["identical_runs"] == 1
    assert doc["per_pair"][0]["this"]["frames"] >= 5


@needs_git
def test_policy_against_head_pairs_passes(tmp_path):
    dest = tmp_path / "p.json"
    assert cli.main(["bench", "policy", "--steps", "30", "--repeats", "2", "--against", "HEAD",
                     "--json", str(dest)]) == 0
    doc = json.loads(dest.read_text())
    assert doc["pairs"] == 2 and doc["steps"] == 30 and [p["pass"] for p in doc["per_pair"]] == [0, 1]
    assert all(p["this"]["steps"] == p["against"]["steps"] == 30 for p in doc["per_pair"])
    assert doc["ratio_ci_low"] <= doc["ratio_median"] <= doc["ratio_ci_high"]
