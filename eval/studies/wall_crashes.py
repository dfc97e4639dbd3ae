"""Wall crashes per policy and room (or cell) of ``catchme reproduce`` results.

    python -m catchme.eval.studies.wall_crashes OUT [OUT ...] [--protocol walls] [--by cell]

Reads each folder's rows (``catchme.eval.harness.store.open_results``, no tree check:
the rows of several sweeps may be counted side by side) and prints, per
policy and room, the runs, the wall crashes (outcome ``crash_wall``), the
catches, the survivors and the mean flight time. Rooms are the cell ids of
the walls protocol without the person (``l-room-lead`` -> ``l-room``).
With ``--paired A B`` the runs the two policies share (same cell, same run
index) are counted as a 2 x 2 table of wall crashes.
"""
from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from catchme.eval.harness.store import open_results


def _rows(folders, protocol):
    out = []
    for f in folders:
        p = Path(f)
        p = p / "results" if (p / "results" / "manifest.json").exists() else p
        out += [r for r in open_results(p, strict=False).to_pylist() if r["protocol"] == protocol]
    return out


def table(rows, by: str = "room") -> list[str]:
    groups = defaultdict(list)
    for r in rows:
        key = r["cell"].rsplit("-", 1)[0] if by == "room" else r["cell"]
        groups[(r["policy"], key)].append(r)
        groups[(r["policy"], "all")].append(r)
    lines = [f"| policy | {by} | runs | wall crashes | caught | survived | mean flight time (s) |",
             "|---|---|---|---|---|---|---|"]
    for (pol, key), g in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] == "all", kv[0][1])):
        n = len(g)
        wall = sum(r["outcome"] == "crash_wall" for r in g)
        caught = sum(r["outcome"] == "caught" for r in g)
        ok = sum(bool(r["success"]) for r in g)
        ft = sum(r["flight_time"] for r in g) / n
        lines.append(f"| {pol} | {key} | {n} | {wall} | {caught} | {ok} | {ft:.1f} |")
    return lines


def paired(rows, a: str, b: str) -> str:
    by = {(r["policy"], r["cell"], r["run_index"]): r["outcome"] == "crash_wall" for r in rows}
    keys = {(c, i) for p, c, i in by if p == a} & {(c, i) for p, c, i in by if p == b}
    n = defaultdict(int)
    for c, i in keys:
        n[(by[(a, c, i)], by[(b, c, i)])] += 1
    return (f"{len(keys)} shared runs: wall crash in both {n[(True, True)]}, only {a} {n[(True, False)]}, "
            f"only {b} {n[(False, True)]}, neither {n[(False, False)]}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--protocol", default="walls")
    ap.add_argument("--by", choices=("room", "cell"), default="room")
    ap.add_argument("--paired", nargs=2, metavar=("A", "B"))
    args = ap.parse_args(argv)
    rows = _rows(args.folders, args.protocol)
    print("\n".join(table(rows, args.by)))
    if args.paired:
        print(paired(rows, *args.paired))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
