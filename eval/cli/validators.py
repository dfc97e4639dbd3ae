"""argparse ``type=`` validators shared by the ``catchme`` commands.

Each raises :class:`argparse.ArgumentTypeError`, so a bad value gives
argparse's usage line, one line ``catchme CMD: error: argument --opt: ...``
and exit code 2, before any work starts. Standard library only: command
modules import this at their top level and ``catchme --help`` must stay fast.
"""
from __future__ import annotations

import argparse
import math
import os
from pathlib import Path


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


def _float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return x


def positive_int(text: str) -> int:
    """A whole number >= 1 (runs, workers, iterations)."""
    n = _int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} is not positive; give a whole number >= 1")
    return n


def nonneg_int(text: str) -> int:
    """A whole number >= 0 (seeds, counts that may be zero)."""
    n = _int(text)
    if n < 0:
        raise argparse.ArgumentTypeError(f"{n} is negative; give a whole number >= 0")
    return n


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, speeds)."""
    x = _float(text)
    if x <= 0:
        raise argparse.ArgumentTypeError(f"{x:g} is not positive; give a number > 0")
    return x


def nonneg_float(text: str) -> float:
    """A finite number >= 0 (tolerances)."""
    x = _float(text)
    if x < 0:
        raise argparse.ArgumentTypeError(f"{x:g} is negative; give a number >= 0")
    return x


def out_dir(text: str) -> Path:
    """A folder to write into: missing (it will be made) or an existing writable folder.

    Checks only what can be told without creating anything, so a rejected
    value leaves the file system untouched: the path must not be a file, and
    its nearest existing ancestor must be a writable folder.
    """
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder; give a folder path")
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise argparse.ArgumentTypeError(f"{probe} is a file, so {text} cannot be made; give a folder path")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{probe} is not writable; give a folder you can write to")
    return p


def out_file(text: str) -> Path:
    """A file to write: not a folder, and its folder exists or can be made and is writable."""
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder; give a file path")
    if p.exists() and not os.access(p, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text} is not writable")
    out_dir(str(p.parent) if str(p.parent) else ".")
    return p
