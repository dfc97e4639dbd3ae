"""Leave one group out (catchme.eval.studies.group_holdout)."""
import math

import pytest

from catchme.eval.studies import group_holdout as gh


def _run(peak, s_peak, brake, stop_offset=0.0, ramp=1.0):
    return {"peak": peak, "s_peak": s_peak, "brake_time": brake, "stop_offset": stop_offset, "ramp_time": ramp}


def test_each_direction_has_in_and_out_of_sample_rows():
    stats = {"a1": ("stop", _run(1.5, -1.8, 1.0)), "a2": ("stop", _run(1.6, -1.7, 1.1)),
             "t1": ("through", _run(1.4, -1.4, 3.4)), "t2": ("through", _run(1.5, -1.5, 3.5))}
    rows = gh.approach_rows(stats)
    assert len(rows) == 2 * 2 * len(gh.APPROACH_KEYS)
    kinds = {(r["fit"], r["checked"], r["sample"]) for r in rows}
    assert kinds == {("avoid-stop", "avoid-stop", "in-sample"), ("avoid-stop", "avoid-through", "out-of-sample"),
                     ("avoid-through", "avoid-through", "in-sample"), ("avoid-through", "avoid-stop", "out-of-sample")}
    # The stop walker's braking (about 1 s) does not hold for the through runs (3.4-3.5 s).
    [r] = [r for r in rows if r["fit"] == "avoid-stop" and r["checked"] == "avoid-through"
           and r["statistic"] == "brake_time"]
    assert gh.rel_error(r["real"], r["simulated"]) > 0.5


def test_options_follow_the_fit_rule():
    runs = [_run(1.5, -1.8, 1.0, 0.1), _run(1.6, -1.6, 1.2, 0.3)]
    o = gh.approach_options(runs, "stop")
    assert o == {"ramp_time": 1.0, "peak_margin": 1.7, "brake_time": 1.1, "stop_offset": 0.2}
    assert "stop_offset" not in gh.approach_options(runs, "through")


@pytest.mark.parametrize("real, sim, want", [(2.0, 3.0, 0.5), (0.0, 1.0, math.nan), (math.nan, 1.0, math.nan)])
def test_rel_error(real, sim, want):
    got = gh.rel_error(real, sim)
    assert (math.isnan(got) and math.isnan(want)) or got == pytest.approx(want)


def test_focus_needs_two_logs():
    with pytest.raises(ValueError, match="two logs"):
        gh.focus_rows([])
