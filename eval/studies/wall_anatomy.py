"""What the heuristic did in the frames before each wall crash, and whether
the simulated room holds the logged flights.

Two parts, both for one long protocol (``open-space`` by default):

1. **The crashes.** The harness's first ``--runs`` seeds of the protocol's
   first cell (the protocol's thesis reading, the harness's calibration).
   For every wall crash: where (distance to the nearest corner of the room's
   bounding box: the outer corners, not a maze's inner ones), the person's distance, and the last decision: the segment
   flown, whether the regularisation *kept* it (flown segment != the
   decision's new choice), its smoothed PoC and the new choice's. The C app's
   regularisation (avoidance.c ``regularization``) keeps the remembered
   segment when its PoC is within a threshold (0.075-0.35) of the smallest
   PoC; where every seen segment reads high, a segment whose wall is at arm's
   length stays within it.
2. **The room against the logs.** For each Vicon log of the protocol's group
   (``catchme.eval.data.flights``), the drone's farthest airborne excursion
   from its first airborne point along -x, +x, -y, +y, beside the simulated
   room's extent from the drone's start to each wall of its bounding box,
   less the drone's radius (for the maze, its outer walls only).
   A log that goes farther than the room allows flew where the simulated
   drone meets a wall (Vicon's axes taken as the room's; the start yaw is
   drawn per run, so a rotated room is as likely).

``python -m catchme.eval.studies.wall_anatomy [PROTOCOL] --runs 30`` (about a
minute for the open space on one core); ``--start-offset DX DY`` flies the
same runs with the starts moved (the room placed otherwise round them).
"""
from __future__ import annotations

import argparse
import math

import numpy as np

#: Logged groups of each long protocol's room.
LOG_GROUPS = {"open-space": ("open-space", "chase"), "maze": ("maze",)}
#: Airborne = above this height (m), as the chase studies take it.
AIRBORNE_Z = 0.4


def last_decision(tr) -> dict | None:
    """The last frame's decision before the end of ``tr`` in which the
    avoidance flew a segment: flown and chosen segment, their smoothed PoC,
    and how many frames in a row before it kept a segment."""
    diags = tr.diagnostics
    k = next((i for i in range(len(diags) - 1, -1, -1) if diags[i].get("segment") is not None), None)
    if k is None:
        return None
    d = diags[k]
    sm = np.asarray(d["smoothed"], dtype=float)
    kept_run = 0
    for i in range(k, -1, -1):
        di = diags[i]
        if di.get("segment") is None or di.get("segment") == di.get("min_segment"):
            break
        kept_run += 1
    return {"segment": int(d["segment"]), "choice": int(d["min_segment"]),
            "kept": d["segment"] != d["min_segment"], "poc_flown": float(sm[d["segment"]]),
            "poc_choice": float(sm[d["min_segment"]]), "kept_frames": kept_run,
            "frame_t": float(tr.frame_t[k])}


def crash_row(tr, box, run: int) -> dict:
    """One wall crash of run ``run``: where, the person's distance, the last decision."""
    x, y = tr.crash_point
    xmin, ymin, xmax, ymax = box
    corner = min(math.hypot(x - cx, y - cy) for cx in (xmin, xmax) for cy in (ymin, ymax))
    person = float(np.linalg.norm(tr.people[-1, 0] - tr.pose[-1, :2])) if tr.people.shape[1] else math.inf
    return {"run": run, "t": round(float(tr.flight_time), 1), "corner_m": corner, "person_m": person,
            **(last_decision(tr) or {})}


def crashes(protocol: str, runs: int, offset=(0.0, 0.0)) -> tuple[list[dict], float, dict]:
    """Wall-crash rows of the protocol's first cell over ``runs`` seeds, the
    share of the possible flight time flown, and the outcome counts.
    ``offset`` (m) moves the drone's and the people's starts together (the
    room placed otherwise round the start)."""
    from dataclasses import replace

    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.seeds import run_seed
    from catchme.eval.sim import calibration
    from catchme.eval.sim.runner import run_episode

    cell = PROTOCOLS[protocol].make_cells()[0]
    vals = calibration.values()
    sc = simhook.scenario_for(cell, vals)
    dx, dy = map(float, offset)
    if dx or dy:
        sc = replace(sc, start=(sc.start[0] + dx, sc.start[1] + dy),
                     people=tuple(replace(p, options={**p.options, "start": (p.options["start"][0] + dx,
                                                                            p.options["start"][1] + dy)})
                                  for p in sc.people))
    box = tuple(map(float, sc.world.bounds))
    rows, outcomes, flown = [], {}, 0.0
    for i in range(runs):
        tr = run_episode(sc, simhook.policy_for(cell), run_seed(20230601, cell, i))
        outcomes[tr.outcome] = outcomes.get(tr.outcome, 0) + 1
        flown += tr.flight_time
        if tr.outcome == "crash_wall":
            rows.append(crash_row(tr, box, i))
    return rows, flown / (runs * sc.duration), outcomes


