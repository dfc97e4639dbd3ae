"""Crash-speed statistics say what the runs say: words for separated, all-0,
all-1 and non-monotone data, no number outside the tested speeds, verdicts
that can fail, and the thesis's own runs tested against the simulated curve."""
import itertools
import json
import math
import re

import numpy as np
import pyarrow as pa
import pytest
from scipy import stats as sps

from catchme.eval.harness import SweepSettings, all_cells, run_sweep
from catchme.eval.harness import crashspeed as cs
from catchme.eval.harness.analysis import CONSISTENT, INCONSISTENT, NOT_MEASURED, NOT_TESTABLE, _crash, jsonable, summarise
from catchme.eval.harness.protocols import PROTOCOLS
from catchme.eval.harness.report import _crash_md

SPEEDS = np.round(np.arange(1.0, 3.01, 0.25), 2)  # the thesis cells, 1.00..3.00 m/s


def _rows(crashes, n=5, speeds=SPEEDS):
    """Result rows (as analysis reads them) with ``crashes[i]`` of ``n`` runs crashed at ``speeds[i]``."""
    return [{"cell": f"v{v:.2f}", "params": json.dumps({"approach_speed": float(v)}), "success": j >= k}
            for v, k in zip(speeds, crashes) for j in range(n)]


def _runs(crashes, n=5, speeds=SPEEDS):
    v = np.repeat(speeds[:len(crashes)], n)
    y = np.concatenate([[True] * k + [False] * (n - k) for k in crashes])
    return v, y


def _summary(pid, crashes, n=5, speeds=SPEEDS):
    """The summary as `catchme report` would read it back from summary.json."""
    return json.loads(json.dumps(jsonable(_crash(PROTOCOLS[pid], _rows(crashes, n, speeds), 0.05))))


PATTERNS = [  # name, crashes per cell (5 runs), kind, words that must appear
    ("all 0", [0] * 9, "no crash", "no crash up to 3.00 m/s"),
    ("all 1", [5] * 9, "all crashed", "crashed at every speed from 1.00 m/s"),
    ("separated", [0, 0, 0, 0, 5, 5, 5, 5, 5], "separated",
     "no crash up to 1.75 m/s, a crash in every run from 2.00 m/s"),
    ("quasi", [0, 0, 0, 0, 2, 5, 5, 5, 5], "quasi-separated",
     "no crash up to 1.75 m/s, 2/5 crashed at 2.00 m/s, a crash in every run from 2.25 m/s"),
    ("non-monotone", [0, 5, 5, 5, 0, 0, 0, 0, 0], "not monotone", "crash rate not monotone in speed: 5/5 crashed at"),
    ("falls at the top", [0, 0, 0, 0, 0, 5, 5, 5, 0], "not monotone", "but 0/5 at 3.00 m/s"),
    ("weak and flat", [2, 0, 2, 1, 2, 3, 4, 3, 1], "graded", "mixed outcomes from 1.00 to 3.00 m/s"),
    ("graded", [0, 0, 1, 1, 2, 3, 4, 5, 5], "graded", "no crash up to 1.25 m/s, mixed outcomes from 1.50 to 2.50"),
]


@pytest.mark.slow
@pytest.mark.parametrize("name, crashes, kind, words", PATTERNS, ids=[p[0] for p in PATTERNS])
def test_pattern_in_words(name, crashes, kind, words):
    p = cs.crash_pattern(*_runs(crashes))
    assert p.kind == kind and words in p.words


def _numbers(line):
    """Decimal numbers in a line, not those in a percentage or a p-value."""
    line = re.sub(r"p = [\d.e+-]+", "", line)
    return [float(x) for x in re.findall(r"(?<![\d.])(\d+\.\d+)(?! ?%)", line)]


@pytest.mark.parametrize("name, crashes, kind, words", PATTERNS, ids=[p[0] for p in PATTERNS])
def test_report_has_words_and_no_number_outside_the_tested_speeds(name, crashes, kind, words):
    s = _summary("avoid-stop", crashes)
    md = _crash_md(s)
    assert any(words in line for line in md)
    sim = [line for line in md if line.startswith(("Simulated", "- Speed at", "- Band test"))]
    assert len(sim) >= 2
    for line in sim:
        assert all(1.0 <= x <= 3.0 for x in _numbers(line)), line
    if kind in ("not monotone",):
        assert not any(line.startswith("- Speed at") for line in md)
        assert s["band"]["verdict"] == NOT_TESTABLE
    # the JSON keeps the raw value (None when infinite) beside its status
    for key in ("v50", "v10"):
        f = s[key]
        for x, st in [(f["speed"], f["speed_status"])] + list(zip(f["profile"], f["profile_status"])):
            assert st in (cs.WITHIN, cs.BELOW, cs.ABOVE, cs.UNDEFINED)
            if st == cs.WITHIN:
                assert 1.0 <= x <= 3.0


