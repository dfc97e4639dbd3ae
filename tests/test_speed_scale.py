"""catchme.eval.studies.speed_scale: the leave-one-out rule, and the committed
chase-log factor against the logs."""
import numpy as np
import pytest

from catchme.eval.data import flights as F
from catchme.eval.harness.protocols import CHASE_SPEED_FACTOR, PROTOCOLS
from catchme.eval.studies import speed_scale as S

needs_data = pytest.mark.skipif(F.data_root() is None, reason="the thesis's Vicon logs are absent "
                                "(shared/data/thesis-flights or CATCHME_SHARED)")


def test_leave_one_out_uses_the_others_median():
    rows = [{"log": "a", "script": 1.0, "logged": 0.5, "ratio": 0.5},
            {"log": "b", "script": 2.0, "logged": 0.8, "ratio": 0.4},
            {"log": "c", "script": 1.0, "logged": 0.6, "ratio": 0.6}]
    out = {r["log"]: r for r in S.leave_one_out(rows)}
    assert out["a"]["others_ratio"] == pytest.approx(0.5) and out["a"]["error"] == pytest.approx(0.0)
    assert out["b"]["predicted"] == pytest.approx(2.0 * 0.55)


def test_cage_chase_scale_cell():
    cell = PROTOCOLS["cage"].extra_cells["chase-scale"]
    assert cell["pursuer_speed"] == round(2.5 * CHASE_SPEED_FACTOR, 2)
    assert cell["pursuer_peak_speed"] == round(3.0 * CHASE_SPEED_FACTOR, 2)


@needs_data
def test_chase_speed_factor_is_the_logs_median():
    rows = [S.log_speeds(n) for n in S.LOGS]
    assert np.median([r["ratio"] for r in rows]) == pytest.approx(CHASE_SPEED_FACTOR, abs=5e-4)
    # the longer a log, the farther apart its samples and the larger the script's bias
    by_len = sorted(rows, key=lambda r: r["length"])
    assert by_len[0]["ratio"] > by_len[-1]["ratio"]
