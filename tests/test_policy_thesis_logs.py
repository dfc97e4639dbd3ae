"""Real-data fixture: the centre-column rule against the Python controller's
focus logs (shared/data/thesis-flights/logs FocusObjects.csv and
FocusCenterCols.csv; plotstorage-* is a second, shorter session).

Each FocusObjects row is a binary cluster mask over the 64 zones (index
8 * row + col) from the Python focus stage (python-controller/focus.py
fastObjectDetection, cluster margin 0.5 m), each FocusCenterCols row the centre
column it computed (getCenterCol). The masks are given, so this tests the
centre rule alone. The Python controller's reading is the C app's
(c-app/objects.c getCenter): the first contiguous run of columns with more
than two zones, rounded outward; ``clustering.center_rule = FIRST_RUN`` with
``clustering.center_min_zones = 3``, as in ``HeuristicSettings.as_flown()``.

The shared folder is found by tests/thesis_c.py ``shared_root`` (``$CATCHME_SHARED``
or ``<repo>/../shared``); without the logs the tests skip.
"""
from __future__ import annotations

import numpy as np
import pytest

from catchme.policy.clustering import center_index
from catchme.policy.settings import CenterRule, HeuristicSettings
from tests import thesis_c as T

PAIRS = [("FocusObjects.csv", "FocusCenterCols.csv"),
         ("plotstorage-FocusObjects.csv", "plotstorage-FocusCenterCols.csv")]


def logs_dir():
    root = T.shared_root()
    d = None if root is None else root / "data" / "thesis-flights" / "logs"
    return d if d is not None and all((d / f).is_file() for p in PAIRS for f in p) else None


pytestmark = pytest.mark.skipif(
    logs_dir() is None,
    reason="thesis flight logs not found: set CATCHME_SHARED to the shared folder holding "
           "data/thesis-flights/logs (FocusObjects.csv, FocusCenterCols.csv)")


def load(objects: str, cols: str) -> tuple[np.ndarray, np.ndarray]:
    """Masks (n, 8, 8) of bool and logged centre columns (n,)."""
    d = logs_dir()
    masks = np.loadtxt(d / objects, delimiter=",", skiprows=1)[:, 1:]
    centre = np.loadtxt(d / cols, delimiter=",", skiprows=1)[:, 1]
    assert masks.shape[1] == 64 and len(masks) == len(centre)
    assert set(np.unique(masks)) <= {0.0, 1.0}
    return masks.reshape(-1, 8, 8).astype(bool), centre.astype(int)


def agreement(masks, centre, settings) -> float:
    pred = np.array([center_index(m.sum(axis=0), settings) for m in masks])
    return float((pred == centre).mean())


@pytest.mark.parametrize("objects, cols", PAIRS)
def test_as_flown_centre_rule_reproduces_the_logged_centre_columns(objects, cols):
    masks, centre = load(objects, cols)
    assert len(masks) > 1000
    assert agreement(masks, centre, HeuristicSettings.as_flown()) >= 0.99


@pytest.mark.parametrize("objects, cols", PAIRS)
def test_the_prose_reading_does_not(objects, cols):
    # The fixture tells the readings apart: the as-written span rule (first to
    # last column of two zones) misses about a tenth of the rows.
    masks, centre = load(objects, cols)
    span = HeuristicSettings.as_written(clustering={"center_rule": CenterRule.SPAN})
    assert agreement(masks, centre, span) < 0.95


if __name__ == "__main__":  # python3 -m tests.test_policy_thesis_logs: the measured agreements
    if logs_dir() is None:
        raise SystemExit("thesis flight logs not found (set CATCHME_SHARED)")
    for objects, cols in PAIRS:
        masks, centre = load(objects, cols)
        print(f"{objects}: {len(masks)} rows; as_flown {agreement(masks, centre, HeuristicSettings.as_flown()):.4f}, "
              f"as_written {agreement(masks, centre, HeuristicSettings.as_written()):.4f}")
