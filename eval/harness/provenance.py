"""What produced a result: the exact source tree, library versions, hashes.

Two names for code:

- :func:`code_version`: ``git describe --always --dirty`` and, for a dirty
  tree, a digest of the uncommitted changes (``3471e32-dirty.9f2c01aa``), so
  two different dirty trees never share a name;
- :func:`source_digest`: a SHA-256 over the bytes of the files a run depends
  on. This, not the git name, decides whether a stored row may be reused.

Which files a run depends on: :func:`catchme.eval.sources.executed_files`.
"""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import platform
import subprocess
from pathlib import Path

from catchme.eval.sources import ROOT
#: File kinds that are source in a package directory (C and TOML included:
#: codegen's C templates and the shipped scenarios change results too).
SOURCE_SUFFIXES = (".py", ".c", ".h", ".ld", ".toml", ".json")


def _git(*args: str) -> str:
    out = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, timeout=10, check=True)
    return out.stdout.decode(errors="replace")


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """The exact name of the source tree (see module docstring); else the package version."""
    try:
        name = _git("describe", "--always", "--dirty", "--tags").strip()
        if name.endswith("-dirty"):
            h = hashlib.sha256(_git("diff", "HEAD", "--binary").encode())
            for f in sorted(_git("ls-files", "--others", "--exclude-standard").split("\n")):
                p = ROOT / f
                if f and p.is_file():
                    h.update(f.encode() + b"\0" + p.read_bytes())
            name += "." + h.hexdigest()[:8]
        return name
    except (OSError, subprocess.SubprocessError):
        try:
            return "catchme-" + importlib.metadata.version("catchme")
        except importlib.metadata.PackageNotFoundError:
            return "unknown"


def library_versions() -> dict:
    """Versions of the interpreter and of the libraries that shape results."""
    out = {"python": platform.python_version()}
    for name in ("catchme", "numpy", "scipy", "statsmodels", "pyarrow", "dask", "distributed",
                 "casadi", "osqp"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def settings_hash(*parts) -> str:
    """Short SHA-256 of the canonical JSON of ``parts`` (dicts, strings, numbers)."""
    text = json.dumps(parts, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def package_files(path) -> list[Path]:
    """Source files under a package directory (or the file itself), sorted."""
    p = Path(path)
    if p.is_file():
        return [p]
    return sorted(f for f in p.rglob("*") if f.is_file() and f.suffix in SOURCE_SUFFIXES
                  and "__pycache__" not in f.parts)


@functools.lru_cache(maxsize=None)
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def source_digest(files) -> str:
    """SHA-256 over the names (relative to the repository when inside it) and
    bytes of ``files``; order-independent, duplicates counted once."""
    h = hashlib.sha256()
    for f in sorted({Path(f).resolve() for f in files}):
        st = f.stat()
        try:
            name = str(f.relative_to(ROOT))
        except ValueError:
            name = f.name
        h.update(name.encode() + b"\0" + _file_digest(str(f), st.st_mtime_ns, st.st_size).encode())
    return h.hexdigest()[:16]

