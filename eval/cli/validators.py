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
import tempfile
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


def at_most(kind, limit: float, why: str):
    """``kind`` (:func:`positive_int`, :func:`positive_float`, ...) with an upper
    limit: a value above ``limit`` is refused, saying ``why`` the limit is there.

    Parameters
    ----------
    kind : callable
        The validator of the value's type and lower bound.
    limit : float
        The largest value accepted.
    why : str
        What the limit protects (shown after the value), e.g. "a full
        reproduction runs 100 per cell".

    Returns
    -------
    callable
        A validator for ``type=``.
    """
    def check(text: str):
        x = kind(text)
        if x > limit:
            raise argparse.ArgumentTypeError(f"{text} is above the limit {limit:g} ({why}); give at most {limit:g}")
        return x

    check.__name__ = kind.__name__  # argparse names the type by it
    return check


#: Longest simulated episode a command accepts (s): a scenario file's ``duration`` has the same bound.
MAX_DURATION = 3600.0
#: Most local worker processes.
MAX_WORKERS = 1024


def duration(text: str) -> float:
    """A simulated duration in seconds: > 0 and at most :data:`MAX_DURATION`."""
    return at_most(positive_float, MAX_DURATION, "an hour of simulated flight, as in a scenario file")(text)


def workers(text: str) -> int:
    """A number of local worker processes: >= 1 and at most :data:`MAX_WORKERS`."""
    return at_most(positive_int, MAX_WORKERS, "local processes on one machine")(text)


def out_dir(text: str) -> Path:
    """A folder to write into: missing (it will be made) or an existing writable folder.

    Checks without leaving anything behind, so a rejected value leaves the
    file system as it was: the path must not be a file, and its nearest
    existing ancestor must be a folder where a file can be made (tried with a
    temporary folder, removed at once: permission bits do not bind root, and
    /proc or a read-only mount say so only when tried).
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
    if not os.access(probe, os.W_OK | os.X_OK) or not _can_create(probe):
        raise argparse.ArgumentTypeError(f"{probe} is not writable; give a folder you can write to")
    return p


def _can_create(folder: Path) -> bool:
    """Whether a folder can be made in ``folder`` (one is made and removed)."""
    try:
        tempfile.TemporaryDirectory(prefix=".catchme-probe-", dir=folder).cleanup()
    except OSError:
        return False
    return True


def out_file(text: str) -> Path:
    """A file to write: not a folder, and its folder exists or can be made and is writable."""
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder; give a file path")
    if p.exists() and not os.access(p, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text} is not writable")
    out_dir(str(p.parent) if str(p.parent) else ".")
    return p
