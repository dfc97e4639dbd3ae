"""catchme.eval.studies.wall_anatomy: the last decision before a crash on
hand-made diagnostics, and the room against the logs."""
from types import SimpleNamespace

import numpy as np
import pytest

from catchme.eval.data import flights as F
from catchme.eval.studies import wall_anatomy as W

needs_data = pytest.mark.skipif(F.data_root() is None, reason="the thesis's Vicon logs are absent "
                                "(shared/data/thesis-flights or CATCHME_SHARED)")


def _diag(seg, choice, poc_seg=0.9):
    sm = np.full(32, 0.5)
    if seg is not None:
        sm[seg] = poc_seg
    return {"segment": seg, "min_segment": choice, "smoothed": sm}


@pytest.mark.parametrize("diags, kept, frames", [
    ([_diag(3, 3), _diag(3, 8), _diag(3, 8, 0.99)], True, 2),    # kept twice in a row
    ([_diag(3, 8), _diag(5, 5)], False, 0),                      # the last flew its choice
    ([_diag(3, 8), _diag(None, 8), _diag(None, 8)], True, 1),    # idle frames after it skipped
])
def test_last_decision(diags, kept, frames):
    tr = SimpleNamespace(diagnostics=diags, frame_t=np.arange(len(diags)) / 15.0)
    d = W.last_decision(tr)
    assert d["kept"] is kept and d["kept_frames"] == frames


def test_no_decision_is_none():
    tr = SimpleNamespace(diagnostics=[_diag(None, None)], frame_t=np.zeros(1))
    assert W.last_decision(tr) is None


def test_crash_row_corner_and_person():
    tr = SimpleNamespace(crash_point=(6.9, 6.5), flight_time=12.34, diagnostics=[_diag(2, 9)],
                         frame_t=np.zeros(1), people=np.array([[[5.9, 6.5]]]),
                         pose=np.array([[6.9, 6.5, 0.7, 0, 0, 0]]))
    r = W.crash_row(tr, (0.0, 0.0, 7.0, 7.0), run=4)
    assert r["run"] == 4 and r["corner_m"] == pytest.approx(np.hypot(0.1, 0.5))
    assert r["person_m"] == pytest.approx(1.0) and r["kept"]


def test_open_space_room_allowance():
    # 7 x 7 m room, start at its centre, drone radius 0.07 m
    assert W.room_allowance("open-space") == pytest.approx({"-x": 3.43, "+x": 3.43, "-y": 3.43, "+y": 3.43})


@needs_data
def test_general1_flew_past_the_simulated_wall():
    ex = {e["log"]: e for e in W.excursions(W.LOG_GROUPS["open-space"])}
    assert set(ex) == {"general1", "test1", "test2"}
    assert ex["general1"]["-y"] > W.room_allowance("open-space")["-y"]
