"""From result rows to per-protocol statements against the thesis.

:func:`summarise` turns a results table into JSON-ready dicts, one per
(protocol, policy): the thesis's figure, the simulated one with its interval,
the test used and a consistency verdict. :func:`compare_policies` gives the
paired comparison of two policies run on the same seeds.
"""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pyarrow as pa

from . import crashspeed, stats
from .episode import ERROR
from .protocols import PROTOCOLS, Metric, variant_of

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


def _cell_order(proto, cell: str) -> int:
    order = list(proto.cells) + list(proto.extra_cells)
    return order.index(cell) if cell in order else len(order)


def verdict_of(p_value: float | None, alpha: float = ALPHA) -> str:
    """CONSISTENT / INCONSISTENT from a test's p-value; NOT_TESTABLE without one."""
    if p_value is None or not math.isfinite(p_value):
        return NOT_TESTABLE
    return CONSISTENT if stats.consistent(p_value, alpha) else INCONSISTENT


def combine(verdicts) -> str:
    """A protocol's verdict from its cells': any INCONSISTENT wins, then
    NOT_MEASURED (a cell without a valid run), then NOT_TESTABLE; CONSISTENT
    only when every cell with a reference is; NO_REFERENCE when none has one."""
    v = [x for x in verdicts if x != NO_REFERENCE]
    for worst in (INCONSISTENT, NOT_MEASURED, NOT_TESTABLE):
        if worst in v:
            return worst
    return CONSISTENT if v else (NO_REFERENCE if verdicts else NOT_MEASURED)


def _as_bool(verdict: str):
    return {CONSISTENT: True, INCONSISTENT: False}.get(verdict)


def protocol_for(pid: str, rows: list[dict], protocols=None):
    """The protocol of ``pid``: from ``protocols`` (a mapping), the registry,
    or (a scenario file's protocol no longer registered) rebuilt from its rows."""
    from .protocols import Protocol

    for source in (protocols or {}), PROTOCOLS:
        if pid in source:
            return source[pid]
    cells = {r["cell"]: json.loads(r["params"]) for r in rows}
    return Protocol(pid, f"scenario {pid}", Metric.FLIGHT_TIME, (), cells=cells, thesis={})


def summarise(table: pa.Table, alpha: float = ALPHA, protocols=None) -> list[dict]:
    """One summary dict per (protocol, policy) present in ``table``.

    Error rows are counted (``errors``, per protocol and per cell) and left out
    of every estimate: an error is a harness/simulator failure, not a drone
    failure. A cell whose runs all errored is NOT_MEASURED, and so is its
    protocol (unless another cell is INCONSISTENT). ``verdict`` is one of
    :data:`VERDICTS`; ``consistent`` is True / False only for CONSISTENT /
    INCONSISTENT, else None.
    """
    groups = _group(_rows(table), "protocol", "policy")
    order = {pid: i for i, pid in enumerate(PROTOCOLS)}
    out = []
    for (pid, policy), rows in sorted(groups.items(), key=lambda kv: (order.get(kv[0][0], len(order)), kv[0])):
        proto = protocol_for(pid, rows, protocols)
        ok = [r for r in rows if r["outcome"] != ERROR]
        head = {"protocol": pid, "policy": policy, "metric": proto.metric.value, "speed_param": proto.speed_param,
                "thesis_policy": variant_of(policy) in proto.policies, "runs": len(rows),
                "errors": len(rows) - len(ok), "error_messages": error_groups(rows),
                "description": proto.description,
                # steps the policy fell back to its safe command, and runs with any
                # (None: the policy does not report fallbacks)
                "fallbacks": _sum_or_none([r.get("fallbacks") for r in rows]),
                "fallback_runs": _sum_or_none([None if r.get("fallbacks") is None else int(r["fallbacks"] > 0)
                                               for r in rows])}
        summary = {Metric.BINARY: _binary, Metric.CRASH_SPEED: _crash,
                   Metric.FLIGHT_TIME: _flight}[proto.metric](proto, ok, alpha)
        _cell_errors(proto, summary, rows)
        cell_verdicts = [c["verdict"] for c in summary.get("cells", []) if "verdict" in c]
        verdict = summary.get("verdict") or combine(cell_verdicts)
        if not ok:
            verdict = NOT_MEASURED
        elif verdict != INCONSISTENT and NOT_MEASURED in cell_verdicts:
            verdict = NOT_MEASURED
        out.append({**head, **summary, "verdict": verdict, "consistent": _as_bool(verdict)})
    return out


