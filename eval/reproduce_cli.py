"""``catchme reproduce``: re-run the thesis's tests as a statistical statement.

Runs the protocol cells (``eval.harness``) over many seeds, stores one row per
run under ``OUT/results`` (resumable), and writes ``OUT/report.md``,
``OUT/summary.json`` and ``OUT/figures``. With two or more ``--policy``
values every protocol is also compared pairwise on the same seeds.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from eval.harness import PROTOCOLS, SweepSettings, all_cells, run_sweep
from eval.harness.analysis import compare_policies, jsonable, summarise
from eval.harness.report import write_report

#: Runs per cell in ``--quick`` mode (crash-speed protocols: per speed step).
QUICK_RUNS, QUICK_SPEED_RUNS = 20, 5
THESIS = "thesis"


def register(subparsers) -> None:
    p = subparsers.add_parser("reproduce", help="re-run the thesis's eight tests and report",
                              description=__doc__)
    p.add_argument("--protocol", action="append", metavar="ID",
                   help=f"protocol(s) to run, repeatable or comma-separated (default all: {', '.join(PROTOCOLS)})")
    p.add_argument("--policy", action="append", metavar="NAME",
                   help="policy to run: 'thesis' (the variant the thesis used per protocol, default) "
                        "or a variant/controller name; repeat to compare policies on the same seeds")
    p.add_argument("--runs", type=int, metavar="N", help="runs per cell (default: 100, 20 per speed step)")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_RUNS} runs per cell, {QUICK_SPEED_RUNS} per speed step")
    p.add_argument("--out", default="out/reproduce", metavar="DIR", help="output directory (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address (default: local process pool)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all cores)")
    p.add_argument("--episode", default="sim", metavar="FN",
                   help="episode function: 'sim' (the simulator, default), 'toy' or module:function")
    p.add_argument("--master-seed", type=int, default=SweepSettings.master_seed, metavar="S")
    p.add_argument("--extended", action="store_true", help="add the harder cells (approach speeds to 4 m/s)")
    p.set_defaults(func=run)


def _protocols(values) -> list[str]:
    ids = [x.strip() for v in (values or []) for x in v.split(",") if x.strip()] or list(PROTOCOLS)
    unknown = [p for p in ids if p not in PROTOCOLS]
    if unknown:
        raise SystemExit(f"catchme reproduce: unknown protocol(s) {unknown}; known: {list(PROTOCOLS)}")
    return ids


def _runs(args):
    if args.runs is not None:
        return args.runs
    if args.quick:
        return {p: QUICK_SPEED_RUNS if v.metric.value == "crash_speed" else QUICK_RUNS for p, v in PROTOCOLS.items()}
    return None


def run(args) -> int:
    protocols = _protocols(args.protocol)
    policies = args.policy or [THESIS]
    cells = [c for pol in policies
             for c in all_cells(protocols, None if pol == THESIS else pol, extended=args.extended)]
    if args.episode == "sim":
        from eval.harness.simhook import wired

        ok, why = wired(cells[0])
        if not ok:
            print(f"catchme reproduce: the simulator is not wired to the harness yet ({why}).\n"
                  "Fill in eval/harness/simhook.py, or run the harness on its toy episode: --episode toy",
                  file=sys.stderr)
            return 2
    out = Path(args.out)
    settings = {}
    if args.episode == "sim":
        from eval.harness import simhook

        settings = simhook.settings()
    sweep = SweepSettings(master_seed=args.master_seed, runs=_runs(args), settings=settings,
                          progress=not args.json)
    executor = args.scheduler if args.scheduler else None
    if executor is None and args.workers:
        from eval.harness import LocalExecutor

        executor = LocalExecutor(args.workers)
    t0 = time.perf_counter()
    res = run_sweep(cells, args.episode, out / "results", sweep, executor=executor, command=sys.argv)
    summaries = summarise(res.table)
    comparisons = _comparisons(res.table, protocols, policies)
    manifest = json.loads((out / "results" / "manifest.json").read_text())
    path = write_report(summaries, out, comparisons, manifest)
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps(jsonable({"report": str(path), "runs": res.table.num_rows, "computed": res.computed,
                                   "reused": res.reused, "wall_time": wall, "protocols": summaries,
                                   "comparisons": comparisons}), indent=1, allow_nan=False))
    else:
        bad = [f"{s['protocol']} ({s['policy']})" for s in summaries if s["consistent"] is False]
        print(f"{res.table.num_rows} runs ({res.computed} new, {res.reused} reused) in {wall:.1f} s; "
              f"report: {path}")
        print("inconsistent with the thesis: " + (", ".join(bad) if bad else "none"))
    return 0


def _comparisons(table, protocols, policies) -> list[dict]:
    """First policy against each other one, per protocol, where both ran."""
    out = []
    for pid in protocols:
        names = [PROTOCOLS[pid].policies[0] if p == THESIS else p for p in policies]
        for other in dict.fromkeys(names[1:]):
            if other != names[0]:
                out.append(compare_policies(table, pid, names[0], other))
    return out
