"""What produced a result: code version, library versions, settings hash."""
from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import platform
import subprocess
from pathlib import Path


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``git describe --always --dirty`` of the source tree, else the package version."""
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty", "--tags"],
                             capture_output=True, text=True, timeout=10, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        try:
            return "catchme-" + importlib.metadata.version("catchme")
        except importlib.metadata.PackageNotFoundError:
            return "unknown"


def library_versions() -> dict:
    """Versions of the interpreter and of the libraries that shape results."""
    out = {"python": platform.python_version()}
    for name in ("catchme", "numpy", "scipy", "statsmodels", "pyarrow", "dask", "distributed"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


def settings_hash(*parts) -> str:
    """Short SHA-256 of the canonical JSON of ``parts`` (dicts, strings, numbers)."""
    text = json.dumps(parts, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
