"""The harder cage cell beyond the thesis: chaser 3 m/s mean (3.5 m/s peaks), 60 s.

Runs heuristic (avoid) and MPC (avoid) on the same harness seeds (the
harness's SeedSequence scheme, cell id ``v3.0``), and writes
``OUT/cage-3ms.json`` and ``OUT/cage-3ms.md`` with the paired comparison
(McNemar exact on survival, paired bootstrap of flight-time ratios)::

    python scripts/compare_cage_fast.py --runs 100 --out docs/comparison
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.harness import SweepSettings, run_sweep  # noqa: E402
from eval.harness.analysis import compare_policies, jsonable, summarise  # noqa: E402
from eval.harness.protocols import Cell  # noqa: E402

PARAMS = {"room": (3.0, 3.0), "duration": 60.0, "pursuer_speed": 3.0, "pursuer_peak_speed": 3.5}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--out", default="docs/comparison")
    ap.add_argument("--results", default=None, help="results directory (default OUT/cage-3ms-results)")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    from eval.harness import LocalExecutor, simhook

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cells = [Cell("cage", "v3.0", pol, dict(PARAMS)) for pol in ("avoid", "mpc")]
    sweep = SweepSettings(runs=args.runs, settings=simhook.settings(), progress=True)
    t0 = time.perf_counter()
    res = run_sweep(cells, "sim", Path(args.results or out / "cage-3ms-results"), sweep,
                    executor=LocalExecutor(args.workers) if args.workers else None, command=sys.argv)
    summ = [s for s in summarise(res.table) if s["protocol"] == "cage"]
    cmp_ = compare_policies(res.table, "cage", "avoid", "mpc")
    doc = jsonable({"cell": {"protocol": "cage", "cell": "v3.0", "params": PARAMS}, "runs": args.runs,
                    "wall_time": time.perf_counter() - t0, "summaries": summ, "comparison": cmp_})
    (out / "cage-3ms.json").write_text(json.dumps(doc, indent=1))
    s = {x["policy"]: x for x in summ}
    lines = ["# Cage at 3 m/s mean (beyond the thesis)", "",
             f"`python scripts/compare_cage_fast.py --runs {args.runs} --out {args.out}`: 3 x 3 m cage, "
             "chaser 3 m/s mean, 3.5 m/s peaks, 60 s; paired seeds (harness scheme, cell `v3.0`).", "",
             "| policy | flight-time ratio | 95 % interval | survived |", "|---|---|---|---|"]
    for pol in ("avoid", "mpc"):
        x = s.get(pol, {})
        ci = x.get("ratio_ci") or [float("nan")] * 2
        lines.append(f"| {pol} | {x.get('ratio', float('nan')):.3f} | [{ci[0]:.3f}, {ci[1]:.3f}] | "
                     f"{cmp_.get('success_a' if pol == 'avoid' else 'success_b', float('nan')):.2f} |")
    if "time_ratio" in cmp_:
        lo, hi = cmp_["time_ratio_ci"]
        lines += ["", f"Paired: heuristic / MPC total flight time {cmp_['time_ratio']:.3f} [{lo:.3f}, {hi:.3f}], "
                      f"Wilcoxon p = {cmp_['wilcoxon_p']:.3g}; survival McNemar exact p = {cmp_['mcnemar_p']:.3g} "
                      f"(only heuristic {cmp_['only_a']}, only MPC {cmp_['only_b']}; {cmp_['pairs']} pairs)."]
    (out / "cage-3ms.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