#: What :func:`error_groups` drops from a message to group it: the moment of the run it came at.
_RUN_TIME = re.compile(r" \(at t = [-+0-9.e]+ s\)")


def error_groups(rows) -> list[dict]:
    """The error rows' messages grouped, most frequent first.

    Parameters
    ----------
    rows : list of dict
        Result rows (any outcome; only errors are counted).

    Returns
    -------
    list of dict
        ``{"message", "runs", "cells"}``: the message with the moment of the
        run dropped (so one cause is one group), how many runs gave it, and
        the cells it came in, in order of first sight.
    """
    groups: dict = {}
    for r in rows:
        if r["outcome"] != ERROR:
            continue
        key = _RUN_TIME.sub("", r.get("message") or "(no message)")
        g = groups.setdefault(key, {"message": key, "runs": 0, "cells": []})
        g["runs"] += 1
        if r["cell"] not in g["cells"]:
            g["cells"].append(r["cell"])
    return sorted(groups.values(), key=lambda g: -g["runs"])


def _sum_or_none(values):
    known = [v for v in values if v is not None]
    return sum(known) if known else None


def _cell_errors(proto, summary: dict, rows: list[dict]) -> None:
    """Per-cell error counts; cells whose runs all errored appear as NOT_MEASURED."""
    errors: dict = {}
    for r in rows:
        e = errors.setdefault(r["cell"], [0, r["params"], 0])
        e[0] += r["outcome"] == ERROR
        e[2] += 1
    cells = summary.setdefault("cells", [])
    seen = {c["cell"] for c in cells}
    for c in cells:
        c["errors"] = errors.get(c["cell"], [0])[0]
    for cell, (k, params, n) in errors.items():
        if cell not in seen and k == n:
            p = json.loads(params)
            cells.append({"cell": cell, "params": p, "approach_speed": p.get(proto.speed_param), "n": 0,
                          "errors": k, "successes": 0, "crashes": 0, "rate": None, "crash_rate": None,
                          "wilson": [None, None], "verdict": NOT_MEASURED})
    cells.sort(key=lambda c: _cell_order(proto, c["cell"]))


