"""Whether two ``catchme reproduce`` folders hold the same runs: for every
(protocol, cell, policy, seed) of either, the same outcome, flight time,
separation, diagnostics (``extra``), parameters and error, to the last bit.
What a run's rows may differ in by design is left out: the timing columns,
and the provenance (code version, source-tree digest, settings hash, and
which cast of the deck ran, ``extra``'s ``sensor_cast``).

The evidence that a faster path flies what the reference flew: the quick
reproduction at two revisions, or with two settings, then

    python -m catchme.eval.studies.same_rows DIR_A DIR_B

prints the count and the first differing runs, and exits 1 when any differ
(docs/simulator.md, "Speed").
"""
from __future__ import annotations

import argparse
import glob
import json
import sys
from pathlib import Path

#: What a run's row says about the flight (the rest is provenance and timing).
FLIGHT = ("outcome", "flight_time", "min_separation", "extra", "params", "error")
KEY = ("protocol", "cell", "policy", "seed")
#: ``extra`` entries that say which path ran, not what it flew.
PATH_RECORDS = ("sensor_cast",)


def _flight(row: dict) -> tuple:
    extra = row.get("extra")
    if isinstance(extra, str) and extra.startswith("{"):
        d = json.loads(extra)
        for k in PATH_RECORDS:
            d.pop(k, None)
        extra = json.dumps(d, sort_keys=True)
    return tuple(extra if k == "extra" else row.get(k) for k in FLIGHT)


def runs(folder) -> dict:
    """``{(protocol, cell, policy, seed): (outcome, flight_time, ...)}`` of a
    results folder (``DIR`` or ``DIR/results``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from catchme.eval.harness.store import comparable_rows

    root = Path(folder)
    if (root / "results").is_dir():
        root = root / "results"
    files = sorted(glob.glob(str(root / "**" / "*.parquet"), recursive=True))
    if not files:
        raise FileNotFoundError(f"{folder}: no result rows (give a catchme reproduce --out folder)")
    rows = comparable_rows(pa.concat_tables([pq.read_table(f) for f in files], promote_options="default"))
    return {tuple(r.get(k) for k in KEY): _flight(r) for r in rows}


def compare(a, b) -> dict:
    """Counts: runs in each folder, runs in both, identical ones, and the keys
    of up to ten that differ or are missing from one side."""
    ra, rb = runs(a), runs(b)
    both = ra.keys() & rb.keys()
    differ = sorted(k for k in both if ra[k] != rb[k])
    missing = sorted((ra.keys() ^ rb.keys()))
    return {"a": len(ra), "b": len(rb), "both": len(both), "identical": len(both) - len(differ),
            "differ": [list(k) for k in differ[:10]], "n_differ": len(differ),
            "missing": [list(k) for k in missing[:10]], "n_missing": len(missing)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.same_rows", description=__doc__.split("\n\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    args = ap.parse_args(argv)
    try:
        c = compare(args.a, args.b)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{c['a']} runs in {args.a}, {c['b']} in {args.b}, {c['both']} in both: {c['identical']} identical, "
          f"{c['n_differ']} differ, {c['n_missing']} in one folder only")
    for k in c["differ"]:
        print("  differs:", " / ".join(map(str, k)))
    for k in c["missing"]:
        print("  in one only:", " / ".join(map(str, k)))
    return 0 if c["n_differ"] == 0 and c["n_missing"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
