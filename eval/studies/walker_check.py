"""The fitted approach walkers against the recorded people, on outcomes, in
each recorded run's own geometry.

The harness's avoid-stop and avoid-through cells fly the fitted approach
walker (``eval/scenarios/avoid-stop.toml``, ``avoid-through.toml``: fitted on
the helmet tracks' speed profiles and stop points, never on outcomes) in a
room of their own. This study takes the room out of the question: for each
recorded run it flies the replay (:mod:`catchme.eval.studies.flight_replay`:
the recorded helmet, the drone where, how high and how tilted it hovered, the
Vicon area's walls) and, in the same scenario, the group's shipped walker in
place of the recorded person:

- started :data:`RUN_UP` m out along the line from the hover point through
  the helmet's first logged position, at rest (the walker ramps as fitted),
  ``t_start`` 0;
- at the run's own speed on the thesis's measure (the helmet's corrected mean
  run-in speed, :func:`catchme.eval.data.flights.thesis_speed`, the scale the
  harness's cells are on);
- the room widened only as far as the start needs (0.5 m round it).

A third flight puts the same walker, at the same speed, in the harness's own
cell (``catchme.eval.harness.simhook.scenario_for``: the shipped scenario's
room, hover point, heading and deck tilt), flown :data:`DURATION` s instead of
the cell's own length, so that the room's part is seen.

All fly the heuristic as flown (variant ``avoid``) on the same seeds and are
judged alike: crashed = any simulated outcome other than ``survived`` up to
:data:`catchme.eval.studies.flight_replay.TAIL` s after the drone's reaction
(for the replay that is its window's end). So the walker's outcomes are
out-of-sample twice: the walker never saw an outcome, and nothing here is
fitted.

``python -m catchme.eval.studies.walker_check --seeds 0,1,2`` (about 15 s on
one core).
"""
from __future__ import annotations

import argparse
import math
import re
import tempfile
import tomllib
from pathlib import Path

import numpy as np

#: m: where the synthetic walker starts, from the hover point (the cells' 5 m).
RUN_UP = 5.0
#: s: long enough for the slowest recorded run-in (0.8 m/s) to pass the drone and TAIL after.
DURATION = 14.0
#: How a simulated episode may end badly.
BAD = ("caught", "crash_wall", "motors_stopped")


def walker_options(group: str) -> dict:
    """The shipped scenario's first person of ``group`` (its approach walker's options)."""
    from catchme.eval.sim.scenario import SCENARIO_DIR
    return dict(tomllib.loads((Path(SCENARIO_DIR) / f"{group}.toml").read_text())["people"][0])


def synthetic_text(replay_text: str, hover, first_helmet, speed: float, options: dict, rect,
                   run_up: float = RUN_UP, duration: float = DURATION) -> str:
    """A replay scenario's text with its recorded person replaced by the walker ``options``.

    Parameters
    ----------
    replay_text : str
        :func:`catchme.eval.studies.flight_replay.scenario_text` of the run.
    hover, first_helmet : sequence of float
        The drone's hover point and the helmet's first logged position (x, y, m).
    speed : float
        The walker's speed on the run-in measure (m/s).
    options : dict
        The walker's scenario options (:func:`walker_options`); ``start``,
        ``speed`` and ``t_start`` are replaced.
    rect : sequence of float
        The replay's room rectangle [xmin, ymin, xmax, ymax]; widened to hold the start.
    """
    from catchme.eval.sim.replay import _toml_value

    if "[[people]]" not in replay_text or "rectangle = [" not in replay_text:
        raise ValueError("not a replay scenario: no [[people]] table or room rectangle")
    x, y = map(float, hover[:2])
    hx, hy = map(float, first_helmet[:2])
    d = math.hypot(hx - x, hy - y)
    if d <= 0.0:
        raise ValueError("the helmet's first position is the hover point: no direction to start from")
    sx, sy = x + run_up * (hx - x) / d, y + run_up * (hy - y) / d
    o = dict(options)
    o.update(start=[round(sx, 3), round(sy, 3)], speed=round(float(speed), 3), t_start=0.0)
    people = "[[people]]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in o.items())
    x0, y0, x1, y1 = map(float, rect)
    box = [min(x0, sx - 0.5), min(y0, sy - 0.5), max(x1, sx + 0.5), max(y1, sy + 0.5)]
    text = replay_text.split("[[people]]")[0]
    text = re.sub(r"rectangle = \[[^\]]*\]", "rectangle = [" + ", ".join(f"{v:.3f}" for v in box) + "]", text)
    text = re.sub(r"(?m)^duration = .*$", f"duration = {duration:g}", text)
    return text + people


