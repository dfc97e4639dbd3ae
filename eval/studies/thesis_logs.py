"""The centre-column rule against the Python controller's focus logs
(shared/data/thesis-flights/logs FocusObjects.csv and FocusCenterCols.csv;
plotstorage-* is a second, shorter session): the agreements of
docs/perception.md, checked by tests/test_policy_thesis_logs.py::

    python -m catchme.eval.studies.thesis_logs

Each FocusObjects row is a binary cluster mask over the 64 zones (index
8 * row + col) from the Python focus stage (python-controller/focus.py
fastObjectDetection, cluster margin 0.5 m), each FocusCenterCols row the centre
column it computed (getCenterCol). The masks are given, so this measures the
centre rule alone. The shared folder is ``$CATCHME_SHARED``, else
``<repo>/../shared`` (``catchme.eval.data.shared_root``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from catchme.eval.data import shared_root
from catchme.policy.clustering import center_index
from catchme.policy.settings import HeuristicSettings

#: (masks, centre columns) file pairs of the two sessions.
PAIRS = [("FocusObjects.csv", "FocusCenterCols.csv"),
         ("plotstorage-FocusObjects.csv", "plotstorage-FocusCenterCols.csv")]


def logs_dir() -> Path | None:
    """``<shared>/data/thesis-flights/logs`` if it holds every file of ``PAIRS``, else None."""
    d = shared_root() / "data" / "thesis-flights" / "logs"
    return d if all((d / f).is_file() for p in PAIRS for f in p) else None


def load(objects: str, cols: str) -> tuple[np.ndarray, np.ndarray]:
    """One session's masks and logged centre columns.

    Parameters
    ----------
    objects, cols : str
        File names in ``logs_dir()`` (a pair of ``PAIRS``).

    Returns
    -------
    masks : numpy.ndarray
        (n, 8, 8) of bool.
    centre : numpy.ndarray
        (n,) of int, the logged centre columns.
    """
    d = logs_dir()
    masks = np.loadtxt(d / objects, delimiter=",", skiprows=1)[:, 1:]
    centre = np.loadtxt(d / cols, delimiter=",", skiprows=1)[:, 1]
    assert masks.shape[1] == 64 and len(masks) == len(centre)
    assert set(np.unique(masks)) <= {0.0, 1.0}
    return masks.reshape(-1, 8, 8).astype(bool), centre.astype(int)


def agreement(masks, centre, settings: HeuristicSettings) -> float:
    """The fraction of rows whose centre column ``center_index`` reproduces.

    Parameters
    ----------
    masks : numpy.ndarray
        (n, 8, 8) of bool, as ``load`` gives.
    centre : numpy.ndarray
        (n,) logged centre columns.
    settings : HeuristicSettings
        The centre rule's settings (``center_rule``, ``center_min_zones``).

    Returns
    -------
    float
    """
    pred = np.array([center_index(m.sum(axis=0), settings) for m in masks])
    return float((pred == centre).mean())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.thesis_logs",
                                 description="The centre-column rule against the Python controller's focus logs.")
    ap.parse_args(argv)
    if logs_dir() is None:
        print("thesis flight logs not found (set CATCHME_SHARED)", file=sys.stderr)
        return 1
    for objects, cols in PAIRS:
        masks, centre = load(objects, cols)
        print(f"{objects}: {len(masks)} rows; as_flown {agreement(masks, centre, HeuristicSettings.as_flown()):.4f}, "
              f"as_written {agreement(masks, centre, HeuristicSettings.as_written()):.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
