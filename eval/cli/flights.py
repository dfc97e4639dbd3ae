"""``catchme flights``: the thesis's Vicon logs (shared/data/thesis-flights).

- ``atlas --out DIR``: docs/thesis-flights.md (``DIR`` + ``.md``), its figures
  (``DIR/*.png``) and every number in ``DIR/atlas.json``; see
  :mod:`catchme.eval.data.flights` (loader, yaw offset, corrected speeds) and
  :mod:`catchme.eval.studies.atlas` (per-run numbers, crash rule);
- ``replay --out DIR``: the avoidance runs flown in the simulator with the
  recorded helmet track, simulated vs recorded drone (:mod:`catchme.eval.cli.flights_replay`).

The top level stays light (argparse only); numpy and matplotlib load in :func:`run`.
"""
from __future__ import annotations

import argparse

#: ``catchme flights --help`` (plain text; the module docstring is for developers).
DESCRIPTION = """\
catchme flights: the thesis's Vicon logs (shared/data/thesis-flights).

- atlas --out DIR: per-run numbers, figures and corrected speeds; writes
  DIR.md, DIR/*.png and every number in DIR/atlas.json (docs/thesis-flights.md);
- replay --out DIR: the avoidance runs flown in the simulator with the
  recorded helmet track, simulated vs recorded drone (docs/simulator.md);
- probe --out DIR: controlled changes of the replay world, the first escape
  decisions and the escape and outcome agreement (docs/simulator.md).
"""