def _binary(proto, rows, alpha):
    cells = []
    for (cell,), rs in sorted(_group(rows, "cell").items(), key=lambda kv: _cell_order(proto, kv[0][0])):
        k, n = sum(bool(r["success"]) for r in rs), len(rs)
        w = stats.rate_interval(k, n, alpha)
        entry = {"cell": cell, "params": json.loads(rs[0]["params"]), "successes": k, "n": n,
                 "rate": w.rate, "wilson": [w.lo, w.hi],
                 "exact": list(_pair(stats.rate_interval(k, n, alpha, "exact")))}
        ref = proto.thesis.get(cell)
        if ref is not None:
            c = stats.compare_counts(k, n, ref.successes, ref.trials)
            entry.update(thesis={"successes": ref.successes, "trials": ref.trials, "rate": ref.rate},
                         fisher_p=c.fisher_p, boschloo_p=c.boschloo_p, verdict=verdict_of(c.boschloo_p, alpha))
        else:
            entry["verdict"] = NO_REFERENCE
        entry["consistent"] = _as_bool(entry["verdict"])
        cells.append(entry)
    return {"cells": cells}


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
    for (cell,), rs in sorted(_group(rows, "cell").items(), key=lambda kv: _cell_order(proto, kv[0][0])):
        v = json.loads(rs[0]["params"])[proto.speed_param]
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
        if ref.runs_corrected:  # the tests below use the corrected scale; the thesis's stays beside it
            result["thesis"].update(runs_corrected=[[s, c] for s, c in ref.runs_corrected],
                                    threshold_range_corrected=list(ref.threshold_range_corrected),
                                    speed_factor=ref.speed_factor, corrected_note=ref.corrected_note)
    ref_range = (ref.threshold_range_corrected or ref.threshold_range) if ref is not None else None
    ref_runs = (ref.runs_corrected or ref.runs) if ref is not None else ()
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
        b = cs.band_test(v10, v50, tested, ref_range)
        band_verdict = {True: INCONSISTENT, False: CONSISTENT, None: NOT_TESTABLE}[b.outcome]
        why = b.why
    else:
        b, band_verdict = None, NOT_TESTABLE
        why = f"no crash-speed threshold describes the runs ({pattern.kind})"
    result["band"] = {"lo": b.lo if b else math.nan, "hi": b.hi if b else math.nan,
                      "status": list(b.status) if b else [cs.UNDEFINED] * 2,
                      "thesis_range": list(ref_range), "thesis_range_thesis_scale": list(ref.threshold_range),
                      "scale": "corrected" if ref.runs_corrected else "thesis", "verdict": band_verdict, "why": why}
    verdicts.append(band_verdict)
    if ref_runs:
        t = cs.thesis_runs_test(cv, ck, cn, ref_runs)
        if not t.speeds or not t.min_pvalue < alpha:
            runs_verdict = NOT_TESTABLE
        else:
            runs_verdict = INCONSISTENT if t.pvalue < alpha else CONSISTENT
        result["thesis_runs"] = {"speeds": list(t.speeds), "crashed": list(t.crashed), "left_out": list(t.left_out),
                                 "prob": list(t.prob), "crashes": t.crashes, "expected": t.expected,
                                 "loglik_p": t.loglik_p, "count_p": t.count_p, "pvalue": t.pvalue,
                                 "min_pvalue": t.min_pvalue, "verdict": runs_verdict,
                                 "scale": "corrected" if ref.runs_corrected else "thesis"}
        if ref.runs_corrected:  # beside it, not in the verdict: the same test on the thesis's scale
            t0 = cs.thesis_runs_test(cv, ck, cn, ref.runs)
            result["thesis_runs_thesis_scale"] = {"speeds": list(t0.speeds), "left_out": list(t0.left_out),
                                                  "crashes": t0.crashes, "expected": t0.expected,
                                                  "pvalue": t0.pvalue, "min_pvalue": t0.min_pvalue}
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
    ref = proto.thesis.get("default")
    thesis = {"times": list(ref.times), "ratio": ref.ratio} if ref is not None else None
    # the thesis's cells make the protocol's figure; extra cells (a faster
    # chaser, slower ones) each get their own ratio and are never pooled in
    extra = []
    for (cell,), rs in sorted(_group([r for r in rows if r["cell"] not in proto.cells], "cell").items(),
                              key=lambda kv: _cell_order(proto, kv[0][0])):
        ci = stats.flight_time_ratio([r["flight_time"] for r in rs], [r["possible_time"] for r in rs], alpha)
        extra.append({"cell": cell, "params": json.loads(rs[0]["params"]), "n": len(rs), "ratio": ci.estimate,
                      "ratio_ci": [ci.lo, ci.hi], "verdict": NO_REFERENCE})
    rows = [r for r in rows if r["cell"] in proto.cells]
    if extra:
        return {**_flight_main(proto, rows, alpha, ref, thesis), "extra_cells": extra}
    return _flight_main(proto, rows, alpha, ref, thesis)


def _flight_main(proto, rows, alpha, ref, thesis):
    t = np.array([r["flight_time"] for r in rows], float)
    p = np.array([r["possible_time"] for r in rows], float)
    if not len(t):
        return {"thesis": thesis, "verdict": NOT_MEASURED}
    ratio = stats.flight_time_ratio(t, p, alpha)
    out = {"ratio": ratio.estimate, "ratio_ci": [ratio.lo, ratio.hi], "times": t.tolist(),
           "possible": float(np.nanmax(p)), "thesis": thesis}
    if ref is None:
        return {**out, "verdict": NO_REFERENCE}
    cmp_ = stats.compare_flight_times(t, p, ref.times, ref.possible, alpha)
    return {**out, "difference_ci": [cmp_.difference.lo, cmp_.difference.hi],
            "permutation_p": cmp_.permutation_p, "verdict": verdict_of(cmp_.permutation_p, alpha)}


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
    flight = (PROTOCOLS[protocol].metric is Metric.FLIGHT_TIME if protocol in PROTOCOLS
              else all(r["possible_time"] is not None and math.isfinite(r["possible_time"]) for k in good
                       for r in (a[k], b[k])))  # a scenario file's protocol: flight time when scored so
    if flight:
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


# ------------------------------------------------------------------ headline
# The MPC-vs-heuristic tables of docs/comparison (``catchme compare``).

#: Policy name standing for each protocol's thesis variant in :func:`headline`.
THESIS = "thesis"


def thesis_range() -> dict[str, list[str]]:
    """The thesis's own cells per protocol (no extended speeds), a ``cells`` filter."""
    return {pid: list(p.cells) for pid, p in PROTOCOLS.items()}


