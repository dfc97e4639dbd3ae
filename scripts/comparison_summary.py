"""Headline table of the MPC vs heuristic comparison, from a results directory.

Per protocol, paired on (cell, run, seed): success rates (mean flight-time
ratio for the long tests), the difference MPC - heuristic with a paired
bootstrap 95 % interval (pairs resampled; within speed cells for the
crash-speed protocols), the exact McNemar p on success, and for the
crash-speed protocols the logistic 50 % crash speed of each policy
(``eval.harness.stats.crash_speed``, profile interval)::

    python scripts/comparison_summary.py out/compare/results --json docs/comparison/headline.json
    python scripts/comparison_summary.py out/compare/results --per-cell focus
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.harness import stats  # noqa: E402
from eval.harness.protocols import PROTOCOLS, Metric  # noqa: E402
from eval.harness.store import open_results  # noqa: E402

B = 2000


def _pairs(rows, pid, a, b):
    ra = {(r["cell"], r["run_index"], r["seed"]): r for r in rows if r["protocol"] == pid and r["policy"] == a}
    rb = {(r["cell"], r["run_index"], r["seed"]): r for r in rows if r["protocol"] == pid and r["policy"] == b}
    keys = sorted(k for k in set(ra) & set(rb) if ra[k]["outcome"] != "error" and rb[k]["outcome"] != "error")
    return keys, ra, rb


def _v50(speeds, crashed):
    if not any(crashed):
        return {"speed": None, "profile": None, "note": f"no crash up to {max(speeds):.2f} m/s"}
    if all(crashed):
        return {"speed": None, "profile": None, "note": f"crashed at every speed from {min(speeds):.2f} m/s"}
    f = stats.crash_speed(speeds, crashed, 0.5)
    if not (f.b1 > 0 and min(speeds) <= f.speed <= max(speeds)) or sum(crashed) < 3:
        at = sorted({v for v, c in zip(speeds, crashed) if c})
        why = ("too few crashes for a fit" if sum(crashed) < 3
               else f"fitted 50 % point {f.speed:.2f} m/s, outside the tested speeds")
        return {"speed": None, "profile": None, "b1": f.b1,
                "note": f"{sum(crashed)} crash(es) in {len(crashed)} runs (at {', '.join(f'{v:.2f}' for v in at)} m/s); "
                        + why}
    return {"speed": f.speed, "profile": list(f.profile), "separated": f.separated, "b1": f.b1}


def summarise(rows, a_name, b_name, cells=None):
    out = []
    rng = np.random.default_rng(0)
    for pid, proto in PROTOCOLS.items():
        a = proto.policies[0] if a_name == "thesis" else a_name
        keys, ra, rb = _pairs(rows, pid, a, b_name)
        if cells is not None:
            keys = [k for k in keys if k[0] in cells.get(pid, [k[0]])]
        if not keys:
            continue
        sa = np.array([bool(ra[k]["success"]) for k in keys])
        sb = np.array([bool(rb[k]["success"]) for k in keys])
        groups = {}
        for i, k in enumerate(keys):
            groups.setdefault(k[0], []).append(i)
        idx_groups = [np.array(v) for v in groups.values()]

        def boot(stat):
            vals = []
            for _ in range(B):
                idx = np.concatenate([g[rng.integers(0, len(g), len(g))] for g in idx_groups])
                vals.append(stat(idx))
            return [float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5))]

        m = stats.mcnemar_exact(sa.tolist(), sb.tolist())
        e = {"protocol": pid, "a": a, "b": b_name, "pairs": len(keys), "metric": proto.metric.value,
             "success_a": float(sa.mean()), "success_b": float(sb.mean()),
             "success_diff": float(sb.mean() - sa.mean()),
             "success_diff_ci": boot(lambda i: sb[i].mean() - sa[i].mean()),
             "only_a": m.only_a, "only_b": m.only_b, "mcnemar_p": m.pvalue}
        if proto.metric is Metric.FLIGHT_TIME:
            ta = np.array([ra[k]["flight_time"] for k in keys], float)
            tb = np.array([rb[k]["flight_time"] for k in keys], float)
            poss = np.array([ra[k]["possible_time"] for k in keys], float)
            e.update(ratio_a=float(ta.sum() / poss.sum()), ratio_b=float(tb.sum() / poss.sum()),
                     ratio_diff=float((tb.sum() - ta.sum()) / poss.sum()),
                     ratio_diff_ci=boot(lambda i: (tb[i].sum() - ta[i].sum()) / poss[i].sum()),
                     time_b_over_a=float(tb.sum() / ta.sum()),
                     time_b_over_a_ci=boot(lambda i: tb[i].sum() / ta[i].sum()))
            d = tb - ta
            from scipy import stats as ss
            e["wilcoxon_p"] = 1.0 if not np.any(d) else float(ss.wilcoxon(tb, ta).pvalue)
        if proto.metric is Metric.CRASH_SPEED:
            sp = [json.loads(ra[k]["params"])["approach_speed"] for k in keys]
            e["v50_a"] = _v50(sp, (~sa).tolist())
            e["v50_b"] = _v50(sp, (~sb).tolist())
            e["speeds"] = [min(sp), max(sp)]
        out.append(e)
    return out


def _f(x, nd=2):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def markdown(entries) -> str:
    lines = ["| protocol | heuristic | MPC | MPC - heuristic (95 % paired bootstrap) | McNemar exact p | pairs |",
             "|---|---|---|---|---|---|"]
    for e in entries:
        if e["metric"] == "flight_time":
            h, m = f"{_f(e['ratio_a'], 3)} (time ratio)", f"{_f(e['ratio_b'], 3)}"
            d = f"{e['ratio_diff']:+.3f} [{e['ratio_diff_ci'][0]:+.3f}, {e['ratio_diff_ci'][1]:+.3f}]"
            p = f"{e['mcnemar_p']:.2g} (survival); Wilcoxon {e['wilcoxon_p']:.2g}"
        else:
            h, m = f"{e['success_a']:.1%}", f"{e['success_b']:.1%}"
            d = f"{e['success_diff']:+.1%} [{e['success_diff_ci'][0]:+.1%}, {e['success_diff_ci'][1]:+.1%}]"
            p = f"{e['mcnemar_p']:.2g}"
        lines.append(f"| {e['protocol']} | {h} | {m} | {d} | {p} | {e['pairs']} |")
    cs = [e for e in entries if e["metric"] == "crash_speed"]
    if cs:
        lines += ["", "| protocol | speeds | heuristic 50 % crash speed (m/s, profile 95 %) | MPC |", "|---|---|---|---|"]
        for e in cs:
            def v(x):
                if x["speed"] is None:
                    return x["note"]
                return f"{x['speed']:.2f} [{_f(x['profile'][0])}, {_f(x['profile'][1])}]"
            lines.append(f"| {e['protocol']} | {e['speeds'][0]:.2f}-{e['speeds'][1]:.2f} | {v(e['v50_a'])} | {v(e['v50_b'])} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results")
    ap.add_argument("--a", default="thesis")
    ap.add_argument("--b", default="mpc")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--thesis-range", action="store_true", help="only the thesis's cells (no extended speeds)")
    ap.add_argument("--per-cell", metavar="PROTOCOL", help="one line per cell of this protocol")
    args = ap.parse_args(argv)
    rows = open_results(args.results).to_pylist()
    cells = {p: list(v.cells) for p, v in PROTOCOLS.items()} if args.thesis_range else None
    if args.per_cell:
        entries = []
        for c in PROTOCOLS[args.per_cell].cells:
            for e in summarise(rows, args.a, args.b, {args.per_cell: [c]}):
                if e["protocol"] == args.per_cell:
                    entries.append({**e, "protocol": f"{args.per_cell} {c}"})
    else:
        entries = summarise(rows, args.a, args.b, cells)
    md = markdown(entries)
    print(md)
    if args.json:
        args.json.write_text(json.dumps({"entries": entries, "markdown": md}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
