"""Per-run seeds from one master seed (common random numbers).

Every run is addressed by ``(protocol, cell, run_index)``. Its seed comes from
``numpy.random.SeedSequence(master_seed, spawn_key=(...))``, the same
construction ``SeedSequence.spawn`` uses, but addressed by name instead of by
spawn order. So a run's seed does not depend on the policy (every policy meets
identical conditions: paired comparisons), nor on which other cells or how many
runs are in the sweep, nor on execution order.
"""
from __future__ import annotations

import hashlib

import numpy as np

from .protocols import Cell


def _name_words(name: str) -> tuple[int, int]:
    """Two stable 32-bit words from a name (Python's ``hash`` is salted)."""
    digest = hashlib.sha256(name.encode("utf-8")).digest()
    return int.from_bytes(digest[:4], "little"), int.from_bytes(digest[4:8], "little")


def seed_sequence(master_seed: int, protocol: str, cell: str, run_index: int) -> np.random.SeedSequence:
    """The seed sequence of one run.

    Parameters
    ----------
    master_seed : int
        The sweep's master seed (non-negative).
    protocol, cell : str
        Protocol and cell ids; the policy is deliberately not an input.
    run_index : int
        Run number within the cell, from 0.

    Returns
    -------
    numpy.random.SeedSequence
    """
    if run_index < 0:
        raise ValueError("run_index must be non-negative")
    key = (*_name_words(protocol), *_name_words(cell), int(run_index))
    return np.random.SeedSequence(int(master_seed), spawn_key=key)


def run_seed(master_seed: int, cell: Cell, run_index: int) -> int:
    """The integer seed of one run (63 bits, fits a signed int64 column).

    Pass it to ``numpy.random.default_rng(seed)`` inside the episode.
    """
    words = seed_sequence(master_seed, cell.protocol, cell.cell, run_index).generate_state(2, np.uint32)
    return int(((int(words[0]) << 32) | int(words[1])) & ((1 << 63) - 1))
