"""``catchme compare`` and the headline functions of catchme.eval.harness.analysis."""
import json

import numpy as np
import pytest

from catchme.eval import cli
from catchme.eval.harness import SweepSettings, all_cells, analysis, run_sweep, stats
from catchme.eval.harness.store import open_results


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    """A toy sweep of the thesis variants and the MPC on the same seeds, with
    the extended cells (so --thesis-range has something to drop), laid out as
    ``catchme reproduce --out`` lays it out."""
    d = tmp_path_factory.mktemp("cmp")
    protocols = ["focus", "avoid-wall", "cage"]
    cells = all_cells(protocols, extended=True) + all_cells(protocols, policy="mpc", extended=True)
    run_sweep(cells, "toy", d / "results", SweepSettings(runs={"focus": 20, "avoid-wall": 5, "cage": 20},
                                                         progress=False), executor="serial")
    return d


@pytest.mark.slow
@pytest.mark.parametrize("flags, protocols", [
    ([], ["focus", "avoid-wall", "cage"]),
    (["--thesis-range"], ["focus", "avoid-wall", "cage"]),
    (["--per-cell", "focus"], ["focus r3.0", "focus r2.0", "focus r1.0", "focus r0.5"]),
    (["--per-cell", "cage"], ["cage default", "cage v3.0", "cage chase-scale"]),
    (["--per-cell", "cage", "--thesis-range"], ["cage default"]),
])
def test_compare_prints_and_writes_the_headline(out, tmp_path, capsys, flags, protocols):
    capsys.readouterr()
    dest = tmp_path / "h.json"
    assert cli.main(["compare", str(out / "results"), *flags, "--json", str(dest)]) == 0
    printed = capsys.readouterr().out
    doc = json.loads(dest.read_text())
    assert [e["protocol"] for e in doc["entries"]] == protocols
    assert printed.strip() == doc["markdown"] == analysis.headline_markdown(doc["entries"])
    for e in doc["entries"]:
        assert e["a"] in ("focus-python", "avoid") and e["b"] == "mpc"  # focus: its reading's name
        assert e["success_diff_ci"][0] <= e["success_diff"] <= e["success_diff_ci"][1]


@pytest.mark.slow
def test_thesis_range_drops_the_extended_speeds(out):
    table = open_results(out / "results")
    full = {e["protocol"]: e for e in analysis.headline(table)}
    thesis = {e["protocol"]: e for e in analysis.headline(table, cells=analysis.thesis_range())}
    assert full["avoid-wall"]["speeds"] == [1.0, 4.0] and thesis["avoid-wall"]["speeds"] == [1.0, 3.0]
    assert thesis["avoid-wall"]["pairs"] == 9 * 5 and full["avoid-wall"]["pairs"] == 13 * 5
    assert thesis["focus"]["pairs"] == full["focus"]["pairs"] == 4 * 20


@pytest.mark.slow
def test_headline_figures_are_the_pairs(out):
    """Rates, discordant counts and the flight-time ratio recomputed from the rows."""
    rows = open_results(out / "results").to_pylist()
    e = {x["protocol"]: x for x in analysis.headline(open_results(out / "results"))}
    for pid, a in (("focus", "focus-python"), ("cage", "avoid")):
        ra = {(r["cell"], r["run_index"]): r for r in rows if r["protocol"] == pid and r["policy"] == a}
        rb = {(r["cell"], r["run_index"]): r for r in rows if r["protocol"] == pid and r["policy"] == "mpc"}
        keys = sorted(ra)
        sa = np.array([ra[k]["success"] for k in keys], bool)
        sb = np.array([rb[k]["success"] for k in keys], bool)
        m = stats.mcnemar_exact(sa, sb)
        assert (e[pid]["pairs"], e[pid]["success_a"], e[pid]["success_b"]) == (len(keys), sa.mean(), sb.mean())
        assert (e[pid]["only_a"], e[pid]["only_b"], e[pid]["mcnemar_p"]) == (m.only_a, m.only_b, m.pvalue)
    ta = sum(r["flight_time"] for r in rows if r["protocol"] == "cage" and r["policy"] == "avoid")
    tb = sum(r["flight_time"] for r in rows if r["protocol"] == "cage" and r["policy"] == "mpc")
    assert e["cage"]["time_b_over_a"] == pytest.approx(tb / ta)
    assert e["cage"]["time_b_over_a_ci"][0] <= tb / ta <= e["cage"]["time_b_over_a_ci"][1]


