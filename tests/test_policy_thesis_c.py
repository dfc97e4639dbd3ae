"""Differential test: the as-flown Python stages against the thesis author's C app.

The C app (shared/reference/thesis-code/c-app) is compiled for the host at test
time with stub headers written by tests/thesis_c.py (nothing of it is copied into
the project) and called through ctypes. The tests skip with a message when the
shared folder or gcc is absent; CI has gcc, so they run there whenever shared/ is
present. docs/perception.md "Differential test against the C app" lists every
expected difference; each one is a named, counted case here, never a looser
tolerance.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests import thesis_c as T

pytestmark = pytest.mark.skipif(T.skip_reason() is not None, reason=T.skip_reason() or "")


@pytest.fixture(scope="module")
def capp(tmp_path_factory):
    return T.ThesisC(T.build(tmp_path_factory.mktemp("thesis_c")))


# --- the harness itself: hand-computed values of the app's rules ----------------

@pytest.mark.parametrize("fn, d, expected", [
    ("distance2PoC4", 1.0, 0.75),  # 1 - d^2/4
    ("distance2PoC4", 2.0, 0.0),  # d <= 2 still inside: 1 - 4/4
    ("distance2PoC4", 2.01, 0.0),
    ("distance2PoC9", 1.0, 1.05 - 0.111111),  # with the app's 0.05 offset
    ("distance2PoC9", 0.1, 1.0),  # the offset is capped at 1
    ("distance2PoC9", 2.5, 1.05 - 0.111111 * 6.25),
    ("distance2PoC9", 2.51, 0.0),
])
def test_poc_curves(capp, fn, d, expected):
    assert getattr(capp.lib, fn)(d) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("area, degree", [(0, -5), (1, 5), (16, 174), (31, 343)])
def test_segment_direction_truncates(capp, area, degree):
    assert capp.lib.convert_area_in_degree(area) == degree  # (int)(11.25 a - 5.625)


def test_queue_pairs_two_apart_and_skips_big_steps(capp):
    # Entries 1.0, 1.1, ..., 2.9: the app pairs each slot with the one two ahead
    # (circularly): 18 steps of 0.2 count, the two wrap pairs (1.8 m) do not.
    q = 1.0 + 0.1 * np.arange(20)
    assert capp.mean_speed(q) == pytest.approx(18 * 0.2 / (19 * 0.05), rel=1e-5)


@pytest.mark.parametrize("block, size, row, col, is_object, label", [
    ((slice(2, 5), slice(2, 5)), 9, 3, 3, True, T.LABEL_OBJECT),
    ((slice(2, 4), slice(2, 4)), 4, 3, 3, False, T.LABEL_SIZE),  # size must exceed 4
    ((slice(5, 8), slice(2, 5)), 9, 6, 3, True, T.LABEL_OBJECT),
    # The floor: rows 6-7 reach the last row (centre 7); no column holds 3
    # zones, so the column run defaults to 0..7 (centre 3).
    ((slice(6, 8), slice(0, 8)), 16, 7, 3, False, T.LABEL_CEILING_OR_GROUND),
])
def test_objects_on_blocks(capp, block, size, row, col, is_object, label):
    f = np.full((8, 8), np.nan)
    f[block] = 1.0
    out = capp.objects(f)
    assert out["size"] == size and out["mask"].sum() == size
    assert (out["center_row"], out["center_col"]) == (row, col)
    assert out["is_object"] is is_object
    assert out["label"] == label


def test_poc_histogram_hand_computed(capp):
    # Front driver row 3 (the app's "column" 3, +3 deg -> segment 0) at 0.5 m,
    # everything else 2.5 m (PoC 0): segment 0 averages rows 2 (10 deg) and 3.
    fr = np.full((4, 8, 8), 2.5)
    fr[0, 3, :] = 0.5
    raw, smoothed = capp.poc(fr, None)
    assert raw[0] == pytest.approx(0.9375 / 2)
    assert list(np.flatnonzero(raw == -1)) == [3, 4, 5, 11, 12, 13, 19, 20, 21, 27, 28, 29]
    # (x + 2 max over segments k-4..k+3) / 3
    assert smoothed[0] == pytest.approx(0.46875)
    assert smoothed[1] == smoothed[2] == smoothed[30] == smoothed[31] == pytest.approx(0.3125)
    assert smoothed[6] == 0.0  # segment 6's window is 2..9: segment 2 is 0 here
