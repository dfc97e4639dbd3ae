"""Why the MPC's avoid variant does worse than the heuristic's in the maze (diagnosis only).

Paired dev-seed runs (10000 + i, disjoint from the harness's evaluation
seeds) of ``HeuristicPolicy(variant='avoid')`` and ``mpc.MpcPolicy(variant='avoid')``
on the maze cell exactly as the harness builds it
(``eval.harness.simhook.scenario_for``, calibration included). Per episode:
outcome, flight time, where it ended, wall clearance, commanded / flown
speed, and per frame where the escape direction points (into a wall within
0.6 m, toward the person), what the largest-PoC segment sees (the person or
a wall), fallbacks and obstacle-slack activity. Deterministic::

    python scripts/maze_diagnosis.py               # 20 seeds x 2 policies = 40 episodes
    python scripts/maze_diagnosis.py --seeds 10 --json out/maze_diag.json

Output: docs/comparison/maze-diagnosis.md quotes it.
"""
from __future__ import annotations

import argparse
import ast
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DEV_SEED0 = 10_000
WALL_NEAR = 0.6       # m: an escape direction with a wall closer than this along it points "into a wall"
PERSON_CONE = math.radians(45.0)  # escape within +-45 deg of the bearing to the person: "toward the person"
CLOSE = 1.5           # m: frames with the person nearer than this are the "close" subset


def ray_wall(x, y, ang, segs, max_range=10.0):
    """Distance along the floor-plan ray from (x, y) at angle ``ang`` to the first wall."""
    dx, dy = math.cos(ang), math.sin(ang)
    best = max_range
    for x0, y0, x1, y1 in segs:
        ex, ey = x1 - x0, y1 - y0
        den = dx * ey - dy * ex
        if abs(den) < 1e-12:
            continue
        wx, wy = x0 - x, y0 - y
        u = (wx * ey - wy * ex) / den   # along the ray
        s = (wx * dy - wy * dx) / den   # along the segment
        if u >= 0.0 and 0.0 <= s <= 1.0 and u < best:
            best = u
    return best


def region(x, y):
    """Coarse place in the maze plan (eval/scenarios/maze.toml)."""
    if 2.4 <= x <= 3.6 and (abs(y - 1.2) < 0.3 or abs(y - 4.8) < 0.3):
        return "door"
    if x < 1.2 or x > 4.8 or y < 1.2 or y > 4.8:
        return "outer ring"
    return "inner ring"


def region_corridor(x, y):
    """Which straight corridor (outer W/E/S/N, inner) a point is in; corners count to W/E."""
    if x < 1.2:
        return "outer W"
    if x > 4.8:
        return "outer E"
    if y < 1.2:
        return "outer S"
    if y > 4.8:
        return "outer N"
    return "inner"


