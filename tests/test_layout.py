"""The house's structure: one import name, rooms whose arrows run one way, no
import circle, tests that are not imported by the package.

The import graph is read from the sources' import statements (those inside
functions too) by :mod:`catchme.eval.sources`, the same reading that keys the
stored results.
"""
from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from catchme.eval import sources

REPO = Path(__file__).resolve().parents[1]
ROOMS = ("policy", "mpc", "codegen", "eval")


def _modules() -> list[str]:
    out = ["catchme"]
    for room in ROOMS:
        for f in sorted((REPO / room).rglob("*.py")):
            rel = f.relative_to(REPO).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out.append(".".join(("catchme", *parts)))
    return out


MODULES = _modules()


def _imports(name: str) -> tuple[str, ...]:
    f = sources.module_file(name)
    return sources._imported(name, str(f), f.stat().st_mtime_ns)


def _edges() -> dict[str, set[str]]:
    """Module -> our modules it imports by name (a package's import of its own
    submodule included; the parent packages Python runs on the way are not
    arrows of the importing module)."""
    return {m: {i for i in _imports(m) if i != m} for m in MODULES}


def test_pyproject_lists_every_package_folder():
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {m for m in MODULES if sources.module_file(m).name == "__init__.py"}
    assert listed == folders


@pytest.mark.slow
def test_no_import_circle():
    edges = _edges()
    state: dict[str, int] = {}
    circles = []

    def visit(m, path):
        state[m] = 1
        for n in sorted(edges.get(m, ())):
            if state.get(n) == 1:
                circles.append(path[path.index(n):] + [n])
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in MODULES:
        if m not in state:
            visit(m, [m])
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


#: Which rooms a room may import (besides itself); a key is a module prefix.
ALLOWED = {
    "catchme.policy": set(),
    "catchme.mpc": {"catchme.policy"},
    "catchme.codegen": {"catchme.policy", "catchme.mpc"},
    "catchme.eval.errors": set(),
    "catchme.eval.sources": set(),
    "catchme.eval.registry": {"catchme.eval.errors"},
    "catchme.eval.data": {"catchme.policy", "catchme.eval.errors"},
    "catchme.eval.sim": {"catchme.policy", "catchme.eval.errors", "catchme.eval.registry", "catchme.eval.sources"},
    "catchme.eval.harness": {"catchme.policy", "catchme.mpc", "catchme.codegen", "catchme.eval.errors",
                             "catchme.eval.registry", "catchme.eval.sources", "catchme.eval.sim"},
    "catchme.eval.studies": {"catchme.policy", "catchme.mpc", "catchme.codegen", "catchme.eval.errors",
                             "catchme.eval.registry", "catchme.eval.sources", "catchme.eval.sim",
                             "catchme.eval.harness", "catchme.eval.data"},
    "catchme.eval.cli": {"catchme"},  # the top floor: anything
    "catchme.eval": set(),
    "catchme": set(),
}


def _room(m: str) -> str:
    return max((k for k in ALLOWED if m == k or m.startswith(k + ".")), key=len)


@pytest.mark.parametrize("module", MODULES)
def test_arrows_run_one_way(module):
    room = _room(module)
    allowed = ALLOWED[room]
    bad = sorted(i for i in _imports(module)
                 if _room(i) != room and not any(i == a or i.startswith(a + ".") for a in allowed))
    assert not bad, f"{module} ({room}) imports {bad}"


@pytest.mark.slow
def test_nothing_of_ours_imports_bare_top_level_names():
    """Only ``catchme.*``: the old top-level names (policy, mpc, codegen, eval)
    are other projects' on the package index."""
    bad = []
    files = [f for r in (*ROOMS, "tests", "scripts") for f in (REPO / r).rglob("*.py")]
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                     else [])
            bad += [f"{f.relative_to(REPO)}: {n}" for n in names if n.split(".")[0] in ROOMS]
    assert not bad


def test_the_package_never_imports_the_tests():
    pat = re.compile(r"^\s*(from|import)\s+(tests\b|thesis_c\b|test_\w+|plugin_\w+|killresume\b)", re.M)
    bad = [str(f.relative_to(REPO)) for r in ROOMS for f in (REPO / r).rglob("*.py") if pat.search(f.read_text())]
    assert not bad


def test_no_sys_path_edits():
    pat = re.compile(r"sys\.path\s*(\.insert|\.append|\[|\+=|=)")
    files = [f for r in (*ROOMS, "tests") for f in (REPO / r).rglob("*.py")] + list((REPO / "scripts").iterdir())
    bad = [str(f.relative_to(REPO)) for f in files if f.is_file() and pat.search(f.read_text(errors="replace"))]
    assert not bad


@pytest.mark.slow
def test_the_wheel_has_one_top_level_name(tmp_path):
    src = tmp_path / "src"  # a copy: building writes build/ and *.egg-info beside the sources
    for d in ROOMS:
        shutil.copytree(REPO / d, src / d, ignore=shutil.ignore_patterns("__pycache__"))
    for f in ("__init__.py", "pyproject.toml", "README.md"):
        shutil.copy(REPO / f, src / f)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(src)],
                   check=True, capture_output=True)
    (wheel,) = tmp_path.glob("catchme-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {n.split("/")[0] for n in names} == {"catchme", wheel.name.split("-")[0] + "-" +
                                                wheel.name.split("-")[1] + ".dist-info"}
    for must in ("catchme/__init__.py", "catchme/policy/heuristic.py", "catchme/eval/cli/__init__.py",
                 "catchme/eval/scenarios/open-space.toml", "catchme/eval/sim/calibration.toml",
                 "catchme/codegen/c/step/catchme_step.c"):
        assert must in names
    assert not [n for n in names if n.startswith(("catchme/tests/", "catchme/docs/", "catchme/scripts/"))]


@pytest.mark.slow
def test_packages_named_policy_and_mpc_beside_catchme_break_neither(tmp_path):
    """Another project's ``policy`` and ``mpc`` on the path first: both import
    as themselves, and catchme's rooms as catchme's."""
    for name in ("policy", "mpc", "eval"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(f"WHO = 'other {name}'\n")
    code = ("import policy, mpc, eval as ev; import catchme.policy, catchme.mpc, catchme.eval.cli; "
            "assert policy.WHO == 'other policy' and mpc.WHO == 'other mpc' and ev.WHO == 'other eval'; "
            "assert hasattr(catchme.policy, 'HeuristicPolicy') and hasattr(catchme.mpc, 'MpcPolicy'); "
            "print('ok')")
    path = os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH", "")) if p)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                       env={**os.environ, "PYTHONPATH": path})
    assert r.stdout.strip() == "ok", r.stderr


def test_tests_are_not_scripts():
    """What prints a doc's figures is a study (python -m catchme.eval.studies.X), not a test file."""
    bad = [f.name for f in (REPO / "tests").glob("*.py") if re.search(r'^if __name__ == "__main__"', f.read_text(), re.M)]
    assert not bad
