"""``catchme compare``: the headline tables of two policies on the same seeds.

Reads a results folder (``catchme reproduce --policy thesis --policy mpc
--extended --out DIR`` writes ``DIR/results``) and prints, per protocol, both
success rates (flight-time ratios for the long tests), the difference B - A
with a paired bootstrap 95 % interval, the exact McNemar p and, for the
crash-speed protocols, each policy's 50 % crash speed; the statistics are
``catchme.eval.harness.analysis.headline``'s. docs/comparison/headline*.json are its
``--json`` output.

Any folder with two or more policies on the same seeds works, its own
scenario files included. ``--a`` and ``--b`` are the labels given to
``catchme reproduce --policy`` (``thesis``: each protocol's thesis variant)
or the policy names of the rows; a wrong one is told the labels found. What
the table leaves out (pairs with an error, runs without a partner) is said
below it.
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
    p.add_argument("--a", metavar="NAME",
                   help="policy A: a label given to `catchme reproduce --policy` ('thesis': each protocol's "
                        "thesis variant) or a policy name of the rows (default: the sweep's first --policy, "
                        "else 'thesis')")
    p.add_argument("--b", metavar="NAME", help="policy B (default: the sweep's second --policy, else mpc)")
    p.add_argument("--thesis-range", action="store_true", help="only the thesis's cells (no extended speeds, no extra cells)")
    p.add_argument("--per-cell", metavar="PROTOCOL", help="one line per cell of this protocol (thesis cells, then extra ones)")
    p.add_argument("--json", type=out_file, metavar="FILE", help="also write the entries and the table here")
    p.set_defaults(func=run)


def _results_dir(path: str) -> Path:
    p = Path(path)
    if not (p / "manifest.json").exists() and (p / "results" / "manifest.json").exists():
        return p / "results"  # the --out folder of catchme reproduce
    return p


def labels(table, protocols: list, manifest: dict) -> dict[str, dict[str, str]]:
    """The policy labels of a results folder.

    The labels given to ``catchme reproduce --policy`` (noted in the
    manifest, in command order) come first, ``thesis`` standing for each
    protocol's thesis variant; then ``thesis`` and ``thesis-written`` when
    their rows are here; then
    every policy name of the rows stands for itself, unless a typed label
    has that name.

    Parameters
    ----------
    table : pyarrow.Table
        The folder's rows.
    protocols : list of Protocol
        The folder's protocols (``catchme.eval.cli.report.protocols_of``).
    manifest : dict
        The folder's manifest.

    Returns
    -------
    dict
        Label -> {protocol id: the policy's name in that protocol's rows},
        only where it has rows.
    """
    from catchme.eval.cli.reproduce import THESIS_LABELS, policy_name

    present = set(zip(table["protocol"].to_pylist(), table["policy"].to_pylist()))
    out: dict[str, dict[str, str]] = {}

    def add(label, name_of):
        m = {p.id: name_of(p) for p in protocols if (p.id, name_of(p)) in present}
        if m:
            out.setdefault(label, m)

    for label, _ in manifest.get("policies") or []:
        add(label, lambda p, lab=label: policy_name(lab, p))
    for label in THESIS_LABELS:  # thesis, thesis-written: each protocol's variant, in either reading
        add(label, lambda p, lab=label: policy_name(lab, p))
    typed = set(out)
    for pid, pol in sorted(present):  # every name of the rows is a label of itself, unless typed for another
        if pol not in typed:
            out.setdefault(pol, {})[pid] = pol
    return out


def _describe(labels_: dict) -> str:
    """``thesis (avoid), mine``: each label, with the row names it stands for when they differ."""
    parts = []
    for label, m in labels_.items():
        names = sorted(set(m.values()))
        parts.append(label if names == [label] else f"{label} ({', '.join(names)})")
    return ", ".join(parts)


def run(args) -> int:
    """Print (and with ``--json`` write) the headline of ``args.results``."""
    import json

    from catchme.eval.cli.report import protocols_of
    from catchme.eval.errors import UserError
    from catchme.eval.harness import analysis
    from catchme.eval.harness.store import open_results

    results = _results_dir(args.results)
    try:
        table = open_results(results)
        manifest = json.loads((results / "manifest.json").read_text())
    except (ValueError, OSError) as e:  # ManifestMismatch / MixedTrees / a bad chunk: not a usable folder
        raise UserError(str(e)) from None
    if not table.num_rows:
        raise UserError(f"{args.results} holds no runs; run a sweep into it first "
                        "(catchme reproduce --policy A --policy B --out DIR)")
    protocols = protocols_of(manifest, table)
    found = labels(table, protocols, manifest)
    listed = [label for label, _ in manifest.get("policies") or []]
    if len({tuple(sorted(m.items())) for m in found.values()}) < 2:
        raise UserError(f"{args.results} holds one policy only ({_describe(found)}); compare needs two run on "
                        "the same seeds (catchme reproduce --policy A --policy B)")
    a = args.a or (listed[0] if len(listed) >= 2 else analysis.THESIS)
    b = args.b or (listed[1] if len(listed) >= 2 else "mpc")
    for opt, name in (("--a", a), ("--b", b)):
        if name not in found:
            default = "" if getattr(args, opt[2:]) else f" (the default {opt})"
            raise UserError(f"no runs of policy {name!r}{default} in {args.results}; it holds "
                            f"{_describe(found)}; give --a NAME --b NAME")
    if found[a] == found[b]:
        raise UserError(f"--a {a} and --b {b} are the same runs; give two different policies "
                        f"(this folder holds {_describe(found)})")
    by_id = {p.id: p for p in protocols}
    if args.per_cell is not None and args.per_cell not in by_id:
        raise UserError(f"--per-cell {args.per_cell!r} is not a protocol of {args.results}; "
                        f"give one of {', '.join(by_id)}")
    cells = analysis.thesis_range() if args.thesis_range else None
    if args.per_cell:
        entries = analysis.per_cell(table, args.per_cell, found[a], found[b], extra=not args.thesis_range,
                                    protocols=by_id)
    else:
        entries = analysis.headline(table, found[a], found[b], cells, protocols=by_id)
    if not entries:
        both = sorted(set(found[a]) & set(found[b]))
        where = (f"they share protocol(s) {', '.join(both)} but no seed without an error"
                 if both else f"{a} ran in {', '.join(found[a])}, {b} in {', '.join(found[b])}")
        raise UserError(f"no paired runs of {a} and {b} in {args.results} ({where}): "
                        "run both on the same seeds (catchme reproduce --policy A --policy B)")
    md = analysis.headline_markdown(entries, _LABELS.get(a, a), _LABELS.get(b, b))
    print(md)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(analysis.jsonable({"a": a, "b": b, "entries": entries, "markdown": md}),
                                        indent=1))
    return 0
