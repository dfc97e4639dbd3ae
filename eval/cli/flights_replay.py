"""``catchme flights replay``: fly the thesis's recorded runs again with the recorded person.

Groups (``--group``, default all): the avoid-stop and avoid-through runs
(approach*, approachThrough*: hover, the person walks at the drone; closed loop
from the hover to 4 s after the recorded reaction), the focus runs (yaw1, yaw2:
the person circles the hovering drone; variant focus), and short windows of the
chase logs (general1, test1, test2; variant full) and the maze log (maze1;
variant avoid): ``--window`` s each, the simulated drone started from the
recorded state (position, heading, velocity), up to ``--windows`` per log,
never across a tracking gap (``--at`` picks the starts).

For each run it writes a scenario and the helmet track beside it into
``--out/scenarios/`` (from the shared data at run time: the tracks are never
part of the repository), flies it with the heuristic for each preset, and
compares the simulated drone with the recorded one
(:mod:`catchme.eval.studies.flight_replay`, :mod:`catchme.eval.studies.replay_groups`).
``--flight FILE --room ROOM.toml`` replays any Vicon log in the thesis-flights
format in the room whose walls ROOM.toml's [room] table gives (``--group``
says what kind of run it is unless its name is a thesis run's). Writes
``replay.json`` and ``replay.md`` (per-group summaries, then per-run tables).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import nonneg_float, nonneg_int, out_dir, positive_float, positive_int
from catchme.eval.errors import UserError

PRESETS = ("as_flown", "as_python_controller", "as_written")
GROUP_CHOICES = ("avoid-stop", "avoid-through", "focus", "chase", "maze", "all")
AVOID = ("avoid-stop", "avoid-through")


def add_parser(subparsers):
    """Add ``replay`` to ``subparsers`` (``catchme flights``'s, :mod:`catchme.eval.cli.flights`)."""
    p = subparsers.add_parser("replay", help="fly the thesis's recorded runs (avoid, focus, chase and maze "
                              "windows) with the recorded helmet track; simulated vs recorded drone",
                              description=plain(__doc__),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--group", default="all", choices=GROUP_CHOICES,
                   help="which runs to fly (default all)")
    p.add_argument("--runs", default=None, metavar="NAMES",
                   help="comma-separated thesis runs (default: every run of --group)")
    p.add_argument("--flight", action="append", type=Path, default=None, metavar="FILE",
                   help="a Vicon log in the thesis-flights format to replay instead of the thesis's "
                        "(repeatable; needs --room)")
    p.add_argument("--room", type=Path, default=None, metavar="ROOM.toml",
                   help="a TOML file whose [room] table (as in a scenario file) gives the walls; "
                        "default the 7 x 7 m Vicon area (the avoid runs: with the measured +y wall)")
    p.add_argument("--window", type=positive_float, default=None, metavar="S",
                   help="chase and maze window length in s (default 3, at least 2)")
    p.add_argument("--windows", type=positive_int, default=None, metavar="K",
                   help="windows per chase or maze log, spread over its tracked time (default 8)")
    p.add_argument("--lead", type=nonneg_float, default=0.0, metavar="S",
                   help="chase and maze windows: first lead the simulated drone along the recorded path "
                        "for S s while the policy flies on the frames (its history); default 0")
    p.add_argument("--at", default=None, metavar="T[,T...]",
                   help="chase and maze window starts (log time, s) instead of the spread ones")
    p.add_argument("--preset", default="all", choices=(*PRESETS, "both", "all"),
                   help="the heuristic's reading: one, both (as_flown and as_written) or all three (default)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="episode seed of every run (default 0)")
    p.add_argument("--data", type=Path, default=None, metavar="DIR",
                   help="the thesis-flights folder holding vicon/ (default: $CATCHME_FLIGHTS, "
                        "$CATCHME_SHARED/data/thesis-flights or ../shared/data/thesis-flights)")
    p.add_argument("--out", type=out_dir, default=Path("replay-out"),
                   help="output folder, made if missing (default replay-out)")
    p.set_defaults(func=run)


def _select(args, flights, rg):
    """The flights to fly: ``[(flight, group)]``, and the avoid runs the room is measured on."""
    groups = rg.GROUPS if args.group == "all" else (args.group,)
    if args.flight:
        if args.runs is not None:
            raise UserError("--flight and --runs: give one or the other")
        if args.room is None:
            raise UserError("--flight needs --room ROOM.toml (the walls of the room it was flown in)")
        out, seen = [], set()
        for path in args.flight:
            f = flights.parse(path)  # a bad log: FlightLogError, one line naming it
            g = args.group if args.group != "all" else rg.REPLAY_GROUP.get(flights.GROUPS.get(f.name))
            if g is None:
                raise UserError(f"--flight {path}: give --group ({', '.join(rg.GROUPS)}): the kind of run "
                                f"is not known from its name {f.name!r}")
            if f.name in seen:
                raise UserError(f"--flight {path}: two flights named {f.name!r}; rename one")
            seen.add(f.name)
            out.append((f, g))
        return out, []
    root = args.data
    if root is not None and not (Path(root) / "vicon").is_dir():
        raise UserError(f"--data {root}: no vicon/ folder there; give the thesis-flights folder")
    known = [n for n in flights.list_runs(root) if rg.REPLAY_GROUP.get(flights.GROUPS.get(n)) in groups]
    names = known if args.runs is None else [x.strip() for x in args.runs.split(",") if x.strip()]
    bad = [n for n in names if n not in known]
    if bad or not names:
        what = "the thesis's runs" if args.group == "all" else f"the {args.group} runs"
        raise UserError(f"--runs: {', '.join(bad) or 'none given'} not among {what} ({', '.join(known)})")
    out = [(flights.load_run(n, root), rg.REPLAY_GROUP[flights.GROUPS[n]]) for n in names]
    avoid_all = ([flights.load_run(n, root) for n in flights.list_runs(root) if flights.GROUPS.get(n) in AVOID]
                 if any(g in AVOID for _, g in out) else [])
    return out, avoid_all


def _starts(args):
    if args.at is None:
        return None
    try:
        ts = [float(x) for x in args.at.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"--at {args.at}: expected comma-separated times in s, e.g. --at 12.5,30") from None
    if not ts:
        raise UserError("--at: no time given")
    return ts


def run(args) -> int:
    """Prepare, fly and compare; returns the exit code."""
    import math

    from catchme.eval.studies import flight_replay as fr
    from catchme.eval.studies import replay_groups as rg
    from catchme.eval.data import flights
    from catchme.eval.sim import ScenarioError, load, run_episode
    from catchme.eval.sim.scenario import read_room
    from catchme.eval.cli.sim import make_policy

    length = rg.WINDOW if args.window is None else args.window
    if length < rg.MIN_WINDOW:
        raise UserError(f"--window {length:g}: at least {rg.MIN_WINDOW:g} s (the chase statistics need it)")
    count = rg.WINDOWS if args.windows is None else args.windows
    starts = _starts(args)
    room_file = None
    if args.room is not None:
        try:
            room_file = read_room(args.room)
        except ScenarioError as e:
            raise UserError(f"--room: {e}") from None
    selected, avoid_all = _select(args, flights, rg)
    if starts is not None and not any(g in rg.WINDOW_VARIANT for _, g in selected):
        raise UserError("--at: window starts apply to the chase and maze groups only")
    presets = {"all": PRESETS, "both": ("as_flown", "as_written")}.get(args.preset, (args.preset,))
    offset = flights.YAW_OFFSET_DEG
    out = Path(args.out)
    folder = out / "scenarios"

    # Prepare every run first, so a bad one stops the command before any flight.
    jobs = []  # (group, name, scenario path, prepared object)
    prepared = {}
    for f in avoid_all:
        try:
            prepared[f.name] = fr.prepare(f, math.radians(offset))
        except ValueError as e:  # the room is measured on the usable avoidance logs
            print(f"catchme flights: {f.name} left out of the room's measure: {e}", file=sys.stderr)
    rect = fr.room(prepared.values()) if prepared else None
    plan = []
    for f, g in selected:
        if g in AVOID:
            try:
                run_ = prepared.get(f.name) or fr.prepare(f, math.radians(offset))
            except ValueError as e:
                raise UserError(f"{e}" if f.name in str(e) else f"{f.name}: {e}") from None
            if run_.drone.shape[0] < 2 or run_.duration <= 0:
                raise UserError(f"{f.name}: too short to replay")
            plan.append((g, f, run_))
        elif g == "focus":
            plan.append((g, f, None))
        else:
            wins = starts if starts is not None else rg.find_windows(f, length, count, args.lead)
            for t0 in wins:
                plan.append((g, f, rg.prepare_window(f, t0, length, offset, g, args.lead)))
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot make {folder}: {e.strerror}; give another --out") from None
    for g, f, obj in plan:
        if g in AVOID:
            room = room_file if room_file is not None else rect
            path = fr.write_run(obj, room, folder)
        elif g == "focus":
            path = rg.focus_scenario(f, folder, room_file)
        else:
            path = rg.write_window(obj, room_file or rg.default_room(g), folder)
        try:
            sc = load(path)
        except ScenarioError as e:  # e.g. the drone's start outside the given room
            where = f"--room {args.room}: " if room_file is not None else ""
            raise UserError(f"{where}{f.name}: {e}") from None
        jobs.append((g, f, obj, sc))

    groups = {}
    for g, f, obj, sc in jobs:
        grp = groups.setdefault(g, {p: [] for p in presets})
        if g in AVOID:
            rec = fr.recorded_metrics(obj)
        elif g == "focus":
            rec = rg.focus_recorded(f)
        else:
            rec = rg.window_metrics(obj)
        for p in presets:
            variant = "avoid" if g in AVOID else "focus" if g == "focus" else rg.WINDOW_VARIANT[g]
            traj = run_episode(sc, make_policy("heuristic", variant, p), args.seed, log_frames=False,
                               stop_on_crash=g in AVOID or g == "focus")
            if g in AVOID:
                sim = fr.simulated_metrics(traj, obj)
                grp[p].append({"run": f.name, "group": g, "recorded": rec, "simulated": sim, **fr.compare(rec, sim)})
            elif g == "focus":
                grp[p].append({"run": f.name, "group": g, "recorded": rec, "simulated": rg.focus_simulated(traj, f)})
            else:
                grp[p].append({"run": obj.name, "flight": f.name, "group": g, "t0": obj.t0, "length": obj.length,
                               "start_speed": float(math.hypot(*obj.velocity)),
                               "recorded": rec, "simulated": rg.window_metrics(obj, traj)})
        print(f"{g} {grp[presets[0]][-1]['run']}: done", file=sys.stderr)
    summarise = {"focus": rg.summarise_focus, "chase": rg.summarise_windows, "maze": rg.summarise_windows}
    result = {
        "command": command(args),
        "seed": args.seed, "yaw_offset_deg": offset, "targets": fr.TARGETS,
        "room": rect if room_file is None else room_file,
        "room_file": None if args.room is None else str(args.room),
        "window": {"lead": fr.LEAD, "tail": fr.TAIL},
        "windows": {"length": length, "per_log": count, "at": starts, "lead": args.lead,
                    "horizons": list(rg.HORIZONS)},
        "crash_rule": {"recorded": "catchme.eval.studies.atlas.outcome", "simulated": "outcome other than survived"},
        "groups": {g: {p: {"summary": summarise.get(g, fr.summarise)(rows), "rows": rows}
                       for p, rows in groups[g].items()} for g in rg.GROUPS if g in groups},
    }
    avoid_rows = {p: [r for g in AVOID if g in groups for r in groups[g][p]] for p in presets}
    if any(avoid_rows.values()):  # both avoid groups together, as before
        result["presets"] = {p: {"summary": fr.summarise(avoid_rows[p]), "runs": avoid_rows[p]} for p in presets}
    (out / "replay.json").write_text(json.dumps(result, indent=2, default=float))
    (out / "replay.md").write_text(markdown(result))
    for g, v in result["groups"].items():
        for p in presets:
            print(f"{g} {p}: {_line(g, v[p]['summary'])}", file=sys.stderr)
    print(f"-> {out}/replay.md", file=sys.stderr)
    return 0


def _line(g, s):
    if g in AVOID:
        return (f"median reaction error {_f(s['median_reaction_error'])} m, escape within 30 deg "
                f"{_pct(s['escape_within_30_share'])} of {s['escape_runs']}, outcome agreement "
                f"{_pct(s['outcome_agreement'])} ({s['runs']} runs)")
    if g == "focus":
        return (f"front share {_pct(s['front_share_recorded'])} real / {_pct(s['front_share_simulated'])} sim, "
                f"FOCUS entered {s['entered_focus_simulated']} of {s['runs']}")
    return (f"{s['windows']} windows: error at end {_f(s['error_at_end'])} m (recorded moved "
            f"{_f(s['displacement_at_end'])} m), end separation {_f(s['end_separation_recorded'])} / "
            f"{_f(s['end_separation_simulated'])} m")


def command(args) -> str:
    """The command line that reproduces ``args``."""
    parts = ["catchme flights replay", f"--group {args.group}"]
    if args.runs is not None:
        parts.append(f"--runs {args.runs}")
    for f in args.flight or ():
        parts.append(f"--flight {f}")
    if args.room is not None:
        parts.append(f"--room {args.room}")
    if args.lead:
        parts.append(f"--lead {args.lead:g}")
    for opt in ("window", "windows", "at"):
        if getattr(args, opt) is not None:
            parts.append(f"--{opt} {getattr(args, opt)}")
    parts += [f"--preset {args.preset}", f"--seed {args.seed}"]
    if args.data is not None:
        parts.append(f"--data {args.data}")
    parts.append(f"--out {args.out}")
    return " ".join(parts)


def _yes(x):
    return "yes" if x else "no"


def _pct(x):
    return "-" if x is None else f"{x:.0%}"


def _f(x, fmt="{:.2f}"):
    return "-" if x is None else fmt.format(x)


def markdown(result) -> str:
    """Per group: the summary per preset, then the per-run (per-window) table, each
    cell the recorded value, then the simulated one per preset."""
    room = (f"room {result['room_file']}" if result["room_file"] else
            "rooms: the avoidance runs' from their logs, the maze's plan from maze1 "
            "(catchme.eval.studies.maze_plan), else the 7 x 7 m Vicon area")
    lines = [f"Replay of the thesis's runs (`{result['command']}`); {room}, "
             f"front sensor at Vicon yaw + {result['yaw_offset_deg']} deg. Nothing is fitted here.", ""]
    for g, v in result["groups"].items():
        lines += [f"## {g}", ""]
        lines += (_avoid_md(result, g, v) if g in AVOID else _focus_md(v) if g == "focus"
                  else _windows_md(result, v))
        lines.append("")
    return "\n".join(lines)


def _avoid_md(result, g, v) -> list:
    t = result["targets"]
    lines = ["| preset | runs | median reaction error (m) | escape within 30 deg | outcome agreement "
             "| hover drift before the person, recorded / simulated (m) |",
             "|---|---|---|---|---|---|"]
    for p, pv in v.items():
        s, m = pv["summary"], pv["summary"]["meets"]
        lines.append(f"| {p} | {s['runs']} | {_f(s['median_reaction_error'])} "
                     f"({'meets' if m['median_reaction_error'] else 'misses'} "
                     f"<= {t['median_reaction_error']}) "
                     f"| {_pct(s['escape_within_30_share'])} of {s['escape_runs']} "
                     f"({'meets' if m['escape_within_30_share'] else 'misses'} "
                     f">= {t['escape_within_30_share']:.0%}) | {_pct(s['outcome_agreement'])} "
                     f"({'meets' if m['outcome_agreement'] else 'misses'} >= {t['outcome_agreement']:.0%}) "
                     f"| {_f(s.get('hover_drift_recorded'))} / {_f(s.get('hover_drift_simulated'))} |")
    names = list(v)
    runs = [r["run"] for r in v[names[0]]["rows"]]
    by = {p: {r["run"]: r for r in pv["rows"]} for p, pv in v.items()}
    lines += ["", f"Per run, recorded / {' / '.join(names)}:", "",
              "| run | reaction distance (m) | escape angle at 1.5 s (deg) | peak speed (m/s) "
              "| min separation (m) | hover drift (m) | crashed | recorded cause | simulated outcome |",
              "|---|---|---|---|---|---|---|---|---|"]

    def cell(run, key, fmt="{:.2f}"):
        first = by[names[0]][run]["recorded"][key]
        vals = [first] + [by[p][run]["simulated"][key] for p in names]
        return " / ".join(_yes(x) if isinstance(x, bool) else _f(x, fmt) for x in vals)

    for n in runs:
        lines.append(f"| {n} | {cell(n, 'reaction_distance')} | {cell(n, 'escape_angle_deg', '{:.0f}')} "
                     f"| {cell(n, 'peak_speed')} | {cell(n, 'min_separation')} | {cell(n, 'hover_drift')} "
                     f"| {cell(n, 'crashed')} "
                     f"| {by[names[0]][n]['recorded']['cause'] or '-'} "
                     f"| {' / '.join(by[p][n]['simulated']['sim_outcome'] for p in names)} |")
    return lines


def _focus_md(v) -> list:
    names = list(v)
    lines = ["| preset | runs | person within +-45 deg of the front, real / sim | heading rate vs bearing "
             "rate correlation, real / sim | entered FOCUS, real / sim |", "|---|---|---|---|---|"]
    for p, pv in v.items():
        s = pv["summary"]
        lines.append(f"| {p} | {s['runs']} | {_pct(s['front_share_recorded'])} / {_pct(s['front_share_simulated'])} "
                     f"| {_f(s['rate_corr_recorded'])} / {_f(s['rate_corr_simulated'])} "
                     f"| {s['entered_focus_recorded']} / {s['entered_focus_simulated']} of {s['runs']} |")
    lines += ["", f"Per run, recorded / {' / '.join(names)} (first FOCUS: simulated time, s):", "",
              "| run | tracked (s) | within +-45 deg | rate correlation | median abs bearing (deg) "
              "| entered FOCUS | first FOCUS (s) |", "|---|---|---|---|---|---|---|"]
    for i, r0 in enumerate(v[names[0]]["rows"]):
        rows = [v[p]["rows"][i] for p in names]

        def cell(key, fmt=_f):
            return " / ".join(fmt(x) for x in [r0["recorded"].get(key)] + [r["simulated"].get(key) for r in rows])

        lines.append(f"| {r0['run']} | {_f(r0['recorded']['tracked_s'], '{:.1f}')} | {cell('front_share', _pct)} "
                     f"| {cell('rate_corr')} | {cell('median_abs_bearing_deg', lambda x: _f(x, '{:.0f}'))} "
                     f"| {cell('entered_focus', _yes)} "
                     f"| {' / '.join(_f(r['simulated']['first_focus_s'], '{:.1f}') for r in rows)} |")
    return lines


def _windows_md(result, v) -> list:
    names = list(v)
    w = result["windows"]
    keys = [k for k in v[names[0]]["summary"] if k.startswith("error_at_")]
    head = " | ".join(f"error after {k[9:]}{'' if k.endswith('end') else ' s'} (m) [recorded moved]" for k in keys)
    lead = (f" after a {w['lead']:g} s lead-in along the recorded path (the policy flying on its frames)"
            if w.get("lead") else "")
    lines = [f"Windows of {w['length']:g} s, the simulated drone started from the recorded state{lead}.", "",
             f"| preset | windows (logs) | {head} | end separation, real / sim (m) | away from the person "
             "within 1 m, real / sim (m/s) [windows] | drone speed p50, real / sim (m/s) | simulated outcomes "
             "| simulated FOCUS at the start / ever |",
             "|---|---|" + "---|" * len(keys) + "---|---|---|---|---|"]
    for p, pv in v.items():
        s = pv["summary"]
        errs = " | ".join(f"{_f(s[k])} [{_f(s['displacement_at_' + k[9:]])}]" for k in keys)
        outs = ", ".join(f"{o} {n}" for o, n in s["sim_outcomes"].items())
        lines.append(f"| {p} | {s['windows']} ({', '.join(s['flights'])}) | {errs} "
                     f"| {_f(s['end_separation_recorded'])} / {_f(s['end_separation_simulated'])} "
                     f"| {_f(s['away_within_1m_recorded'])} / {_f(s['away_within_1m_simulated'])} "
                     f"[{s['away_windows_recorded']} / {s['away_windows_simulated']}] "
                     f"| {_f(s['speed_p50_recorded'])} / {_f(s['speed_p50_simulated'])} | {outs} "
                     f"| {s['focus_at_start']} / {s['entered_focus']} |")
    lines += ["", f"Per window, recorded / {' / '.join(names)} (error: simulated / each preset):", "",
              "| window | start speed (m/s) | recorded moved at end (m) | error at end (m) "
              "| end separation (m) | away within 1 m (m/s) | simulated outcome |",
              "|---|---|---|---|---|---|---|"]
    for i, r0 in enumerate(v[names[0]]["rows"]):
        rows = [v[p]["rows"][i] for p in names]

        def cell(key):
            return " / ".join(_f(x) for x in [r0["recorded"][key]] + [r["simulated"][key] for r in rows])

        lines.append(f"| {r0['run']} | {_f(r0.get('start_speed'))} | {_f(r0['recorded']['displacement_at']['end'])} "
                     f"| {' / '.join(_f(r['simulated']['error_at']['end']) for r in rows)} "
                     f"| {cell('end_separation')} | {cell('away_within_1m_p50')} "
                     f"| {' / '.join(r['simulated']['sim_outcome'] for r in rows)} |")
    return lines