def register(subparsers) -> None:
    """Add the ``flights`` command and its ``atlas`` subcommand."""
    p = subparsers.add_parser("flights", help="the thesis's Vicon flight logs: atlas, replay, probe",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="flights_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])
    a = sub.add_parser("atlas", help="per-run numbers, figures and corrected speeds (docs/thesis-flights.md)",
                       description="Per-run numbers of the thesis's Vicon logs, the corrected speeds and the "
                       "figures: writes DIR.md, DIR/*.png and DIR/atlas.json (docs/thesis-flights.md is "
                       "`catchme flights atlas --out docs/thesis-flights`).")
    a.add_argument("--out", required=True, metavar="DIR",
                   help="figure and JSON folder; the Markdown goes to DIR.md (e.g. docs/thesis-flights)")
    a.add_argument("--data", default=None, metavar="DIR",
                   help="folder holding vicon/ (default $CATCHME_FLIGHTS, $CATCHME_SHARED/data/thesis-flights "
                        "or ../shared/data/thesis-flights)")
    a.set_defaults(func=run)
    from catchme.eval.cli.flights_replay import add_parser as add_replay  # argparse only, like this module

    add_replay(sub)
    from catchme.eval.cli.flights_probe import add_parser as add_probe

    add_probe(sub)


def run(args) -> int:
    """Write the atlas; returns the exit code."""
    from pathlib import Path

    from catchme.eval.errors import UserError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file; give a folder (the Markdown goes to {out}.md)")
    if args.data is not None and not (Path(args.data) / "vicon").is_dir():
        raise UserError(f"--data {args.data} has no vicon/ folder; give the thesis-flights folder")
    import argparse

    from catchme.eval.cli.validators import out_dir

    try:  # the folder and, beside it, DIR.md: checked before the atlas is computed
        out_dir(str(out))
    except argparse.ArgumentTypeError as e:
        raise UserError(f"--out {e}") from None
    out.mkdir(parents=True, exist_ok=True)
    md = write_atlas(out, args.data)
    print(f"wrote {md}, {out}/atlas.json and the figures in {out}/")
    return 0


def _f(x, nd=2):
    return "-" if x is None else f"{x:.{nd}f}"


def compute(root=None) -> dict:
    """Every number of the atlas (JSON-ready, plus ``_series`` for the figures)."""
    import numpy as np

    from catchme.eval.data import flights as F
    from catchme.eval.studies import atlas as A

    runs = F.list_runs(root)
    flights = {n: F.load_run(n, root) for n in runs}
    cleaning = {}
    for n, f in flights.items():
        cleaning[n] = {}
        for b in ("drone", "helmet"):
            body = getattr(f, b)
            g = body.gaps
            cleaning[n][b] = {"n": int(body.t.size), "t0": float(body.t[0]), "t1": float(body.t[-1]),
                              "median_dt_ms": float(np.median(np.diff(body.t)) * 1000),
                              "stale": body.dropped["stale"], "glitch": body.dropped["glitch"],
                              "gaps": int(len(g)), "longest_gap": float((g[:, 1] - g[:, 0]).max()) if len(g) else 0.0}
    yaw = F.estimate_yaw_offset(root)
    avoid = {n: A.avoidance_row(f) for n, f in flights.items() if f.group in ("avoid-stop", "avoid-through")}
    chases = {n: A.chase_row(f) for n, f in flights.items() if f.group in ("chase", "open-space", "maze")}
    focus = {}
    for n, f in flights.items():
        if f.group == "focus":
            c = A.chase_row(f)
            focus[n] = {"person_speed": c["person_speed"], "radius": c["separation"]}
    speeds = A.corrected_speeds(root)
    return {"runs": runs, "cleaning": cleaning, "yaw_offset": yaw, "avoidance": avoid, "chases": chases,
            "focus": focus, "corrected_speeds": speeds, "bias": A.bias_summary(speeds),
            "_flights": flights}


def write_atlas(out, root=None):
    """Compute, then write ``out.md``, ``out/atlas.json`` and the figures; returns the Markdown path."""
    import json
    from pathlib import Path

    out = Path(out)
    res = compute(root)
    _figures(res, out)
    for c in res["chases"].values():
        c.pop("_series")  # raw samples: figures only
    res.pop("_flights")
    (out / "atlas.json").write_text(json.dumps(res, indent=1, sort_keys=True) + "\n")
    md = out.with_suffix(".md") if out.suffix == "" else out.parent / (out.name + ".md")
    md.write_text(_markdown(res, out.name))
    return md


def _broken(body):
    """x, y of a body with NaN at its gaps, so a plot does not bridge them."""
    import numpy as np

    xy = body.pos[:, :2].copy()
    cut = np.flatnonzero(np.diff(body.t) > body.max_gap) + 1
    return np.insert(xy, cut, np.nan, axis=0).T


def _figures(res, out) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from catchme.eval.data import flights as F

    fl = res["_flights"]
    for group in ("avoid-stop", "avoid-through"):
        names = [n for n in res["runs"] if fl[n].group == group]
        fig, axs = plt.subplots(3, 4, figsize=(12, 9))
        for ax, n in zip(axs.flat, names):
            f, row = fl[n], res["avoidance"][n]
            ax.plot(*_broken(f.drone), lw=1, color="C0", label="drone")
            ax.plot(*_broken(f.helmet), lw=1, color="C1", label="helmet")
            r = F.reaction(f)
            ax.plot(*f.drone.pos[r.index, :2], "k^", ms=5)
            ax.plot(*f.helmet_at([r.t])[0, :2], "ko", ms=4)
            if row["crashed"]:
                i = np.searchsorted(f.drone.t, r.t + row["onset"])
                ax.plot(*f.drone.pos[min(i, f.drone.t.size - 1), :2], "rx", ms=9, mew=2)
            ax.set_title(f"{n}: {row['person_mean_runin']:.2f} m/s, {row['cause'] or 'avoided'}", fontsize=8)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=6)
        for ax in list(axs.flat)[len(names):]:
            ax.axis("off")
        axs.flat[0].legend(fontsize=6)
        fig.suptitle(f"{group}: top view (m, Vicon frame); triangle/dot: drone/helmet at the reaction, "
                     "x: crash onset", fontsize=9)
        fig.tight_layout()
        fig.savefig(out / f"tracks-{group}.png", dpi=90)
        plt.close(fig)
    chase_names = list(res["chases"])
    fig, axs = plt.subplots(1, len(chase_names), figsize=(4 * len(chase_names), 4))
    for ax, n in zip(np.atleast_1d(axs), chase_names):
        f = fl[n]
        ax.plot(*_broken(f.drone), lw=0.7, color="C0", label="drone")
        ax.plot(*_broken(f.helmet), lw=0.7, color="C1", label="helmet")
        ax.set_title(f"{n} ({f.group})", fontsize=9)
        ax.set_aspect("equal")
    np.atleast_1d(axs)[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "tracks-chases.png", dpi=90)
    plt.close(fig)
    # crash vs speed, both scales
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for k, (g, y0) in enumerate((("avoid-stop", 1.0), ("avoid-through", 0.0))):
        rows = [r for r in res["corrected_speeds"].values() if r["group"] == g]
        for r in rows:
            y = y0 + (0.15 if r["crashed"] else -0.15)
            ax.plot(r["corrected"], y, "o", color="C3" if r["crashed"] else "C2")
            if r["thesis"] is not None:
                ax.plot(r["thesis"], y, "s", mfc="none", color="gray")
            ax.plot(r["thesis_metric"], y, "|", color="k", ms=8)
    ax.set_yticks([-0.15, 0.15, 0.85, 1.15], ["through: avoided", "through: crashed", "stop: avoided", "stop: crashed"])
    ax.set_xlabel("approach speed (m/s)\ndots: corrected (logged time); squares: thesis Fig. 5.4; bars: script replica",
                  fontsize=8)
    ax.set_title("Crash vs the person's run-in speed (red: crashed)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "crash-vs-speed.png", dpi=100)
    plt.close(fig)
    # distributions of the chases
    fig, axs = plt.subplots(1, 3, figsize=(13, 3.6))
    for key, ax, lab in zip(("person_speed", "separation", "closing_speed"), axs,
                            ("person speed (m/s)", "separation (m)", "closing speed (m/s)")):
        for n, c in res["chases"].items():
            x = c["_series"][key]
            ax.hist(x[np.isfinite(x)], bins=40, histtype="step", density=True, label=n)
        ax.set_xlabel(lab)
    axs[0].legend(fontsize=7)
    fig.suptitle("Chases: drone airborne, helmet tracked", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "distributions.png", dpi=100)
    plt.close(fig)


def _markdown(res, figdir: str) -> str:
    from catchme.eval.data import flights as F
    from catchme.eval.studies import atlas as A

    y, b = res["yaw_offset"], res["bias"]
    L = ["# The thesis's flights: an atlas of its Vicon logs", "",
         "Generated by `catchme flights atlas --out docs/thesis-flights` from "
         "shared/data/thesis-flights/vicon (the author's `data/*vicon.csv`; not in this repository). "
         f"Every number below is in `{figdir}/atlas.json`. Loader: `eval/data/flights.py`; per-run numbers and "
         "the crash rule: `eval/studies/atlas.py`.", "",
         "## Cleaning", "",
         "Per body, sample times from the logged ms (never a nominal rate); incomplete rows dropped; "
         f"stale first rows (next sample further than {F.MAX_SPEED:g} m/s away) dropped; orientation "
         f"glitches (1-2 samples rotated > {F.GLITCH_DEG:g} deg from the last kept sample that return "
         f"within {F.GLITCH_DEG / 2:g} deg) dropped; intervals longer than {F.MAX_GAP:g} s are gaps, "
         "never interpolated or differenced across. Speeds: central difference over "
         f"{F.SPEED_SPAN:g} s of logged time.", "",
         "| run | group | drone n | drone dt median (ms) | stale | glitches | gaps (longest s) | helmet n | "
         "helmet starts (s) | helmet dt median (ms) | glitches | gaps (longest s) |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in res["runs"]:
        d, h = res["cleaning"][n]["drone"], res["cleaning"][n]["helmet"]
        L.append(f"| {n} | {F.group_of(n)} | {d['n']} | {d['median_dt_ms']:.0f} | {d['stale']} | {d['glitch']} | "
                 f"{d['gaps']} ({d['longest_gap']:.1f}) | {h['n']} | {h['t0']:.1f} | {h['median_dt_ms']:.0f} | "
                 f"{h['glitch']} | {h['gaps']} ({h['longest_gap']:.1f}) |")
    L += ["", "## Yaw offset: the Vicon body's x axis vs the front sensor", "",
          "Method: in the avoidance runs the person walks at the drone's front sensor; at the drone's "
          f"reaction (first sample {F.REACTION_MOVE:g} m from its hover point, the hover point being its median "
          f"position over the {F.HOVER_WINDOW:g} s before the helmet comes within {F.NEAR:g} m) the helmet's "
          "bearing in the Vicon body frame is the front sensor's bearing.",
          f"Over the {len(y['per_run'])} avoid-stop and avoid-through runs: circular mean "
          f"**{y['mean_deg']:.1f} deg** (counter-clockwise from the Vicon x axis), circular std "
          f"{y['std_deg']:.1f} deg, range {y['min_deg']:.1f} to {y['max_deg']:.1f} deg "
          f"(`catchme.eval.data.flights.YAW_OFFSET_DEG` = {F.YAW_OFFSET_DEG}). Sensor heading = Vicon yaw + offset. "
          "The Crazyflie's arms sit at 45 deg to its x axis, so a body defined along an arm would give "
          "this offset; the spread includes where the person aimed.", "",
          "## Avoidance runs", "",
          "Person speeds are the helmet's horizontal speed: peak (from the walk's onset on), mean over the run-in "
          f"(walk onset, first sample faster than {F.WALK_ONSET:g} m/s, to the drone's reaction: path length / logged "
          "time) and at 1 m (first helmet sample within 1 m of the drone). Reaction distance: the helmet's "
          f"horizontal distance at the reaction. Escape angle: the drone's displacement from the hover point "
          f"{A.ESCAPE_SPAN:g} s after the reaction against the run-in direction (0 = straight on, away from the person; "
          "positive counter-clockwise). Escape speed: peak of the drone's horizontal speed and mean "
          f"(displacement / time) over those {A.ESCAPE_SPAN:g} s. Minimum separation: horizontal, helmet to drone, "
          "from 2 s before the reaction on.", "",
          f"**Crash rule.** Crashed if within {A.CRASH_WINDOW:g} s of the reaction the drone tilts beyond "
          f"{A.CRASH_TILT_DEG:g} deg or drops below z = {A.CRASH_Z:g} m (hover about 0.93 m). Cause: *contact* if the "
          f"separation was below {A.CONTACT_SEP:g} m in the {A.CONTACT_LEAD:g} s up to the onset; else *wall* "
          f"(avoid-through only) if the drone is within {A.WALL_MARGIN:g} m of, or past, the line across the "
          "approach through the helmet's farthest point; else *loss of control* after the dodge. On avoid-stop this "
          "rule finds exactly the thesis's three crashes (approach5, 7, 10).", "",
          "| run | group | person peak | mean run-in | at 1 m | reaction distance (m) | escape angle (deg) | "
          "escape peak | escape mean | min separation (m) | outcome | onset after reaction (s) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, r in res["avoidance"].items():
        L.append(f"| {n} | {r['group']} | {_f(r['person_peak'])} | {_f(r['person_mean_runin'])} | "
                 f"{_f(r['person_at_1m'])} | {_f(r['reaction_distance'])} | {r['escape_angle_deg']:.0f} | "
                 f"{_f(r['escape_peak'])} | {_f(r['escape_mean'])} | {_f(r['min_separation'])} | "
                 f"{r['cause'] or 'avoided'} | {_f(r['onset'])} |")
    L += ["", f"![tracks avoid-stop]({figdir}/tracks-avoid-stop.png)", "",
          f"![tracks avoid-through]({figdir}/tracks-avoid-through.png)", "",
          "## The thesis's speeds, corrected", "",
          "The author's script (`plotter/main.py`, `viconPlotter`) averages the helmet's step between "
          "successive samples, positions truncated to whole centimetres, and multiplies by 0.5, i.e. divides by "
          "an assumed 20 ms per sample; the window (`start_index`, `end_index`) was set by hand and is not in the "
          "script. Run on the whole log it gives about half the published numbers; run on the run-in (walk onset "
          "to the drone's reaction) it reproduces the published avoid-stop speeds: replica / published median "
          f"{b['script_replica_over_published']['median']:.3f} (range {b['script_replica_over_published']['min']:.3f}-"
          f"{b['script_replica_over_published']['max']:.3f}); the three crashed runs deviate most (the author's "
          "window there likely ran on past the reaction). The corrected speed is the same run-in's path length "
          "over its logged time (helmet samples about 25 ms apart, not 20).", "",
          f"**Bias.** corrected / published (avoid-stop, {b['corrected_over_published']['n']} runs): median "
          f"**{b['corrected_over_published']['median']:.3f}**, range {b['corrected_over_published']['min']:.3f}-"
          f"{b['corrected_over_published']['max']:.3f}. corrected / script metric on the same window (pure timing "
          f"bias): avoid-stop median {b['corrected_over_metric_avoid-stop']['median']:.3f} "
          f"({b['corrected_over_metric_avoid-stop']['min']:.3f}-{b['corrected_over_metric_avoid-stop']['max']:.3f}), "
          f"avoid-through {b['corrected_over_metric_avoid-through']['median']:.3f} "
          f"({b['corrected_over_metric_avoid-through']['min']:.3f}-{b['corrected_over_metric_avoid-through']['max']:.3f}). "
          "The thesis's speeds are inflated by about 1.25.", "",
          "| run | group | thesis (Fig. 5.4) | script replica | corrected (m/s) | corrected / thesis | mean helmet dt (ms) "
          "| crashed |", "|---|---|---|---|---|---|---|---|"]
    for n, r in res["corrected_speeds"].items():
        ratio = r["corrected"] / r["thesis"] if r["thesis"] else None
        L.append(f"| {n} | {r['group']} | {_f(r['thesis'])} | {_f(r['thesis_metric'])} | {_f(r['corrected'])} | "
                 f"{_f(ratio, 3)} | {r['mean_dt'] * 1000:.1f} | {'yes' if r['crashed'] else 'no'} |")
    L += ["", "Crashed: the published outcome for avoid-stop (the file order is the figure's order; the crash rule "
          "above agrees), the crash rule for avoid-through.",
          "**Avoid-through** does not match its published list: the replica gives "
          f"{min(r['thesis_metric'] for r in res['corrected_speeds'].values() if r['group'] == 'avoid-through'):.2f}-"
          f"{max(r['thesis_metric'] for r in res['corrected_speeds'].values() if r['group'] == 'avoid-through'):.2f} "
          "against the published 0.8-2.6, and the logged crashes (approachThrough2, 5, 10) are not the fastest runs "
          "(two lose height about 3.5 s after the dodge, far from the person). These logs may not be the runs of "
          "the figure. **Avoid-wall** has no logs. For both, the harness's corrected scale "
          "(`CrashSpeedResult.runs_corrected` in eval/harness/protocols.py) is the thesis's speeds times the "
          f"avoid-stop median ratio {b['corrected_over_published']['median']:.3f}: an assumption (one "
          "sampling rate and one window rule for all three tests), stated beside every use.", "",
          f"![crash vs speed]({figdir}/crash-vs-speed.png)", "",
          "## Chases", "",
          "Drone airborne (z > 0.5 m) and helmet tracked (gaps excluded). Closing speed: minus the separation's "
          f"time derivative over {F.SPEED_SPAN:g} s of logged time (positive = closing).", "",
          "| run | group | tracked (s) | person speed p10/p50/p90 (max) | separation p10/p50/p90 (min) | "
          "closing speed p10/p50/p90 (max) | time within 1.0 m (episodes) | within 0.5 m (episodes) |",
          "|---|---|---|---|---|---|---|---|"]

    def q(d):
        return f"{d['p10']:.2f}/{d['p50']:.2f}/{d['p90']:.2f} ({d['max']:.2f})"
    for n, c in res["chases"].items():
        c1, c5 = c["close"]["1.0"], c["close"]["0.5"]
        L.append(f"| {n} | {c['group']} | {c['tracked_s']:.1f} | {q(c['person_speed'])} | "
                 f"{c['separation']['p10']:.2f}/{c['separation']['p50']:.2f}/{c['separation']['p90']:.2f} "
                 f"({c['separation']['min']:.2f}) | "
                 f"{q(c['closing_speed'])} | {100 * c1['fraction']:.1f} % = {c1['seconds']:.1f} s ({c1['episodes']}) | "
                 f"{100 * c5['fraction']:.1f} % = {c5['seconds']:.1f} s ({c5['episodes']}) |")
    L += ["", f"![chase tracks]({figdir}/tracks-chases.png)", "", f"![distributions]({figdir}/distributions.png)", "",
          "## Focus runs", "", "| run | person speed p10/p50/p90 (max) | radius p10/p50/p90 |", "|---|---|---|"]
    for n, c in res["focus"].items():
        r = c["radius"]
        L.append(f"| {n} | {q(c['person_speed'])} | {r['p10']:.2f}/{r['p50']:.2f}/{r['p90']:.2f} |")
    return "\n".join(L) + "\n"