def angdiff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def analyse(tr, sc, kind):
    from eval.sim.world import nearest_distance, segment_list
    from policy.avoidance import BLIND, SEGMENT_ANGLES

    world = sc.world
    segs = segment_list(world.seg[(world.zlo <= sc.height) & (world.zhi >= sc.height)])
    pose, ppl = tr.pose, tr.people[:, 0, :]
    clear = np.array([nearest_distance(pose[k, 0], pose[k, 1], segs) for k in range(0, len(pose), 5)])
    speed = np.hypot(tr.velocity[:, 0], tr.velocity[:, 1])
    cmd_speed = np.hypot(tr.commands[:, 0], tr.commands[:, 1])
    n_fr = len(tr.frame_t)
    esc_on = into_wall = toward = 0
    close_on = close_into_wall = close_toward = close_frames = 0
    threat_person = threat_wall = 0
    slack = fallback = 0
    away_speed = []
    approach = []  # frames with the person within 3 m: flown speed toward the person (m/s)
    t_first_close = None
    for i, d in enumerate(tr.diagnostics):
        k = min(int(np.searchsorted(tr.t, tr.frame_t[i])), len(pose) - 1)
        x, y, yaw = pose[k, 0], pose[k, 1], pose[k, 3]
        px, py = ppl[k]
        dist = math.hypot(px - x, py - y)
        b_person = math.atan2(py - y, px - x)
        close = dist < CLOSE
        close_frames += close
        if close and t_first_close is None:
            t_first_close = float(tr.frame_t[i])
        if dist < 3.0:
            v = tr.velocity[k]
            approach.append(v[0] * math.cos(b_person) + v[1] * math.sin(b_person))
        seg = d.get("escape_segment") if kind == "mpc" else d.get("segment")
        if seg is not None and seg >= 0:
            a = yaw + SEGMENT_ANGLES[seg]
            w = ray_wall(x, y, a, segs) < WALL_NEAR
            tw = angdiff(a, b_person) < PERSON_CONE
            esc_on += 1
            into_wall += w
            toward += tw
            if close:
                close_on += 1
                close_into_wall += w
                close_toward += tw
        sm = d.get("smoothed")
        if sm is not None and close:  # what the largest-PoC segment looks at when the person is near
            j = int(np.argmax(np.where(~BLIND, np.nan_to_num(sm, nan=1.0), -np.inf)))
            a = yaw + SEGMENT_ANGLES[j]
            if angdiff(a, b_person) < math.radians(20.0) and dist <= ray_wall(x, y, a, segs):
                threat_person += 1
            else:
                threat_wall += 1
        if kind == "mpc":
            so = d.get("slack_obstacle")
            slack += so is not None and so > 1e-3
            fallback += bool(d.get("fallback"))
        if close:  # flown speed away from the person (world frame)
            v = tr.velocity[k]
            away_speed.append(-(v[0] * math.cos(b_person) + v[1] * math.sin(b_person)))
    # Reversals of the flown direction (shuttling): heading now vs 0.5 s before,
    # both faster than 0.4 m/s, opposed by more than 135 deg; debounced 1 s.
    vel = tr.velocity[::10]  # 0.1 s
    reversals, last_rev = 0, -1e9
    for j in range(5, len(vel)):
        a, b = vel[j], vel[j - 5]
        na, nb = np.hypot(*a), np.hypot(*b)
        if na > 0.4 and nb > 0.4 and a @ b < math.cos(math.radians(135.0)) * na * nb and j - last_rev >= 10:
            reversals, last_rev = reversals + 1, j
    cells = {region_corridor(px_, py_) for px_, py_ in pose[::10, :2]}
    end = tr.crash_point or tuple(pose[-1, :2])
    last = int(max(0, len(pose) - 1 - 100))  # the last second before the end
    return {
        "policy": kind, "seed": tr.seed, "outcome": tr.outcome, "flight_time": round(tr.flight_time, 2),
        "end_region": region(*end), "end_xy": [round(end[0], 2), round(end[1], 2)],
        "min_wall_clearance": round(float(clear.min()), 3),
        "clearance_p10": round(float(np.percentile(clear, 10)), 3),
        "end_wall_clearance": round(nearest_distance(end[0], end[1], segs), 3),
        "mean_cmd_speed": round(float(np.nanmean(cmd_speed)), 3),
        "frac_cmd_hover": round(float(np.nanmean(cmd_speed < 0.1)), 3),
        "frac_cmd_ge_1_4": round(float(np.nanmean(cmd_speed >= 1.4)), 3),
        "mean_speed": round(float(speed.mean()), 3),
        "mean_speed_last_1s": round(float(speed[last:].mean()), 3),
        "reversals": reversals, "corridors_visited": len(cells),
        "path_length": round(float(np.hypot(*np.diff(pose[:, :2], axis=0).T).sum()), 2),
        "frames": n_fr, "escape_frames": esc_on,
        "frac_escape": round(esc_on / max(n_fr, 1), 3),
        "frac_escape_into_wall": round(into_wall / max(esc_on, 1), 3),
        "frac_escape_toward_person": round(toward / max(esc_on, 1), 3),
        "close_frames": close_frames,
        "frac_close_escaping": round(close_on / max(close_frames, 1), 3),
        "frac_close_escape_into_wall": round(close_into_wall / max(close_on, 1), 3),
        "frac_close_escape_toward_person": round(close_toward / max(close_on, 1), 3),
        "frac_close_maxpoc_on_person": round(threat_person / max(threat_person + threat_wall, 1), 3),
        "mean_away_speed_close": round(float(np.mean(away_speed)), 3) if away_speed else None,
        "frac_within3_flying_toward_person": round(float(np.mean(np.array(approach) > 0.2)), 3) if approach else None,
        "close_to_end_s": None if t_first_close is None else round(tr.flight_time - t_first_close, 2),
        "frac_slack_active": round(slack / max(n_fr, 1), 4),
        "fallback_frames": fallback,
        "min_separation": round(tr.min_separation, 3),
    }


