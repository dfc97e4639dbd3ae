"""How the simulated runs of a ``catchme reproduce`` folder ended, per cell.

``python -m catchme.eval.studies.outcomes DIR [PROTOCOL ...]`` reads ``DIR/results/chunks/*.parquet``
(the harness's rows; read only) and prints, per protocol, policy and cell, the
number of runs, the simulator's outcomes (``survived``, ``caught``,
``crash_wall``, ``motors_stopped``; the row's ``extra.sim_outcome``), the
harness's outcome labels (``success``, ``never_detected``, ``lost``, ...) and
the median flight time. It is the evidence behind the "why" of each row in
docs/reproduction.md. (Outside ``eval/sim`` on purpose: the harness digests
``eval/sim`` into every row's source tree, and a reader of rows must not
invalidate them.)
"""
from __future__ import annotations

import glob
import json
import sys
from collections import Counter
from pathlib import Path


def breakdown(folder, protocols=None) -> list[dict]:
    """One dict per (protocol, policy, cell): ``runs``, ``sim`` and ``harness``
    outcome counts, ``median_flight_time`` (s)."""
    import pandas as pd

    files = sorted(glob.glob(str(Path(folder) / "results" / "chunks" / "*.parquet")))
    if not files:
        raise FileNotFoundError(f"{folder}: no results/chunks/*.parquet (is it a catchme reproduce --out folder?)")
    df = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    if protocols:
        df = df[df["protocol"].isin(protocols)]
    out = []
    for (p, pol, cell), x in df.groupby(["protocol", "policy", "cell"], sort=True):
        sim = Counter(json.loads(e).get("sim_outcome", "-") if e else "-" for e in x["extra"])
        out.append({"protocol": p, "policy": pol, "cell": cell, "runs": len(x),
                    "sim": dict(sim.most_common()), "harness": dict(Counter(x["outcome"]).most_common()),
                    "median_flight_time": float(x["flight_time"].median())})
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("usage: python -m catchme.eval.studies.outcomes DIR [PROTOCOL ...]", file=sys.stderr)
        return 2
    try:
        rows = breakdown(argv[0], argv[1:] or None)
    except FileNotFoundError as e:
        print(f"catchme.eval.studies.outcomes: {e}", file=sys.stderr)
        return 2
    print("| protocol | policy | cell | runs | simulator outcomes | harness outcomes | median flight (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        sim = ", ".join(f"{k} {v}" for k, v in r["sim"].items())
        har = ", ".join(f"{k} {v}" for k, v in r["harness"].items())
        print(f"| {r['protocol']} | {r['policy']} | {r['cell']} | {r['runs']} | {sim} | {har} "
              f"| {r['median_flight_time']:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