def crash_speed_in_words(speeds, crashed) -> dict:
    """The 50 % crash speed of one policy, or why there is none.

    Returns ``{"speed", "profile", "separated", "b1"}`` when a logistic fit
    with positive slope puts the 50 % point inside the tested speeds on at
    least three crashes; else ``speed`` and ``profile`` are None and ``note``
    says what the runs show ("no crash up to 4.00 m/s", ...).
    """
    if not any(crashed):
        return {"speed": None, "profile": None, "note": f"no crash up to {max(speeds):.2f} m/s"}
    if all(crashed):
        return {"speed": None, "profile": None, "note": f"crashed at every speed from {min(speeds):.2f} m/s"}
    f = stats.crash_speed(speeds, crashed, 0.5)
    if not (f.b1 > 0 and min(speeds) <= f.speed <= max(speeds)) or sum(crashed) < 3:
        at = sorted({v for v, c in zip(speeds, crashed) if c})
        safe_max = max(v for v, c in zip(speeds, crashed) if not c)
        if sum(crashed) < 3:
            why = "too few crashes for a fit"
        elif min(speeds) == max(speeds):
            why = "one speed only, no fit against speed"
        elif at[0] >= safe_max:  # separated: no finite logistic fit, say where the outcomes split
            why = "no logistic fit: " + (f"every run below {safe_max:.2f} m/s safe, every run above it crashed"
                                         if at[0] == safe_max else
                                         f"no crash up to {safe_max:.2f} m/s, crashes only from {at[0]:.2f} m/s")
        elif not f.b1 > 0:
            why = f"the crash rate does not rise with speed (logistic slope {f.b1:.2f} per m/s)"
        else:
            why = f"fitted 50 % point {f.speed:.2f} m/s, outside the tested speeds"
        return {"speed": None, "profile": None, "b1": f.b1,
                "note": f"{sum(crashed)} crash(es) in {len(crashed)} runs "
                        f"(at {', '.join(f'{v:.2f}' for v in at)} m/s); " + why}
    lo, hi = min(speeds), max(speeds)
    # never a bound outside the tested speeds: the raw value stays in profile_raw
    status = [crashspeed.bound_status(x, lo, hi) for x in f.profile]
    shown = [x if st == crashspeed.WITHIN else None for x, st in zip(f.profile, status)]
    return {"speed": f.speed, "profile": shown, "profile_status": status, "profile_raw": list(f.profile),
            "tested": [lo, hi], "separated": f.separated, "b1": f.b1}


def _paired_keys(rows, pid, a, b):
    ra = {(r["cell"], r["run_index"], r["seed"]): r for r in rows if r["protocol"] == pid and r["policy"] == a}
    rb = {(r["cell"], r["run_index"], r["seed"]): r for r in rows if r["protocol"] == pid and r["policy"] == b}
    keys = sorted(k for k in set(ra) & set(rb) if ra[k]["outcome"] != ERROR and rb[k]["outcome"] != ERROR)
    return keys, ra, rb


def _name_in(policy, pid: str, proto) -> str | None:
    """The row name of ``policy`` in protocol ``pid``: a name, :data:`THESIS`
    (the protocol's thesis variant), or a mapping protocol id -> name (None:
    the policy has no rows there)."""
    if isinstance(policy, dict):
        return policy.get(pid)
    return proto.thesis_policies[0] if policy == THESIS and proto.policies else policy


def protocol_order(protocols=None) -> dict:
    """``protocols`` (a mapping id -> Protocol, default the registry) with the
    registered ones first in registry order, then the others (scenario files)
    in their given order: the order the headline's one generator draws in."""
    if protocols is None:
        return dict(PROTOCOLS.items())
    registered = [pid for pid in PROTOCOLS.names() if pid in protocols]
    return {pid: protocols[pid] for pid in registered + [p for p in protocols if p not in registered]}