@pytest.mark.parametrize("crashes, speed_words, status", [
    ([0] * 9, "Speed at 50 % crash probability: above 3.00 m/s", cs.ABOVE),
    ([5] * 9, "Speed at 50 % crash probability: below 1.00 m/s", cs.BELOW),
    ([2, 0, 2, 1, 2, 3, 4, 3, 1], "Speed at 10 % crash probability: below 1.00 m/s", cs.BELOW),
])
def test_out_of_range_estimates_are_words(crashes, speed_words, status):
    s = _summary("avoid-wall", crashes)
    md = "\n".join(_crash_md(s))
    assert speed_words in md
    key = "v10" if "10 %" in speed_words else "v50"
    assert s[key]["speed_status"] == status


def _fit(lo, hi, p=0.5):
    return cs.CrashSpeed(p, (lo + hi) / 2, (math.nan, math.nan), (lo, hi), 0.0, 1.0, False)


@pytest.mark.parametrize("v10, v50, outcome", [
    ((-math.inf, 2.0), (1.5, math.inf), None),  # unbounded both ways: not testable
    ((-2e11, 1.08), (-math.inf, math.inf), None),  # the avoid-wall band
    ((0.9, 2.3), (2.0, 2.4), None),  # meets the range, but only thanks to a clipped lower end
    ((2.0, 2.3), (2.1, 3.5), None),  # ... or a clipped upper end
    ((2.0, 2.3), (2.1, 2.6), False),  # bounded and meets: consistent
    ((0.5, 1.2), (0.8, 1.5), True),  # wholly below, decided by a bounded upper end
    ((2.78, math.inf), (3.0, math.inf), True),  # wholly above, decided by a bounded lower end
    ((-math.inf, 0.9), (-math.inf, 0.95), True),  # wholly below the tested speeds, so below 2.2
])
def test_band_verdict(v10, v50, outcome):
    b = cs.band_test(_fit(*v10, 0.1), _fit(*v50), (1.0, 3.0), (2.2, 2.5))
    assert b.outcome is outcome


def test_unbounded_band_is_not_testable_in_the_summary():
    s = _summary("avoid-wall", [2, 0, 2, 1, 2, 3, 4, 3, 1])
    assert s["band"]["verdict"] == NOT_TESTABLE and s["band"]["status"] == ["below", "above"]


EXTENDED = np.round(np.arange(1.0, 4.01, 0.25), 2)


@pytest.mark.parametrize("name, crashes, verdict, low_p, thesis_scale_low_p", [
    # crash rate rising through 1.5-2.0 m/s, as the avoid-stop runs do on the corrected scale
    ("matches", [0, 0, 1, 6, 14, 20, 20, 20, 20, 20, 20, 20, 20], CONSISTENT, False, True),
    # rising through 2.25-2.75 m/s: the thesis's own (uncorrected) scale, kept beside, not tested
    ("thesis scale", [0, 0, 0, 0, 0, 2, 15, 20, 20, 20, 20, 20, 20], INCONSISTENT, True, False),
    # crashes only above 3.5 m/s, while the thesis crashed at 1.5-1.9 (corrected)
    ("far off", [0] * 11 + [20, 20], INCONSISTENT, True, True),
])
def test_thesis_runs_against_the_simulated_curve(name, crashes, verdict, low_p, thesis_scale_low_p):
    s = _summary("avoid-stop", crashes, n=20, speeds=EXTENDED)
    t = s["thesis_runs"]
    # corrected scale: approach3's 0.80 m/s is below the tested speeds
    assert t["scale"] == "corrected" and len(t["speeds"]) == 10 and t["crashes"] == 3
    assert (t["pvalue"] < 0.01) is low_p and (t["pvalue"] > 0.3) is not low_p
    assert t["verdict"] == verdict and s["verdict"] == verdict
    assert s["consistent"] is (verdict == CONSISTENT)
    t0 = s["thesis_runs_thesis_scale"]
    assert len(t0["speeds"]) == 11 and (t0["pvalue"] < 0.01) is thesis_scale_low_p


def test_thesis_runs_outside_the_tested_speeds_are_left_out():
    s = _summary("avoid-through", [0, 0, 0, 0, 1, 3, 5, 5, 5])
    assert s["thesis_runs"]["left_out"] == [0.634] and len(s["thesis_runs"]["speeds"]) == 9  # 0.8 corrected
    assert "left out, not extrapolated" in "\n".join(_crash_md(s))


