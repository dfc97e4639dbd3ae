"""Which source files a piece of code executes: the key of a stored result.

:func:`executed_files` is the import closure of the modules a run starts from
(the episode hook, the policy's modules, the people's behaviours), read from
the import statements of our sources (those inside functions too, so a lazy
import counts), each module's parent packages included, plus the data files
beside them. A study or a report that no run imports is outside every row's
key; everything a run imports is inside it. Registries name what they hold by
``"module:Attr"`` strings, so a registry does not pull in all it names.
Importing this module is cheap (standard library only).
"""
from __future__ import annotations

import ast
import functools
import importlib
import sys
import types
from pathlib import Path

#: The repository's root: the package ``catchme`` (pyproject.toml package-dir).
ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "catchme"


#: Files beside an executed module that it reads (the frozen calibration, shipped settings).
DATA_SUFFIXES = (".toml", ".json")


def module_file(name: str) -> Path | None:
    """The source file of our module ``name`` (``catchme.eval.sim.world``), or
    None for a module that is not ours or does not exist."""
    parts = name.split(".")
    if parts[0] != PACKAGE:
        return None
    base = ROOT.joinpath(*parts[1:])
    for f in (base / "__init__.py", base.with_suffix(".py")):
        if f.is_file():
            return f
    return None


@functools.lru_cache(maxsize=None)
def _imported(name: str, path: str, mtime_ns: int) -> tuple[str, ...]:
    """Our modules that ``name``'s import statements name, anywhere in the file."""
    tree = ast.parse(Path(path).read_text(), path)
    is_pkg = Path(path).name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name if is_pkg else name.rpartition(".")[0]
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            subs = [f"{mod}.{a.name}" for a in node.names if module_file(f"{mod}.{a.name}") is not None]
            if len(subs) < len(node.names):  # a name of the module itself, not only its submodules
                out.append(mod)
            out += subs
    return tuple(m for m in dict.fromkeys(out) if module_file(m) is not None)


def executed_modules(roots) -> list[str]:
    """Our modules a run starting from ``roots`` executes: their import
    closure, each module's parent packages included (importing
    ``catchme.eval.sim.world`` runs ``catchme/eval/sim/__init__.py``)."""
    seen: set[str] = set()
    todo = [str(r) for r in roots]
    while todo:
        name = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            mod = ".".join(parts[:i])
            f = module_file(mod)
            if mod in seen or f is None:
                continue
            seen.add(mod)
            todo += _imported(mod, str(f), f.stat().st_mtime_ns)
    return sorted(seen)


def _stamp(paths) -> tuple:
    """The modification times and sizes of ``paths`` (files and the folders
    they are in: a file added or removed changes its folder's), to know
    whether a walk still holds."""
    out = []
    for p in paths:
        try:
            st = p.stat()
            out.append((st.st_mtime_ns, st.st_size))
        except OSError:
            out.append(None)
    return tuple(out)


#: (root, roots) -> (files, the paths watched, their stamps): a sweep asks once per cell
_WALKS: dict = {}


def executed_files(roots) -> list[Path]:
    """The source files of :func:`executed_modules` and the data files
    (:data:`DATA_SUFFIXES`) in their folders, sorted.

    The walk is remembered per ``roots`` and reused only while no file it
    found and no folder they are in has changed since (their modification
    times), so an edit between two sweeps of one session is always seen."""
    key = (str(ROOT),) + tuple(str(r) for r in roots)
    hit = _WALKS.get(key)
    if hit is not None and _stamp(hit[1]) == hit[2]:
        return list(hit[0])
    files = {module_file(m) for m in executed_modules(roots)}
    folders = {f.parent for f in files}
    for folder in folders - {ROOT}:  # the root holds pyproject.toml, not run data
        files.update(p for p in folder.iterdir() if p.suffix in DATA_SUFFIXES and p.is_file())
    out = sorted(files)
    watched = tuple(out) + tuple(sorted(folders))
    _WALKS[key] = (tuple(out), watched, _stamp(watched))
    return out


def source_files(obj) -> list:
    """The ``.py`` files of the top-level package that defines ``obj``, sorted
    (for a module of ours, :func:`executed_files` of it).

    Parameters
    ----------
    obj : module, class or function
        Anything with ``__module__`` or a module itself.

    Returns
    -------
    list of pathlib.Path
        Every ``.py`` file under the top-level package's folder(s), or the one
        file of a top-level module; empty for built-ins. Hashing them tells
        whether a plug-in's code changed.
    """
    name = obj.__name__ if isinstance(obj, types.ModuleType) else getattr(obj, "__module__", None)
    if not name:
        return []
    if module_file(name) is not None:  # ours: what it executes, not the whole repository
        return executed_files([name])
    top = name.split(".")[0]
    mod = sys.modules.get(top) or importlib.import_module(top)
    paths = getattr(mod, "__path__", None)
    if paths is None:
        f = getattr(mod, "__file__", None)
        return [Path(f).resolve()] if f and f.endswith(".py") else []
    files = {p.resolve() for d in paths for p in Path(d).rglob("*.py")}
    return sorted(files)