def _headline(rows, policy_a, policy_b, cells, n_resamples, seed, protocols=None):
    out = []
    # One generator for the whole table, in PROTOCOLS order: the published
    # headline files were drawn this way, so keeping it keeps their digits.
    rng = np.random.default_rng(seed)
    for pid, proto in protocol_order(protocols).items():
        a, b = _name_in(policy_a, pid, proto), _name_in(policy_b, pid, proto)
        if a is None or b is None:
            continue
        keys, ra, rb = _paired_keys(rows, pid, a, b)
        if cells is not None:
            keys = [k for k in keys if k[0] in cells.get(pid, [k[0]])]
        if not keys:
            continue
        kept = (lambda k: k[0] in cells.get(pid, [k[0]])) if cells is not None else (lambda k: True)
        both = {k for k in set(ra) & set(rb) if kept(k)}
        left_out = {"error_pairs": len(both) - len(keys),  # said beside the table, never dropped silently
                    "unpaired_runs": sum(kept(k) for k in set(ra) ^ set(rb))}
        sa = np.array([bool(ra[k]["success"]) for k in keys])
        sb = np.array([bool(rb[k]["success"]) for k in keys])
        by_cell: dict = {}
        for i, k in enumerate(keys):
            by_cell.setdefault(k[0], []).append(i)
        strata = [np.array(v) for v in by_cell.values()]

        def boot(stat):
            ci = stats.stratified_bootstrap(strata, stat, n_resamples, ALPHA, rng)
            return ci.estimate, [ci.lo, ci.hi]

        m = stats.mcnemar_exact(sa.tolist(), sb.tolist())
        diff, diff_ci = boot(lambda i: sb[i].mean() - sa[i].mean())
        e = {"protocol": pid, "a": a, "b": b, "pairs": len(keys), "metric": proto.metric.value,
             "success_a": float(sa.mean()), "success_b": float(sb.mean()),
             "success_diff": diff, "success_diff_ci": diff_ci,
             "only_a": m.only_a, "only_b": m.only_b, "mcnemar_p": m.pvalue, "left_out": left_out}
        if proto.metric is Metric.FLIGHT_TIME:
            ta = np.array([ra[k]["flight_time"] for k in keys], float)
            tb = np.array([rb[k]["flight_time"] for k in keys], float)
            poss = np.array([ra[k]["possible_time"] for k in keys], float)
            rdiff, rdiff_ci = boot(lambda i: (tb[i].sum() - ta[i].sum()) / poss[i].sum())
            ratio, ratio_ci = boot(lambda i: tb[i].sum() / ta[i].sum())
            e.update(ratio_a=float(ta.sum() / poss.sum()), ratio_b=float(tb.sum() / poss.sum()),
                     ratio_diff=rdiff, ratio_diff_ci=rdiff_ci, time_b_over_a=ratio, time_b_over_a_ci=ratio_ci,
                     wilcoxon_p=stats.signed_rank_p(tb, ta))
        if proto.metric is Metric.CRASH_SPEED:
            sp = [json.loads(ra[k]["params"])[proto.speed_param] for k in keys]
            e.update(v50_a=crash_speed_in_words(sp, (~sa).tolist()),
                     v50_b=crash_speed_in_words(sp, (~sb).tolist()), speeds=[min(sp), max(sp)])
        out.append(e)
    return out


def headline(table: pa.Table, policy_a: str | dict = THESIS, policy_b: str | dict = "mpc",
             cells: dict | None = None, n_resamples: int = 2000, seed: int = 0,
             protocols: dict | None = None) -> list[dict]:
    """Per protocol, policy B against policy A on the same seeds.

    Runs are paired on ``(cell, run_index, seed)``, pairs with an error on
    either side dropped. Each entry has both success rates, their difference
    B - A with a paired bootstrap 95 % interval (pairs resampled within
    cells, :func:`stats.stratified_bootstrap`) and the exact McNemar p; for
    the long tests also the flight-time ratios (total over possible), their
    difference and B / A total time with intervals, and the Wilcoxon p; for
    the crash-speed protocols each policy's 50 % crash speed
    (:func:`crash_speed_in_words`).

    Parameters
    ----------
    table : pyarrow.Table
        Result rows (``catchme.eval.harness.store.open_results``).
    policy_a, policy_b : str or dict
        Policy names; ``"thesis"`` is each protocol's thesis variant; a dict
        maps protocol id -> the policy's name in that protocol's rows (a
        label of ``catchme reproduce --policy``, resolved per protocol).
    cells : dict, optional
        Protocol id -> cell ids to keep (others of that protocol dropped;
        protocols not named keep all); :func:`thesis_range` gives the
        thesis's cells.
    n_resamples, seed : int
        Bootstrap resamples, and the seed of the one generator all intervals
        draw from in protocol order (so an interval depends on the earlier
        protocols' pairs too, as in the published files).
    protocols : dict, optional
        Protocol id -> Protocol to compare in (default the registry); a
        results folder's own scenario files come in here
        (:func:`protocol_order` gives the drawing order).

    Returns
    -------
    list of dict
        One JSON-ready entry per protocol with at least one pair.
    """
    return _headline(_rows(table), policy_a, policy_b, cells, n_resamples, seed, protocols)


