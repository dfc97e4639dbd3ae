"""``catchme compare``: the headline tables of two policies on the same seeds.

Reads a results folder (``catchme reproduce --policy thesis --policy mpc
--extended --out DIR`` writes ``DIR/results``) and prints, per protocol, both
success rates (flight-time ratios for the long tests), the difference B - A
with a paired bootstrap 95 % interval, the exact McNemar p and, for the
crash-speed protocols, each policy's 50 % crash speed; the statistics are
``catchme.eval.harness.analysis.headline``'s. docs/comparison/headline*.json are its
``--json`` output.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import out_file

_LABELS = {"thesis": "heuristic", "mpc": "MPC"}


def register(subparsers):
    """Add the ``compare`` subcommand."""
    p = subparsers.add_parser("compare", help="paired headline tables of two policies from a results folder",
                              description=plain(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", metavar="RESULTS_DIR",
                   help="results folder (the results/ that `catchme reproduce --out DIR` wrote, or DIR)")
    p.add_argument("--a", default="thesis", metavar="NAME",
                   help="policy A (default 'thesis': each protocol's thesis variant)")
    p.add_argument("--b", default="mpc", metavar="NAME", help="policy B (default mpc)")
    p.add_argument("--thesis-range", action="store_true", help="only the thesis's cells (no extended speeds, no extra cells)")
    p.add_argument("--per-cell", metavar="PROTOCOL", help="one line per cell of this protocol (thesis cells, then extra ones)")
    p.add_argument("--json", type=out_file, metavar="FILE", help="also write the entries and the table here")
    p.set_defaults(func=run)


def _results_dir(path: str) -> Path:
    p = Path(path)
    if not (p / "manifest.json").exists() and (p / "results" / "manifest.json").exists():
        return p / "results"  # the --out folder of catchme reproduce
    return p


def run(args) -> int:
    """Print (and with ``--json`` write) the headline of ``args.results``."""
    import json

    from catchme.eval.errors import UserError
    from catchme.eval.harness import analysis
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.store import open_results

    if args.per_cell is not None and args.per_cell not in PROTOCOLS:
        raise UserError(f"--per-cell {args.per_cell!r} is not a protocol; give one of {', '.join(PROTOCOLS)}")
    try:
        table = open_results(_results_dir(args.results))
    except ValueError as e:  # the store's ManifestMismatch / MixedTrees: not a usable folder
        raise UserError(str(e)) from None
    policies = set(table.column("policy").to_pylist()) if table.num_rows else set()
    for name in (args.a, args.b):
        if name != analysis.THESIS and name not in policies:
            raise UserError(f"no runs of policy {name!r} in {args.results}; "
                            f"it holds {', '.join(sorted(policies)) or 'no runs'}")
    if args.per_cell:
        entries = analysis.per_cell(table, args.per_cell, args.a, args.b, extra=not args.thesis_range)
    else:
        entries = analysis.headline(table, args.a, args.b,
                                    analysis.thesis_range() if args.thesis_range else None)
    if not entries:
        raise UserError(f"no paired runs of {args.a} and {args.b} in {args.results}: "
                        "run both on the same seeds (catchme reproduce --policy A --policy B)")
    md = analysis.headline_markdown(entries, _LABELS.get(args.a, args.a), _LABELS.get(args.b, args.b))
    print(md)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(analysis.jsonable({"entries": entries, "markdown": md}), indent=1))
    return 0
