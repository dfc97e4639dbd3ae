"""``catchme flights replay``: fly the thesis's recorded avoidance runs with the recorded person.

For every avoid-stop / avoid-through Vicon log (or ``--runs``), writes a
scenario in the Vicon frame and the helmet track beside it into
``--out/scenarios/`` (from the shared data at run time: the tracks are never
part of the repository), flies it closed loop with the heuristic in the
avoid variant for each preset, and compares the simulated drone with the
recorded one (:mod:`catchme.eval.studies.flight_replay`). Writes ``replay.json`` and
``replay.md`` (per-run table and the summary against the issue's targets).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import nonneg_int, out_dir
from catchme.eval.errors import UserError

PRESETS = ("as_flown", "as_written")


def add_parser(subparsers):
    """Add ``replay`` to ``subparsers`` (``catchme flights``'s, :mod:`catchme.eval.cli.flights`)."""
    p = subparsers.add_parser("replay", help="fly the thesis's recorded avoidance runs with the "
                              "recorded helmet track; simulated vs recorded drone",
                              description=plain(__doc__),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", default=None, metavar="NAMES",
                   help="comma-separated runs (default: every approach* and approachThrough* log)")
    p.add_argument("--preset", default="both", choices=(*PRESETS, "both"),
                   help="the heuristic's reading (default both)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="episode seed of every run (default 0)")
    p.add_argument("--data", type=Path, default=None, metavar="DIR",
                   help="the thesis-flights folder holding vicon/ (default: $CATCHME_FLIGHTS, "
                        "$CATCHME_SHARED/data/thesis-flights or ../shared/data/thesis-flights)")
    p.add_argument("--out", type=out_dir, default=Path("replay-out"),
                   help="output folder, made if missing (default replay-out)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Prepare, fly and compare; returns the exit code."""
    import math

    from catchme.eval.studies import flight_replay as fr
    from catchme.eval.data import flights
    from catchme.eval.sim import load, run_episode
    from catchme.eval.cli.sim import make_policy

    root = args.data
    if root is not None and not (Path(root) / "vicon").is_dir():
        raise UserError(f"--data {root}: no vicon/ folder there; give the thesis-flights folder")
    all_runs = [n for n in flights.list_runs(root) if flights.group_of(n) in fr.GROUPS]
    names = all_runs if args.runs is None else [x.strip() for x in args.runs.split(",") if x.strip()]
    bad = [n for n in names if n not in all_runs]
    if bad or not names:
        raise UserError(f"--runs: {', '.join(bad) or 'none given'} not among the avoidance runs "
                        f"({', '.join(all_runs)})")
    presets = PRESETS if args.preset == "both" else (args.preset,)
    offset = flights.YAW_OFFSET_DEG
    # The room is measured on every avoidance log, whichever runs are flown.
    prepared = {}
    for n in all_runs:
        try:
            prepared[n] = fr.prepare(flights.load_run(n, root), math.radians(offset))
        except ValueError as e:
            if n in names:
                raise UserError(f"--runs: {e}") from None
            print(f"catchme flights: {n} left out of the room's measure: {e}", file=sys.stderr)
    rect = fr.room(prepared.values())
    out = Path(args.out)
    folder = out / "scenarios"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot make {folder}: {e.strerror}; give another --out") from None
    rows = {p: [] for p in presets}
    for n in names:
        run_ = prepared[n]
        sc = load(fr.write_run(run_, rect, folder))
        rec = fr.recorded_metrics(run_)
        for p in presets:
            traj = run_episode(sc, make_policy("heuristic", "avoid", p), args.seed, log_frames=False)
            sim = fr.simulated_metrics(traj, run_)
            rows[p].append({"run": n, "group": run_.group, "recorded": rec, "simulated": sim,
                            **fr.compare(rec, sim)})
        print(f"{n}: " + "; ".join(f"{p} {_short(rows[p][-1])}" for p in presets), file=sys.stderr)
    result = {
        "command": command(args),
        "seed": args.seed, "room": rect, "yaw_offset_deg": offset, "targets": fr.TARGETS,
        "window": {"lead": fr.LEAD, "tail": fr.TAIL},
        "crash_rule": {"recorded": "catchme.eval.studies.atlas.outcome", "simulated": "outcome other than survived"},
        "presets": {p: {"summary": fr.summarise(rows[p]), "runs": rows[p]} for p in presets},
    }
    (out / "replay.json").write_text(json.dumps(result, indent=2))
    (out / "replay.md").write_text(markdown(result))
    for p in presets:
        s = result["presets"][p]["summary"]
        print(f"{p}: median reaction error {_f(s['median_reaction_error'])} m, escape within 30 deg "
              f"{_pct(s['escape_within_30_share'])} of {s['escape_runs']}, outcome agreement "
              f"{_pct(s['outcome_agreement'])} "
              f"({s['runs']} runs) -> {out}/replay.md")
    return 0


def _short(r):
    s = r["simulated"]
    return f"reaction {_f(s['reaction_distance'])} m, {s['sim_outcome']}"


def command(args) -> str:
    """The command line that reproduces ``args``."""
    runs = "" if args.runs is None else f" --runs {args.runs}"
    data = "" if args.data is None else f" --data {args.data}"
    return (f"catchme flights replay{runs} --preset {args.preset} --seed {args.seed}{data} "
            f"--out {args.out}")


def _yes(x):
    return "yes" if x else "no"


def _pct(x):
    return "-" if x is None else f"{x:.0%}"


def _f(x, fmt="{:.2f}"):
    return "-" if x is None else fmt.format(x)


def markdown(result) -> str:
    """The summary per preset, then one per-run table: each cell the recorded
    value, then the simulated one per preset."""
    lines = [f"Replay of the thesis's avoidance runs (`{result['command']}`); room {result['room']}, "
             f"front sensor at Vicon yaw + {result['yaw_offset_deg']} deg.", ""]
    lines += ["| preset | runs | median reaction error (m) | escape within 30 deg | outcome agreement |",
              "|---|---|---|---|---|"]
    t = result["targets"]
    for p, v in result["presets"].items():
        s, m = v["summary"], v["summary"]["meets"]
        lines.append(f"| {p} | {s['runs']} | {_f(s['median_reaction_error'])} "
                     f"({'meets' if m['median_reaction_error'] else 'misses'} "
                     f"<= {t['median_reaction_error']}) "
                     f"| {_pct(s['escape_within_30_share'])} of {s['escape_runs']} "
                     f"({'meets' if m['escape_within_30_share'] else 'misses'} "
                     f">= {t['escape_within_30_share']:.0%}) | {_pct(s['outcome_agreement'])} "
                     f"({'meets' if m['outcome_agreement'] else 'misses'} >= {t['outcome_agreement']:.0%}) |")
    names = list(result["presets"])
    runs = [r["run"] for r in result["presets"][names[0]]["runs"]]
    by = {p: {r["run"]: r for r in v["runs"]} for p, v in result["presets"].items()}
    lines += ["", f"Per run, recorded / {' / '.join(names)}:", "",
              "| run | reaction distance (m) | escape angle at 1.5 s (deg) | peak speed (m/s) "
              "| min separation (m) | crashed | recorded cause | simulated outcome |",
              "|---|---|---|---|---|---|---|---|"]

    def cell(run, key, fmt="{:.2f}"):
        first = by[names[0]][run]["recorded"][key]
        vals = [first] + [by[p][run]["simulated"][key] for p in names]
        return " / ".join(_yes(x) if isinstance(x, bool) else _f(x, fmt) for x in vals)

    for n in runs:
        lines.append(f"| {n} | {cell(n, 'reaction_distance')} | {cell(n, 'escape_angle_deg', '{:.0f}')} "
                     f"| {cell(n, 'peak_speed')} | {cell(n, 'min_separation')} | {cell(n, 'crashed')} "
                     f"| {by[names[0]][n]['recorded']['cause'] or '-'} "
                     f"| {' / '.join(by[p][n]['simulated']['sim_outcome'] for p in names)} |")
    return "\n".join(lines) + "\n"