def judged(traj, helmet, end=None) -> dict:
    """Reaction distance, escape angle (:func:`catchme.eval.studies.flight_replay.metrics`)
    and whether the episode ended badly within TAIL s of the reaction (or, without
    a reaction, at all; ``end``, when given, caps the window as the replay's does)."""
    from catchme.eval.studies import flight_replay as fr

    m = fr.metrics(traj.t, traj.pose[:, :2], helmet)
    bad = [t for t, kind, _ in traj.events if kind in BAD]
    limit = math.inf if m["reaction_time"] is None else m["reaction_time"] + fr.TAIL
    if end is not None:
        limit = min(limit, end)
    return {"crashed": bool(bad) and bad[0] <= limit + 1e-9, "reaction_distance": m["reaction_distance"],
            "escape_angle_deg": m["escape_angle_deg"]}


def cell_scenario(group: str, speed: float, duration: float = DURATION):
    """The harness's first cell of protocol ``group`` with its walker at
    ``speed`` (m/s, the run-in measure), calibrated as the harness flies it,
    flown ``duration`` s."""
    from dataclasses import replace

    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.sim import calibration

    cell = PROTOCOLS[group].make_cells()[0]
    cell = replace(cell, params={**cell.params, "approach_speed": float(speed)})
    return replace(simhook.scenario_for(cell, calibration.values()), duration=float(duration))


def check(seeds=(0, 1, 2), root=None, progress=None) -> list[dict]:
    """One row per recorded run: recorded outcome and metrics, then per seed the
    replay's, the synthetic walker's in the replay's geometry, and the same
    walker's in the harness's cell (``cell``)."""
    from catchme.eval.data import flights
    from catchme.eval.sim import load, run_episode
    from catchme.eval.studies import flight_replay as fr
    from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant

    names = [n for n in flights.list_runs(root) if flights.group_of(n) in fr.GROUPS]
    if not names:
        raise FileNotFoundError("no avoid-stop or avoid-through runs in the thesis flights")
    logs = {n: flights.load_run(n, root) for n in names}
    prepared = {n: fr.prepare(logs[n], math.radians(flights.YAW_OFFSET_DEG)) for n in names}
    rect = fr.room(prepared.values())
    folder = Path(tempfile.mkdtemp(prefix="catchme-walker-"))
    options = {g: walker_options(g) for g in fr.GROUPS}
    rows = []
    for n in names:
        r = prepared[n]
        replay = fr.write_run(r, rect, folder)
        speed = flights.thesis_speed(logs[n])["corrected"]
        syn = folder / f"{n}-walker.toml"
        syn.write_text(synthetic_text(replay.read_text(), r.hover, r.helmet[0, 1:3], speed, options[r.group], rect))
        sc_rep, sc_syn = load(replay), load(syn)
        rec = fr.recorded_metrics(r)
        sc_cell = cell_scenario(r.group, speed)
        row = {"run": n, "group": r.group, "speed": speed, "recorded": rec, "replay": [], "walker": [], "cell": []}
        for s in seeds:
            pol = HeuristicPolicy(HeuristicSettings.as_flown(), Variant("avoid"))
            tr = run_episode(sc_rep, pol, s, log_frames=False)
            row["replay"].append(judged(tr, r.helmet, end=r.duration))
            pol = HeuristicPolicy(HeuristicSettings.as_flown(), Variant("avoid"))
            tr = run_episode(sc_syn, pol, s, log_frames=False)
            row["walker"].append(judged(tr, np.column_stack([tr.t, np.asarray(tr.people)[:, 0, :]])))
            pol = HeuristicPolicy(HeuristicSettings.as_flown(), Variant("avoid"))
            tr = run_episode(sc_cell, pol, s, log_frames=False)
            row["cell"].append(judged(tr, np.column_stack([tr.t, np.asarray(tr.people)[:, 0, :]])))
        rows.append(row)
        if progress:
            progress(n)
    return rows


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else None