def per_cell(table: pa.Table, protocol: str, policy_a: str | dict = THESIS, policy_b: str | dict = "mpc",
             extra: bool = True, n_resamples: int = 2000, seed: int = 0, protocols: dict | None = None) -> list[dict]:
    """:func:`headline` of one protocol, one entry per cell with pairs, the
    thesis's cells first, then (``extra``) the extra ones; ``protocol`` reads
    ``"focus r1.0"``. Each cell is a fresh :func:`headline` call over every
    protocol of ``protocols`` (as for :func:`headline`), so its interval
    draws as the published per-cell files did."""
    known = protocol_order(protocols)
    if protocol not in known:
        raise KeyError(f"unknown protocol {protocol!r}; known: {list(known)}")
    rows, out = _rows(table), []
    proto = known[protocol]
    for c in [*proto.cells, *(proto.extra_cells if extra else ())]:
        for e in _headline(rows, policy_a, policy_b, {protocol: [c]}, n_resamples, seed, known):
            if e["protocol"] == protocol:
                out.append({**e, "protocol": f"{protocol} {c}"})
    return out


def _num(x, nd=2):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _bound(x: dict, i: int) -> str:
    """A profile bound of :func:`crash_speed_in_words`, "<lo" / ">hi" outside the tested speeds."""
    st = x.get("profile_status", ["within", "within"])[i]
    if st == crashspeed.BELOW:
        return f"<{x['tested'][0]:.2f}"
    if st == crashspeed.ABOVE:
        return f">{x['tested'][1]:.2f}"
    return _num(x["profile"][i])


def headline_markdown(entries: list[dict], label_a: str = "heuristic", label_b: str = "MPC") -> str:
    """The :func:`headline` entries as the Markdown tables of docs/comparison."""
    lines = [f"| protocol | {label_a} | {label_b} | {label_b} - {label_a} (95 % paired bootstrap) "
             "| McNemar exact p | pairs |", "|---|---|---|---|---|---|"]

    def diff(x, ci, fmt):  # an interval of zero width (every pair alike) is not printed as one
        if ci[0] == ci[1]:
            return f"{x:{fmt}} (no interval: every pair gave the same)"
        return f"{x:{fmt}} [{ci[0]:{fmt}}, {ci[1]:{fmt}}]"

    for e in entries:
        if e["metric"] == Metric.FLIGHT_TIME.value:
            h, m = f"{_num(e['ratio_a'], 3)} (time ratio)", f"{_num(e['ratio_b'], 3)}"
            d = diff(e["ratio_diff"], e["ratio_diff_ci"], "+.3f")
            p = f"{e['mcnemar_p']:.2g} (survival); Wilcoxon {e['wilcoxon_p']:.2g}"
        else:
            h, m = f"{e['success_a']:.1%}", f"{e['success_b']:.1%}"
            d = diff(e["success_diff"], e["success_diff_ci"], "+.1%")
            p = f"{e['mcnemar_p']:.2g}"
        lines.append(f"| {e['protocol']} | {h} | {m} | {d} | {p} | {e['pairs']} |")
    gone = [(e["protocol"], e.get("left_out") or {}) for e in entries]
    gone = [(pid, x) for pid, x in gone if x.get("error_pairs") or x.get("unpaired_runs")]
    if gone:
        lines += ["", "Left out of the pairs: " + "; ".join(
            f"{pid}: " + ", ".join(w for w in (f"{x['error_pairs']} pair(s) with an error on either side"
                                              if x.get("error_pairs") else "",
                                              f"{x['unpaired_runs']} run(s) without a partner on the same seed"
                                              if x.get("unpaired_runs") else "") if w)
            for pid, x in gone) + "."]
    cs = [e for e in entries if e["metric"] == Metric.CRASH_SPEED.value]
    if cs:
        lines += ["", f"| protocol | speeds | {label_a} 50 % crash speed (m/s, profile 95 %) | {label_b} |",
                  "|---|---|---|---|"]
        for e in cs:
            def v(x):
                if x["speed"] is None:
                    return x["note"]
                return f"{x['speed']:.2f} [{_bound(x, 0)}, {_bound(x, 1)}]"
            lines.append(f"| {e['protocol']} | {e['speeds'][0]:.2f}-{e['speeds'][1]:.2f} "
                         f"| {v(e['v50_a'])} | {v(e['v50_b'])} |")
    return "\n".join(lines)
