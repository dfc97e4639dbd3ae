"""``catchme scenarios``: list the shipped scenario files (``eval/scenarios/*.toml``).

One row per file: name, duration, the policy variant it is flown with, the
people and their behaviours, and the first line of its description. Each
file is parsed by the simulator's own loader, so a row is what ``catchme sim
--scenario NAME`` would fly; a file that does not parse is listed with its
one-line error.
"""
from __future__ import annotations

import json

from catchme.eval.cli.helptext import plain


def register(subparsers) -> None:
    """Add the ``scenarios`` subcommand."""
    p = subparsers.add_parser("scenarios", help="list the shipped scenarios (use with --scenario NAME)",
                              description=plain(__doc__))
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    p.set_defaults(func=run)


def rows() -> list[dict]:
    """The shipped scenarios, one dict per file, sorted by file name.

    Returns
    -------
    list of dict
        ``name``, ``file``, ``duration`` (s), ``variant``, ``people`` (behaviour
        names, one per person), ``description`` (first line); or ``name``,
        ``file`` and ``error`` for a file that does not parse.
    """
    from catchme.eval.sim.scenario import SCENARIO_DIR, ScenarioError, load

    out = []
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            sc = load(path)
        except ScenarioError as e:
            out.append({"name": path.stem, "file": str(path), "error": str(e)})
            continue
        desc = sc.description.strip().splitlines()
        out.append({"name": path.stem, "file": str(path), "duration": sc.duration,
                    "variant": sc.variant, "people": [p.behaviour for p in sc.people],
                    "description": desc[0] if desc else ""})
    return out


def _people(names: list[str]) -> str:
    if not names:
        return "nobody"
    counts = {n: names.count(n) for n in dict.fromkeys(names)}
    return ", ".join(f"{k} x{v}" if v > 1 else k for k, v in counts.items())


def run(args) -> int:
    table = rows()
    if args.json:
        print(json.dumps(table, indent=1))
        return 0
    w = max(len(r["name"]) for r in table) if table else 4
    print(f"{'NAME':<{w}}  {'DURATION':>8}  {'VARIANT':<7}  {'PEOPLE':<14}  DESCRIPTION")
    for r in table:
        if "error" in r:
            print(f"{r['name']:<{w}}  (does not parse: {r['error']})")
            continue
        print(f"{r['name']:<{w}}  {r['duration']:>6g} s  {r['variant']:<7}  {_people(r['people']):<14}  "
              f"{r['description']}")
    print(f"\n{len(table)} scenarios; fly one with `catchme sim --scenario NAME`.")
    return 0