def _f(v, spec="{:.2f}"):
    return "-" if v is None else spec.format(v)


def summary_table(rows) -> list[str]:
    """Markdown, one line per group: runs, crashes and median reaction distance
    and escape angle, recorded / replayed / the walker."""
    lines = ["| group | runs (speeds, m/s) | crashed: recorded | replay (flights) | walker (flights) | "
             "walker in the harness's cell (flights) | "
             "median reaction distance (m): recorded / replay / walker / cell | median escape angle (deg): "
             "recorded / replay / walker / cell |", "|---|---|---|---|---|---|---|---|"]
    for g in dict.fromkeys(r["group"] for r in rows):
        rs = [r for r in rows if r["group"] == g]
        sp = [r["speed"] for r in rs]
        rep = [x for r in rs for x in r["replay"]]
        syn = [x for r in rs for x in r["walker"]]
        cel = [x for r in rs for x in r.get("cell", [])]
        lines.append(
            f"| {g} | {len(rs)} ({min(sp):.2f}-{max(sp):.2f}) | {sum(r['recorded']['crashed'] for r in rs)} of {len(rs)} | "
            f"{sum(x['crashed'] for x in rep)} of {len(rep)} | {sum(x['crashed'] for x in syn)} of {len(syn)} | "
            f"{sum(x['crashed'] for x in cel)} of {len(cel)} | "
            f"{_f(_median([r['recorded']['reaction_distance'] for r in rs]))} / "
            f"{_f(_median([x['reaction_distance'] for x in rep]))} / {_f(_median([x['reaction_distance'] for x in syn]))} / "
            f"{_f(_median([x['reaction_distance'] for x in cel]))} | "
            f"{_f(_median([r['recorded']['escape_angle_deg'] for r in rs]), '{:+.0f}')} / "
            f"{_f(_median([x['escape_angle_deg'] for x in rep]), '{:+.0f}')} / "
            f"{_f(_median([x['escape_angle_deg'] for x in syn]), '{:+.0f}')} / "
            f"{_f(_median([x['escape_angle_deg'] for x in cel]), '{:+.0f}')} |")
    return lines


def run_table(rows) -> list[str]:
    """Markdown, one line per run: speed, recorded outcome, crashes over the seeds."""
    lines = ["| run | speed (m/s) | recorded | replay crashed | walker crashed | walker reaction distance (m) | "
             "walker in the harness's cell crashed |", "|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["group"], r["speed"])):
        k = len(r["replay"])
        lines.append(f"| {r['run']} | {r['speed']:.2f} | {'crashed' if r['recorded']['crashed'] else 'avoided'} | "
                     f"{sum(x['crashed'] for x in r['replay'])} of {k} | {sum(x['crashed'] for x in r['walker'])} of {k} | "
                     f"{_f(_median([x['reaction_distance'] for x in r['walker']]))} | "
                     f"{sum(x['crashed'] for x in r.get('cell', []))} of {len(r.get('cell', []))} |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated seeds per run")
    a = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",")]
    except ValueError:
        ap.error(f"--seeds {a.seeds!r}: give comma-separated integers")
    rows = check(seeds)
    print("\n".join(summary_table(rows)))
    print()
    print("\n".join(run_table(rows)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
