"""Rows are keyed on what a run executes (catchme.eval.sources): a change to a
study, a report or the command line never moves a stored row's key; a change
to anything the run imports always does."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from catchme.eval import sources
from catchme.eval.harness import policies, simhook
from catchme.eval.harness.protocols import PROTOCOLS

REPO = Path(__file__).resolve().parents[1]


def _cell(policy="avoid", protocol="avoid-stop"):
    return PROTOCOLS[protocol].make_cells(policy)[0]


@pytest.mark.parametrize("policy, runs, never", [
    ("avoid", {"catchme.policy.heuristic", "catchme.eval.sim.runner", "catchme.eval.sim.sensor",
               "catchme.eval.harness.simhook", "catchme.eval.sim.calibration"},
     {"catchme.mpc", "catchme.codegen", "catchme.eval.studies", "catchme.eval.cli",
      "catchme.eval.harness.report", "catchme.eval.harness.analysis", "catchme.eval.data"}),
    ("mpc", {"catchme.mpc.policy", "catchme.mpc.safety", "catchme.policy.perception"},
     {"catchme.codegen", "catchme.eval.studies", "catchme.eval.cli", "catchme.eval.harness.report"}),
    ("mpc-c", {"catchme.mpc.policy", "catchme.codegen.policy_solver"},
     {"catchme.eval.studies", "catchme.eval.cli", "catchme.codegen.app"}),
])
def test_a_runs_executed_modules(policy, runs, never):
    entry = policies.POLICIES.get(policy)
    mods = set(sources.executed_modules(simhook.HOOK_MODULES + entry.modules))
    assert runs <= mods
    assert not {m for m in mods for n in never if m == n or m.startswith(n + ".")}


def test_the_executed_files_hold_the_calibration_not_pyproject():
    files = sources.executed_files(simhook.HOOK_MODULES)
    assert REPO / "eval" / "sim" / "calibration.toml" in files
    assert REPO / "pyproject.toml" not in files


def test_every_shipped_policy_runs_only_modules_its_entry_names():
    """The built policy's class and its parts' classes come from modules in
    the entry's closure (a forgotten module would be a stale key)."""
    for name in ("avoid", "full-written", "mpc", "mpc-focus"):
        entry = policies.POLICIES.get(name)
        mods = set(sources.executed_modules(entry.modules))
        pol = entry.build(_cell(name if name.startswith("mpc") else name.split("-")[0]))
        used = {type(pol).__module__} | {type(v).__module__ for v in vars(pol).values()}
        assert {m for m in used if m.startswith("catchme.")} <= mods, name


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """A copy of the package's sources that the key is read from."""
    root = tmp_path / "catchme"
    for d in ("policy", "mpc", "codegen", "eval"):
        shutil.copytree(REPO / d, root / d, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "__init__.py", root / "__init__.py")
    monkeypatch.setattr(sources, "ROOT", root)
    return root


def _edit(path: Path):
    path.write_text(path.read_text() + "\n# an edit\n")


@pytest.mark.parametrize("edited, moves", [
    ("eval/studies/atlas.py", False),
    ("eval/studies/people_fit.py", False),
    ("eval/harness/report.py", False),
    ("eval/harness/analysis.py", False),
    ("eval/cli/reproduce.py", False),
    ("eval/data/recordings.py", False),
    ("mpc/safety.py", False),  # the heuristic's rows do not run the MPC
    ("eval/sim/world.py", True),
    ("eval/sim/calibration.toml", True),
    ("eval/registry.py", True),
    ("eval/harness/builders.py", True),
    ("policy/settings.py", True),
    ("policy/avoidance.py", True),
])
def test_what_moves_a_heuristic_rows_key(tree, edited, moves):
    cell = _cell()
    before = simhook.dependencies(cell)["sources"]
    _edit(tree / edited)
    assert (simhook.dependencies(cell)["sources"] != before) is moves


@pytest.mark.parametrize("edited, moves", [
    ("mpc/safety.py", True),
    ("mpc/variants.py", False),
    ("codegen/step.py", False),
    ("eval/studies/scenes.py", False),
])
def test_what_moves_an_mpc_rows_key(tree, edited, moves):
    cell = _cell("mpc")
    before = simhook.dependencies(cell)["sources"]
    _edit(tree / edited)
    assert (simhook.dependencies(cell)["sources"] != before) is moves