@pytest.mark.slow
def test_compare_accepts_the_reproduce_out_folder(out, capsys):
    assert cli.main(["compare", str(out)]) == 0
    assert "| focus |" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--per-cell", "nope"], "is not a protocol"),
    (["--b", "hover"], "no runs of policy 'hover'"),
    (["--a", "avoid", "--b", "focus-python"], "no paired runs"),
])
def test_compare_user_errors_are_one_line(out, capsys, args, message):
    assert cli.main(["compare", str(out / "results"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and err.startswith("catchme compare: ")


def test_compare_on_a_folder_without_results(tmp_path, capsys):
    assert cli.main(["compare", str(tmp_path)]) == 2
    assert "not a results folder" in capsys.readouterr().err


def _script_bootstrap(strata, stat, n, seed):
    """The loop scripts/comparison_summary.py drew the published headline files with."""
    rng, vals = np.random.default_rng(seed), []
    for _ in range(n):
        idx = np.concatenate([g[rng.integers(0, len(g), len(g))] for g in strata])
        vals.append(stat(idx))
    return [float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5))]


def test_stratified_bootstrap_draws_as_the_published_files():
    x = np.random.default_rng(5).random(30)
    strata = [np.arange(0, 12), np.arange(12, 30)]
    ci = stats.stratified_bootstrap(strata, lambda i: x[i].mean(), 300, 0.05, 0)
    assert [ci.lo, ci.hi] == _script_bootstrap(strata, lambda i: x[i].mean(), 300, 0)
    assert ci.estimate == x.mean()
    # one generator shared by successive calls continues one stream
    rng = np.random.default_rng(1)
    first = stats.stratified_bootstrap(strata, lambda i: x[i].mean(), 50, 0.05, rng)
    second = stats.stratified_bootstrap(strata, lambda i: x[i].mean(), 50, 0.05, rng)
    assert (first.lo, first.hi) != (second.lo, second.hi)


def test_stratified_bootstrap_resamples_within_strata():
    y = np.r_[np.zeros(10), np.ones(5)]
    ci = stats.stratified_bootstrap([np.arange(10), np.arange(10, 15)], lambda i: y[i].sum(), 200)
    assert ci.estimate == ci.lo == ci.hi == 5.0  # each stratum keeps its size
    with pytest.raises(ValueError, match="non-empty stratum"):
        stats.stratified_bootstrap([[]], lambda i: 0.0)


@pytest.mark.parametrize("speeds, crashed, expect", [
    ([1, 2, 3], [0, 0, 0], "no crash up to 3.00 m/s"),
    ([1, 2, 3], [1, 1, 1], "crashed at every speed from 1.00 m/s"),
    ([1, 2, 3, 3], [0, 0, 1, 1], "too few crashes for a fit"),
    ([1, 1, 2, 2, 3, 3, 3], [0, 0, 0, 0, 1, 1, 1], "no crash up to 2.00 m/s, crashes only from 3.00 m/s"),
    ([2, 2, 2, 2, 2], [0, 0, 1, 1, 1], "one speed only"),
    ([1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 3], [0, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0], "fitted 50 % point 3.25 m/s, outside"),
    ([1, 1, 2, 2, 2, 2, 3, 3, 3, 3], [0, 0, 0, 1, 0, 1, 1, 0, 1, 1], None),
    ([1, 1, 2, 2, 2, 2, 3, 3, 3, 3], [1, 1, 1, 0, 1, 0, 0, 0, 0, 1], "does not rise"),
])
def test_crash_speed_in_words(speeds, crashed, expect):
    v = analysis.crash_speed_in_words(speeds, [bool(c) for c in crashed])
    if expect is None:
        lo, hi = v["profile_raw"]
        assert 1.0 <= v["speed"] <= 3.0 and lo < v["speed"] < hi
        # a bound outside the tested 1-3 m/s is not shown as a number
        for x, shown, st in zip(v["profile_raw"], v["profile"], v["profile_status"]):
            assert (shown == x and 1.0 <= x <= 3.0) if st == "within" else (shown is None and not 1.0 <= x <= 3.0)
        row = analysis._bound(v, 1)
        assert row == f">{3:.2f}" if v["profile_status"][1] == "above" else row == f"{hi:.2f}"
    else:
        assert v["speed"] is None and expect in v["note"]