def test_runs_test_exact_by_enumeration_and_binomial():
    assert math.isnan(cs.thesis_runs_test([1.0, 3.0], [0, 1], [1, 1], [(0.5, True)]).pvalue)  # none inside
    t = cs.thesis_runs_test([1.0, 3.0], [0, 10], [10, 10], [(1.0, True), (2.0, False), (3.0, False)])
    q = np.interp([1.0, 2.0, 3.0], [1.0, 3.0], cs.crash_curve([0, 10], [10, 10]))
    assert t.prob == pytest.approx(tuple(q)) and q[1] == pytest.approx(0.5)
    probs = {y: np.prod(np.where(y, q, 1 - q)) for y in itertools.product((0, 1), repeat=3)}
    obs = probs[(1, 0, 0)]
    assert t.loglik_p == pytest.approx(sum(p for p in probs.values() if p <= obs * (1 + 1e-9)))
    assert t.min_pvalue == pytest.approx(2 * min(probs.values()) * 2)  # two least likely vectors, tied
    # equal probabilities: the count test is scipy's exact binomial test
    t = cs.thesis_runs_test([1.0, 3.0], [3, 3], [20, 20], [(1.5, True)] * 3 + [(2.5, False)] * 7)
    assert np.allclose(t.prob, t.prob[0])
    assert t.count_p == pytest.approx(sps.binomtest(3, 10, t.prob[0]).pvalue, rel=1e-6)


def test_crash_curve_is_monotone_smoothed_and_pools():
    c = cs.crash_curve([0] * 11 + [20, 20], [20] * 13)
    assert np.all(np.diff(c) >= 0) and c[0] == pytest.approx(0.5 / 221) and c[-1] == pytest.approx(40.5 / 41)
    c = cs.crash_curve([3, 0, 5], [5, 5, 5])  # a fall is pooled: (3 + 0 + 1) / (10 + 1)
    assert c[0] == c[1] == pytest.approx(3.5 / 11) and 0 < c[0] < c[2] < 1


def test_monotonicity_permutation_p_matches_full_enumeration():
    v, k, n = np.array([1.0, 2.0, 3.0]), np.array([2, 1, 0]), np.array([2, 2, 2])
    t_obs = cs._iso_lr(k, n)
    y = np.r_[np.ones(3), np.zeros(3)]
    exact = []
    for idx in itertools.combinations(range(6), 3):
        yy = np.zeros(6)
        yy[list(idx)] = 1
        exact.append(cs._iso_lr(np.add.reduceat(yy, [0, 2, 4]), n) >= t_obs - 1e-9)
    m = cs.monotonicity_test(v, k, n, n_permutations=4000)
    assert y.sum() == 3 and m.pvalue == pytest.approx(np.mean(exact), abs=0.03)
    assert cs.monotonicity_test(v, np.array([0, 1, 2]), n).pvalue == 1.0


def test_no_valid_run_is_not_measured():
    assert _crash(PROTOCOLS["avoid-stop"], [], 0.05)["verdict"] == NOT_MEASURED


@pytest.fixture(scope="module")
def toy_table(tmp_path_factory):
    cells = all_cells(["avoid-stop", "avoid-wall"])
    return run_sweep(cells, "toy", tmp_path_factory.mktemp("toy"),
                     SweepSettings(runs=2, progress=False, chunk_size=50), executor="serial").table


def test_all_error_protocol_is_not_measured(toy_table):
    rows = [{**r, "outcome": "error", "success": None} if r["protocol"] == "avoid-wall" else r
            for r in toy_table.to_pylist()]
    s = {x["protocol"]: x for x in summarise(pa.Table.from_pylist(rows, schema=toy_table.schema))}
    assert s["avoid-wall"]["verdict"] == NOT_MEASURED and s["avoid-wall"]["consistent"] is None
    assert s["avoid-stop"]["verdict"] != NOT_MEASURED
    assert "not measured" in "\n".join(_crash_md(s["avoid-wall"]))


@pytest.mark.parametrize("at", [2.0, 3.0])
@pytest.mark.parametrize("p", [0.5, 0.1])
def test_a_single_crash_gives_an_answer_not_an_error(at, p):
    """One crash in 180 runs (20 per speed step), none elsewhere (an MPC
    avoid-wall sweep): a flat or step fit whose start sits on its profile's
    boundary gives an interval from there, or no estimate, never a failed
    root search."""
    import math

    import numpy as np

    from catchme.eval.harness import crashspeed as cs

    speeds = np.repeat(np.arange(1.0, 3.01, 0.25), 20)
    crashed = np.zeros(speeds.size, bool)
    crashed[int(np.flatnonzero(speeds == at)[0])] = True
    c = cs.crash_speed(speeds.tolist(), crashed.tolist(), p)
    assert math.isnan(c.speed) or c.speed >= 1.0
    assert all(math.isnan(e) or e >= 1.0 for e in c.profile)