def excursions(group_names, runs=None) -> list[dict]:
    """Per log of the groups: the farthest airborne excursion from the first
    airborne point along -x, +x, -y, +y (m)."""
    from catchme.eval.data import flights

    names = runs or [r for r in flights.list_runs() if flights.group_of(r) in group_names]
    out = []
    for name in names:
        f = flights.load_run(name)
        p = f.drone.pos
        ok = np.isfinite(p).all(axis=1) & (p[:, 2] > AIRBORNE_Z)
        if not ok.any():
            continue
        rel = p[ok, :2] - p[ok][0, :2]
        out.append({"log": name, "-x": float(-rel[:, 0].min()), "+x": float(rel[:, 0].max()),
                    "-y": float(-rel[:, 1].min()), "+y": float(rel[:, 1].max())})
    return out


def room_allowance(protocol: str, offset=(0.0, 0.0)) -> dict:
    """The simulated room from the drone's start (moved by ``offset``) to each
    wall of its bounding box, less the drone's radius (m), along -x, +x, -y, +y."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.sim import calibration

    cell = PROTOCOLS[protocol].make_cells()[0]
    sc = simhook.scenario_for(cell, calibration.values())
    xmin, ymin, xmax, ymax = map(float, sc.world.bounds)
    x0, y0 = float(sc.start[0]) + offset[0], float(sc.start[1]) + offset[1]
    r = sc.drone_radius
    return {"-x": x0 - xmin - r, "+x": xmax - x0 - r, "-y": y0 - ymin - r, "+y": ymax - y0 - r}


def report(protocol: str, runs: int, offset=(0.0, 0.0)) -> list[str]:
    rows, share, outcomes = crashes(protocol, runs, offset)
    moved = f", starts moved by ({offset[0]:+g}, {offset[1]:+g}) m" if any(offset) else ""
    lines = [f"{protocol}{moved}: {runs} runs, {share:.1%} of the flight time flown; outcomes "
             + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())), ""]
    if rows:
        lines += ["| run | crash at (s) | nearest corner (m) | person (m) | segment flown | kept | "
                  "its PoC | the new choice's PoC | frames kept before |", "|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            lines.append(f"| {r['run']} | {r['t']:.1f} | {r['corner_m']:.2f} | {r['person_m']:.2f} | "
                         f"{r.get('segment', '-')} | {'yes' if r.get('kept') else 'no'} | "
                         f"{r.get('poc_flown', math.nan):.2f} | {r.get('poc_choice', math.nan):.2f} | "
                         f"{r.get('kept_frames', 0)} |")
        kept = [r for r in rows if r.get("kept")]
        near = [r for r in rows if r["corner_m"] < 1.5]
        lines += ["", f"Kept a remembered segment in the last decision: {len(kept)} of {len(rows)} crashes "
                  f"(its PoC median {np.median([r['poc_flown'] for r in kept]) if kept else math.nan:.2f}); "
                  f"within 1.5 m of a corner: {len(near)} of {len(rows)}; person within 2 m: "
                  f"{sum(r['person_m'] < 2.0 for r in rows)} of {len(rows)}."]
    if protocol in LOG_GROUPS:
        try:
            ex = excursions(LOG_GROUPS[protocol])
        except Exception as e:  # the shared data absent: say so, measure nothing
            ex, why = [], str(e).splitlines()[0]
        else:
            why = "no log of the group found"
        allow = room_allowance(protocol, offset)
        lines += ["", "| log | -x (m) | +x (m) | -y (m) | +y (m) | beyond the simulated room |",
                  "|---|---|---|---|---|---|",
                  "| simulated room (start to wall, less the drone's radius) | "
                  + " | ".join(f"{allow[a]:.2f}" for a in ("-x", "+x", "-y", "+y")) + " | |"]
        for e in ex:
            over = [f"{a} by {e[a] - allow[a]:.2f} m" for a in ("-x", "+x", "-y", "+y") if e[a] > allow[a]]
            lines.append(f"| {e['log']} | " + " | ".join(f"{e[a]:.2f}" for a in ("-x", "+x", "-y", "+y"))
                         + f" | {', '.join(over) or 'no'} |")
        if not ex:
            lines.append(f"(logs not measured: {why})")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("protocol", nargs="?", default="open-space")
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--start-offset", type=float, nargs=2, default=(0.0, 0.0), metavar=("DX", "DY"),
                    help="move the drone's and the people's starts by DX, DY (m): the room placed otherwise")
    a = ap.parse_args(argv)
    from catchme.eval.harness.protocols import PROTOCOLS

    if a.protocol not in PROTOCOLS:
        ap.error(f"unknown protocol {a.protocol!r}; one of {', '.join(sorted(PROTOCOLS))}")
    print("\n".join(report(a.protocol, a.runs, tuple(a.start_offset))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