def run(n_seeds: int, plots: Path | None = None, plot_seeds=(), overrides: dict | None = None):
    from eval.harness import simhook
    from eval.harness.protocols import PROTOCOLS, Cell
    from eval.sim import run_episode

    params = dict(PROTOCOLS["maze"].cells["default"])
    rows = []
    for kind, name in (("heuristic", "avoid"), ("mpc", "mpc-avoid")):
        cell = Cell("maze", "default", name, params)
        sc = simhook.scenario_for(cell)
        for seed in range(DEV_SEED0, DEV_SEED0 + n_seeds):
            pol = simhook.policy_for(cell)
            if overrides and kind == "mpc":
                import mpc
                pol = mpc.MpcPolicy(replace(pol.settings, **overrides), variant=pol.variant)
            tr = run_episode(sc, pol, seed, log_frames=False)
            rows.append(analyse(tr, sc, kind))
            if plots is not None and seed in plot_seeds:
                from eval.sim.plots import plot_topdown
                plots.mkdir(parents=True, exist_ok=True)
                plot_topdown(tr, sc, plots / f"{kind}-{seed}.png")
    return rows


def summarise(rows):
    out = {}
    keys = [k for k, v in rows[0].items() if isinstance(v, (int, float)) and k != "seed"]
    for kind in ("heuristic", "mpc"):
        r = [x for x in rows if x["policy"] == kind]
        s = {k: round(float(np.mean([x[k] for x in r if x[k] is not None])), 3) for k in keys}
        s["median_flight_time"] = float(np.median([x["flight_time"] for x in r]))
        s["outcomes"] = {o: sum(x["outcome"] == o for x in r) for o in sorted({x["outcome"] for x in r})}
        s["end_regions"] = {g: sum(x["end_region"] == g for x in r) for g in sorted({x["end_region"] for x in r})}
        out[kind] = s
    h = {x["seed"]: x["flight_time"] for x in rows if x["policy"] == "heuristic"}
    m = {x["seed"]: x["flight_time"] for x in rows if x["policy"] == "mpc"}
    d = np.array([m[k] - h[k] for k in sorted(h)])
    out["paired"] = {"mpc_longer": int((d > 0).sum()), "heuristic_longer": int((d < 0).sum()),
                     "mean_diff_mpc_minus_heur": round(float(d.mean()), 2)}
    try:
        from scipy.stats import wilcoxon
        out["paired"]["wilcoxon_p"] = float(wilcoxon(d).pvalue)
    except Exception:  # scipy missing or all-zero differences
        pass
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--plots", type=Path, help="top-down plots of --plot-seed episodes (calibrated scenario)")
    ap.add_argument("--plot-seed", type=int, action="append", default=[])
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="MpcSettings override for the MPC episodes (repeatable)")
    args = ap.parse_args(argv)
    overrides = {k: ast.literal_eval(v) for k, v in (x.split("=", 1) for x in args.set)}
    rows = run(args.seeds, args.plots, set(args.plot_seed), overrides)
    cols = ["policy", "seed", "outcome", "flight_time", "end_region", "min_wall_clearance",
            "mean_cmd_speed", "frac_cmd_hover", "frac_escape", "frac_escape_into_wall",
            "frac_escape_toward_person", "frac_close_maxpoc_on_person", "mean_away_speed_close",
            "frac_within3_flying_toward_person", "close_to_end_s", "reversals", "corridors_visited",
            "path_length",
            "frac_slack_active", "fallback_frames"]
    print("\t".join(cols))
    for x in rows:
        print("\t".join(str(x[c]) for c in cols))
    summ = summarise(rows)
    print(json.dumps(summ, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "summary": summ}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
