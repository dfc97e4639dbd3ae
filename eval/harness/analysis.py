"""From result rows to per-protocol statements against the thesis.

:func:`summarise` turns a results table into JSON-ready dicts, one per
(protocol, policy): the thesis's figure, the simulated one with its interval,
the test used and a consistency verdict. :func:`compare_policies` gives the
paired comparison of two policies run on the same seeds.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pyarrow as pa

from . import stats
from .episode import ERROR
from .protocols import PROTOCOLS, Metric

ALPHA = 0.05

#: Verdicts of a cell or a protocol against the thesis. A verdict must be able
#: to fail: no valid run is NOT_MEASURED, a test that cannot reject (an
#: unbounded band, no variability) is NOT_TESTABLE, never CONSISTENT.
CONSISTENT = "consistent"
INCONSISTENT = "inconsistent"
NOT_MEASURED = "not measured"
NOT_TESTABLE = "not testable"
NO_REFERENCE = "no thesis reference"
VERDICTS = (CONSISTENT, INCONSISTENT, NOT_MEASURED, NOT_TESTABLE, NO_REFERENCE)


def _rows(table: pa.Table) -> list[dict]:
    return table.to_pylist()


def _group(rows, *keys):
    out: dict = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def _cell_order(protocol: str, cell: str) -> int:
    p = PROTOCOLS[protocol]
    order = list(p.cells) + list(p.extra_cells)
    return order.index(cell) if cell in order else len(order)


def summarise(table: pa.Table, alpha: float = ALPHA) -> list[dict]:
    """One summary dict per (protocol, policy) present in ``table``.

    Error rows are counted (``errors``) and left out of every estimate: an
    error is a harness/simulator failure, not a drone failure.
    """
    out = []
    for (pid, policy), rows in sorted(_group(_rows(table), "protocol", "policy").items(),
                                      key=lambda kv: (list(PROTOCOLS).index(kv[0][0]), kv[0][1])):
        proto = PROTOCOLS[pid]
        ok = [r for r in rows if r["outcome"] != ERROR]
        head = {"protocol": pid, "policy": policy, "metric": proto.metric.value,
                "thesis_policy": policy in proto.policies, "runs": len(rows),
                "errors": len(rows) - len(ok), "description": proto.description}
        summary = {Metric.BINARY: _binary, Metric.CRASH_SPEED: _crash,
                   Metric.FLIGHT_TIME: _flight}[proto.metric](proto, ok, alpha)
        out.append({**head, **summary})
    return out


def _binary(proto, rows, alpha):
    cells = []
    for (cell,), rs in sorted(_group(rows, "cell").items(), key=lambda kv: _cell_order(proto.id, kv[0][0])):
        k, n = sum(bool(r["success"]) for r in rs), len(rs)
        w = stats.rate_interval(k, n, alpha)
        entry = {"cell": cell, "params": json.loads(rs[0]["params"]), "successes": k, "n": n,
                 "rate": w.rate, "wilson": [w.lo, w.hi],
                 "exact": list(_pair(stats.rate_interval(k, n, alpha, "exact")))}
        ref = proto.thesis.get(cell)
        if ref is not None:
            c = stats.compare_counts(k, n, ref.successes, ref.trials)
            entry.update(thesis={"successes": ref.successes, "trials": ref.trials, "rate": ref.rate},
                         fisher_p=c.fisher_p, boschloo_p=c.boschloo_p,
                         consistent=stats.consistent(c.boschloo_p, alpha))
        cells.append(entry)
    return {"cells": cells, "consistent": all(c.get("consistent", True) for c in cells)}


def _pair(rate):
    return rate.lo, rate.hi


def _crash(proto, rows, alpha):
    """Crash against approach speed: the runs in words (``pattern``), the 50 %
    and 10 % crash speeds with their bound status against the tested speeds
    (``v50``, ``v10``), the 10 %-50 % band against the thesis's onset range
    (``band``) and the exact test of the thesis's own runs against the
    simulated curve (``thesis_runs``); :mod:`.crashspeed` has the methods.

    ``verdict``: NOT_MEASURED without a valid run, NO_REFERENCE without a
    thesis result; else INCONSISTENT if the band or the runs test fails,
    CONSISTENT if either passes and neither fails, NOT_TESTABLE if neither
    can fail. Each test is at level ``alpha``, so the protocol's false-alarm
    rate is at most ``2 alpha``.
    """
    from . import crashspeed as cs

    cells = []
    speeds, crashed = [], []
    for (cell,), rs in sorted(_group(rows, "cell").items(), key=lambda kv: _cell_order(proto.id, kv[0][0])):
        v = json.loads(rs[0]["params"])["approach_speed"]
        c = [not r["success"] for r in rs]
        speeds += [v] * len(c)
        crashed += c
        w = stats.rate_interval(sum(c), len(c), alpha)
        cells.append({"cell": cell, "approach_speed": v, "crashes": sum(c), "n": len(c),
                      "crash_rate": w.rate, "wilson": [w.lo, w.hi]})
    ref = proto.thesis.get("*")
    result = {"cells": cells}
    if ref is not None:
        result["thesis"] = {"safe_up_to": ref.safe_up_to, "crashes_from": ref.crashes_from,
                            "outliers": list(ref.outliers), "runs": [[s, c] for s, c in ref.runs],
                            "speed_scale": "thesis (its speed script assumed 20 ms per Vicon sample)"}
    if not speeds:
        return {**result, "verdict": NOT_MEASURED, "consistent": None}
    cv, ck, cn = cs.speed_cells(speeds, crashed)
    tested = (float(cv[0]), float(cv[-1]))
    pattern = cs.crash_pattern(speeds, crashed, alpha)
    curve = cs.crash_curve(ck, cn)
    for c in cells:
        c["curve"] = float(curve[int(np.searchsorted(cv, c["approach_speed"]))])
    v50, v10 = cs.crash_speed(speeds, crashed, 0.5, alpha), cs.crash_speed(speeds, crashed, 0.1, alpha)
    m = pattern.monotonicity
    result.update(tested_speeds=list(tested), alpha=alpha,
                  pattern={"kind": pattern.kind, "words": pattern.words, "safe_up_to": pattern.safe_up_to,
                           "crash_from": pattern.crash_from, "threshold_describes": pattern.threshold_describes,
                           "monotone_lr": m.statistic, "monotone_p": m.pvalue,
                           "largest_drop": list(m.drop) if m.drop else None},
                  v50=_fit(v50, tested), v10=_fit(v10, tested))
    if ref is None:
        return {**result, "verdict": NO_REFERENCE, "consistent": None}
    verdicts = []
    if pattern.threshold_describes:
        b = cs.band_test(v10, v50, tested, ref.threshold_range)
        band_verdict = {True: INCONSISTENT, False: CONSISTENT, None: NOT_TESTABLE}[b.outcome]
        why = b.why
    else:
        b, band_verdict = None, NOT_TESTABLE
        why = f"no crash-speed threshold describes the runs ({pattern.kind})"
    result["band"] = {"lo": b.lo if b else math.nan, "hi": b.hi if b else math.nan,
                      "status": list(b.status) if b else [cs.UNDEFINED] * 2,
                      "thesis_range": list(ref.threshold_range), "verdict": band_verdict, "why": why}
    verdicts.append(band_verdict)
    if ref.runs:
        t = cs.thesis_runs_test(cv, ck, cn, ref.runs)
        if not t.speeds or not t.min_pvalue < alpha:
            runs_verdict = NOT_TESTABLE
        else:
            runs_verdict = INCONSISTENT if t.pvalue < alpha else CONSISTENT
        result["thesis_runs"] = {"speeds": list(t.speeds), "crashed": list(t.crashed), "left_out": list(t.left_out),
                                 "prob": list(t.prob), "crashes": t.crashes, "expected": t.expected,
                                 "loglik_p": t.loglik_p, "count_p": t.count_p, "pvalue": t.pvalue,
                                 "min_pvalue": t.min_pvalue, "verdict": runs_verdict}
        verdicts.append(runs_verdict)
    verdict = (INCONSISTENT if INCONSISTENT in verdicts else CONSISTENT if CONSISTENT in verdicts
               else NOT_TESTABLE)
    return {**result, "verdict": verdict, "consistent": {CONSISTENT: True, INCONSISTENT: False}.get(verdict)}


def _fit(f, tested):
    """A crash speed with each value's raw number (non-finite -> None in JSON)
    and its :func:`.crashspeed.bound_status` against the ``tested`` speeds."""
    from .crashspeed import bound_status

    def st(x):
        return bound_status(x, *tested)

    return {"p": f.p, "speed": f.speed, "speed_status": st(f.speed), "delta": list(f.delta),
            "delta_status": [st(x) for x in f.delta], "profile": list(f.profile),
            "profile_status": [st(x) for x in f.profile], "b0": f.b0, "b1": f.b1, "separated": f.separated}


def _flight(proto, rows, alpha):
    ref = proto.thesis["default"]
    t = np.array([r["flight_time"] for r in rows], float)
    p = np.array([r["possible_time"] for r in rows], float)
    if not len(t):
        return {"thesis": {"times": list(ref.times), "ratio": ref.ratio}, "consistent": None}
    ratio = stats.flight_time_ratio(t, p, alpha)
    cmp_ = stats.compare_flight_times(t, p, ref.times, ref.possible, alpha)
    return {"ratio": ratio.estimate, "ratio_ci": [ratio.lo, ratio.hi], "times": t.tolist(),
            "possible": float(np.nanmax(p)), "thesis": {"times": list(ref.times), "ratio": ref.ratio},
            "difference_ci": [cmp_.difference.lo, cmp_.difference.hi],
            "permutation_p": cmp_.permutation_p,
            "consistent": stats.consistent(cmp_.permutation_p, alpha)}


def compare_policies(table: pa.Table, protocol: str, policy_a: str, policy_b: str,
                     alpha: float = ALPHA) -> dict:
    """Paired comparison of two policies on the same seeds of one protocol.

    Runs are paired by ``(cell, run_index, seed)``; pairs where either run
    errored are dropped (and counted).
    """
    rows = [r for r in _rows(table) if r["protocol"] == protocol]
    a = {(r["cell"], r["run_index"], r["seed"]): r for r in rows if r["policy"] == policy_a}
    b = {(r["cell"], r["run_index"], r["seed"]): r for r in rows if r["policy"] == policy_b}
    keys = sorted(set(a) & set(b))
    good = [k for k in keys if a[k]["outcome"] != ERROR and b[k]["outcome"] != ERROR]
    out = {"protocol": protocol, "a": policy_a, "b": policy_b, "pairs": len(good),
           "dropped_error_pairs": len(keys) - len(good)}
    if not good:
        return out
    m = stats.mcnemar_exact([a[k]["success"] for k in good], [b[k]["success"] for k in good])
    out.update(success_a=float(np.mean([a[k]["success"] for k in good])),
               success_b=float(np.mean([b[k]["success"] for k in good])),
               only_a=m.only_a, only_b=m.only_b, mcnemar_p=m.pvalue)
    if PROTOCOLS[protocol].metric is Metric.FLIGHT_TIME:
        ft = stats.paired_flight_times([a[k]["flight_time"] for k in good],
                                       [b[k]["flight_time"] for k in good], alpha)
        out.update(time_ratio=ft.ratio.estimate, time_ratio_ci=[ft.ratio.lo, ft.ratio.hi],
                   wilcoxon_p=ft.wilcoxon_p)
    return out


def jsonable(obj):
    """Replace non-finite floats by None so ``json.dumps`` writes valid JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    return obj
