"""``catchme flights probe``: why the replayed as-flown drone escapes where it
does (:mod:`catchme.eval.studies.probe`)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import out_dir


def add_parser(subparsers):
    """Add ``probe`` to ``catchme flights``'s subcommands."""
    from catchme.eval.studies import probe as P  # its CHANGES name the --change choices

    p = subparsers.add_parser("probe", help="controlled changes of the replay world: first escape "
                              "decisions, escape and outcome agreement", description=plain(P.__doc__),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--change", default="baseline", metavar="NAMES",
                   help=f"comma-separated changes (default baseline; 'all'): {', '.join(P.CHANGES)}")
    p.add_argument("--runs", default=None, metavar="NAMES",
                   help="comma-separated avoidance runs (default every approach* and approachThrough* log)")
    p.add_argument("--seeds", default="0,1,2", help="comma-separated episode seeds (default 0,1,2)")
    p.add_argument("--data", type=Path, default=None, metavar="DIR", help="the thesis-flights folder")
    p.add_argument("--rows", action="store_true", help="also measure ROW_FACTOR on the matrix-tof recordings")
    p.add_argument("--overshoot", action="store_true",
                   help="also list how far each avoid-stop person walked past the drone's hover point")
    p.add_argument("--out", type=out_dir, default=Path("probe-out"), help="output folder (probe.json, probe.md)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Probe and write ``probe.json`` and ``probe.md``; returns the exit code."""
    from catchme.eval.studies import probe as P
    from catchme.eval.errors import UserError

    changes = list(P.CHANGES) if args.change == "all" else [c.strip() for c in args.change.split(",") if c.strip()]
    bad = [c for c in changes if c not in P.CHANGES]
    if bad or not changes:
        raise UserError(f"--change: {', '.join(bad) or 'none given'} unknown; known: {', '.join(P.CHANGES)}")
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"--seeds: expected comma-separated integers, got {args.seeds!r}") from None
    from catchme.eval.studies import flight_replay as fr
    from catchme.eval.data import flights

    every = [n for n in flights.list_runs(args.data) if flights.group_of(n) in fr.GROUPS]
    runs = None if args.runs is None else [x.strip() for x in args.runs.split(",") if x.strip()]
    if runs is not None and (not runs or any(n not in every for n in runs)):
        raise UserError(f"--runs: {', '.join(n for n in runs if n not in every) or 'none given'} "
                        f"not among the avoidance runs ({', '.join(every)})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = P.probe(changes, seeds, args.data, out / "scenarios", runs)
    if args.rows:
        result["row_bias"] = P.row_bias_measured()
    if args.overshoot:
        result["overshoot"] = P.stop_overshoot(args.data)
    (out / "probe.json").write_text(json.dumps(result, indent=1))
    (out / "probe.md").write_text(P.markdown(result))
    print(P.markdown(result, runs=False), end="")
    print(f"-> {out}/probe.md", file=sys.stderr)
    return 0


