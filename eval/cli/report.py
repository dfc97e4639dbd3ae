"""``catchme report DIR``: re-render the report of a results folder.

Reads ``DIR/results`` (or ``DIR`` itself when it holds ``manifest.json``)
without writing to it, so a read-only folder works; checks that each
(protocol, policy) has rows from one source tree; writes ``report.md``,
``summary.json`` and ``figures/`` into ``--out`` (default: ``DIR``).
Exit codes as for ``catchme reproduce``.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import out_dir


def register(subparsers) -> None:
    p = subparsers.add_parser("report", help="re-render the report of a results folder",
                              description=plain(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", metavar="DIR", help="what `catchme reproduce --out` wrote (or its results/)")
    p.add_argument("--out", type=out_dir, metavar="OUT", help="where to write the report (default: DIR)")
    p.add_argument("--policy", action="append", metavar="LABEL",
                   help="report only these of the sweep's policy labels (as given to `catchme reproduce "
                        "--policy`), repeatable; default all")
    p.set_defaults(func=run)


def protocols_of(manifest: dict, table) -> list:
    """The sweep's protocols: registered ids, scenario files still present,
    else rebuilt from the rows (``analysis.protocol_for``)."""
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.analysis import protocol_for
    from catchme.eval.harness.protocols import scenario_protocol

    listed = manifest.get("protocols") or [{"id": c["protocol"], "scenario": c.get("scenario", c["protocol"])}
                                           for c in manifest.get("cells", [])]
    ids = list(dict.fromkeys([p["id"] for p in listed] + table["protocol"].to_pylist()))
    scen = {p["id"]: p.get("scenario", "") for p in listed}
    rows = table.to_pylist()
    out = []
    for pid in ids:
        if pid in PROTOCOLS:
            out.append(PROTOCOLS[pid])
        elif Path(scen.get(pid, "")).is_file():
            out.append(scenario_protocol(scen[pid]))
        else:
            out.append(protocol_for(pid, [r for r in rows if r["protocol"] == pid]))
    return out


def _only(table, protocols, policies, labels):
    """The rows and labels of the named policy labels only (one-line error for others)."""
    import pyarrow as pa

    from catchme.eval.errors import UserError
    from catchme.eval.cli.reproduce import policy_name

    known = [label for label, _ in policies]
    unknown = [x for x in labels if x not in known]
    if unknown:
        raise UserError(f"--policy {unknown[0]!r} is not a policy of this sweep; it has {', '.join(known)}")
    keep = [(label, ref) for label, ref in policies if label in labels]
    names = {(p.id, policy_name(label, p)) for label, _ in keep for p in protocols}
    mask = [(r, q) in names for r, q in zip(table["protocol"].to_pylist(), table["policy"].to_pylist())]
    return table.filter(pa.array(mask, type=pa.bool_())), keep


def run(args) -> int:
    import json

    from catchme.eval.errors import EXIT_FAILED, UserError
    from catchme.eval.harness.store import ManifestMismatch, MixedTrees, open_results
    from catchme.eval.cli.reproduce import render, verdict_exit

    root = Path(args.dir)
    results = root if (root / "manifest.json").is_file() else root / "results"
    if not (results / "manifest.json").is_file():
        raise UserError(f"{root}: no results here (expected {results}/manifest.json); "
                        "give the folder `catchme reproduce --out` wrote")
    base = root if results == root / "results" else root.parent
    out = Path(args.out) if args.out else base
    if not os.access(out if out.exists() else out.parent, os.W_OK):
        raise UserError(f"{out} is not writable; give --out for the report")
    try:
        table = open_results(results, strict=True)
        manifest = json.loads((results / "manifest.json").read_text())
        if not table.num_rows:
            raise UserError(f"{results} holds no runs (an interrupted first sweep?); run the sweep into "
                            f"{base} (catchme reproduce --out {base}) before reporting it")
        protocols = protocols_of(manifest, table)
        policies = [tuple(p) for p in manifest.get("policies", [])] or \
            [(p, "") for p in dict.fromkeys(table["policy"].to_pylist())]
        if args.policy:
            table, policies = _only(table, protocols, policies, args.policy)
        summaries, _, path = render(table, out, protocols, policies, results / "manifest.json")
    except MixedTrees as e:  # rows of two trees: the sweep's own command, run again, retires the stale ones
        from catchme.eval.harness.store import repair_hint

        raise UserError(f"{e}" + (f". {repair_hint(manifest)}" if "two source trees" in str(e) else "")) from None
    except (ManifestMismatch, OSError) as e:
        raise UserError(str(e)) from None
    print(f"{table.num_rows} rows from {results}; report: {path}")
    return verdict_exit(summaries, EXIT_FAILED, quick=bool(manifest.get("quick")))
