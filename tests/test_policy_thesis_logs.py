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

The logs are found and read by ``catchme.eval.studies.thesis_logs``, which
prints the agreements (``python -m catchme.eval.studies.thesis_logs``); without
the logs the tests skip.
"""
from __future__ import annotations

import pytest

from catchme.eval.studies.thesis_logs import PAIRS, agreement, load, logs_dir
from catchme.policy.settings import CenterRule, HeuristicSettings

pytestmark = pytest.mark.skipif(
    logs_dir() is None,
    reason="thesis flight logs not found: set CATCHME_SHARED to the shared folder holding "
           "data/thesis-flights/logs (FocusObjects.csv, FocusCenterCols.csv)")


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

