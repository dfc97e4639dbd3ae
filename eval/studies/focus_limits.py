"""How the focus test's outcome depends on the circling person's radius and
speed: the share of runs that keep the person, beside the bearing rate the
yaw loop has to follow.

A person walking a circle of radius ``r`` at ``v`` sweeps ``v / r`` rad/s
round the drone; the focus PID's output is clamped at 80 deg/s (focus.c
``yaw_controller``, focus.py ``yaw_controller``; ``focus.yaw_limit``), so
above that rate no tuning keeps the person in front. The focus scenario's
walker circles at the focus logs' 0.78 m/s, slower where that would turn it
harder than the logs' walkers did (the calibration's ``circle_lateral_accel``:
0.5 m/s on the 0.5 m circle); the logs circle at 1.6-2.3 m only, so they
cannot say how fast a person circles at 0.5 m. This study flies the focus
protocol's cells (the harness's seeds and calibration, the protocol's
reading) with the walker's speed set in turn (the cap left out),
and scores them as the harness does (:func:`catchme.eval.harness.simhook`'s
focus rule: kept, or lost by SEARCH or by view).

``python -m catchme.eval.studies.focus_limits --runs 10`` (radii 0.5 and 1 m,
speeds 0.3-0.78 m/s; about 2 min on one core).
"""
from __future__ import annotations

import argparse
import math
from collections import Counter

#: The focus PID's clamp (deg/s): focus.c and focus.py ``yaw_controller``.
YAW_CLAMP_DEG = 80.0


def cell_scenario(radius: float, speed: float):
    """The focus cell at ``radius`` (m) and its scenario with the walker at
    exactly ``speed`` (m/s): the calibration's turn cap
    (``circle_lateral_accel``), which would slow a tight circle's walker below
    ``speed``, is left out."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.sim import calibration

    cells = {c.params["radius"]: c for c in PROTOCOLS["focus"].make_cells()}
    if radius not in cells:
        raise ValueError(f"radius {radius:g} m: the focus protocol has {', '.join(f'{r:g}' for r in sorted(cells))}")
    vals = {k: v for k, v in calibration.values().items() if k != "circle_lateral_accel"}
    vals["circle_speed"] = float(speed)
    return cells[radius], simhook.scenario_for(cells[radius], vals)


def cell_counts(radius: float, speed: float, runs: int) -> Counter:
    """Harness outcomes of ``runs`` seeds of the focus cell at ``radius`` with
    the walker at ``speed`` (m/s)."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.seeds import run_seed
    from catchme.eval.sim.runner import run_episode

    cell, sc = cell_scenario(radius, speed)
    out = Counter()
    for i in range(runs):
        tr = run_episode(sc, simhook.policy_for(cell), run_seed(20230601, cell, i))
        r = simhook.outcome_from(tr, cell)
        out[r["outcome"] + (f" ({r['lost_by']})" if r.get("lost_by") else "")] += 1
    return out


def table(radii, speeds, runs: int) -> list[str]:
    lines = ["| radius (m) | walker speed (m/s) | bearing rate (deg/s) | kept | outcomes |",
             "|---|---|---|---|---|"]
    for r in radii:
        for v in speeds:
            c = cell_counts(r, v, runs)
            rate = math.degrees(v / r)
            mark = " (above the clamp)" if rate > YAW_CLAMP_DEG else ""
            lines.append(f"| {r:g} | {v:g} | {rate:.0f}{mark} | {c.get('kept', 0)}/{runs} | "
                         + ", ".join(f"{k} {n}" for k, n in sorted(c.items())) + " |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--radii", default="0.5,1.0", help="focus cells' radii (m), comma-separated")
    ap.add_argument("--speeds", default="0.3,0.45,0.6,0.78", help="walker speeds (m/s), comma-separated")
    a = ap.parse_args(argv)
    try:
        radii = [float(x) for x in a.radii.split(",")]
        speeds = [float(x) for x in a.speeds.split(",")]
    except ValueError:
        ap.error("--radii and --speeds take comma-separated numbers")
    if a.runs < 1 or any(v <= 0 for v in speeds):
        ap.error("--runs must be at least 1 and every speed positive")
    try:
        print("\n".join(table(radii, speeds, a.runs)))
    except ValueError as e:
        ap.error(str(e))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
