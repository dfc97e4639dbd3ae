"""The maze's plan from its Vicon log maze1, and every plan checked against it.

The thesis shows its maze only in a photo (Fig. 5.3, not in the text). The
log maze1 says where the drone and the person could be: the drone flew a
ring (its legs, medians of the airborne points within :data:`LEG_BAND` m of
each extreme), it started inside the ring, and the person walked from the
south leg to the north one straight through the middle. So the plan here is
a ring corridor round two blocks split by a north-south passage on the
person's line (:func:`theta_plan`): the legs and the passage are the log's;
the corridor width is the narrowest (in :data:`WIDTH_STEP` m) at which no
logged point lies in a wall or block (:func:`violations`: the drone's centre
:data:`DRONE_RADIUS` m clear, the helmet the person's 0.21 m). Every number
is in-sample for maze1 (there is one maze log); the thesis's ten maze flight
times never enter.

``python -m catchme.eval.studies.maze_plan`` prints the fit, the check of the
fitted plan and of any scenario given with ``--check FILE`` (its walls put in
the Vicon frame by the ring's centre), and with ``--toml`` the walls as
``maze.toml`` writes them.

The log bounds the width from below only (the blocks vanish at 2.39 m).
``--widths 1.55,1.7,...`` flies the harness's maze cell (the heuristic as
flown, ``--runs`` seeds of 120 s, a caught drone flying on, as the evidence
table flies it) in the plan at each width and sets the drone's own motion
beside maze1's (:data:`FIT_STATS`: its speed's median and 90th percentile
and its moving share; loss :func:`motion_loss`), then the statistics that
involve the person, which the width is not chosen by (:data:`CHECK_STATS`,
and the share of time the person is behind the moving drone,
:mod:`catchme.eval.studies.chase_side`).
"""
from __future__ import annotations

import argparse

import numpy as np

from catchme.eval.sim.people import PERSON_RADIUS

LOG = "maze1"
#: Points within this of the track's extreme make a leg (m).
LEG_BAND = 0.6
#: Corridor widths tried (m).
WIDTH_STEP = 0.05
#: The shipped corridor width (m): the least motion loss of
#: ``--widths 1.55,1.7,1.85,2.0,2.15 --runs 20`` (the log's narrowest is 1.55).
CORRIDOR = 2.0
DRONE_RADIUS = 0.07
#: Airborne = above this height (m).
AIRBORNE_Z = 0.4
#: The person's straight walk through the middle: helmet samples in this
#: span of log time (s) between the legs (m inside each).
PASSAGE_T = (4.0, 13.0)
PASSAGE_INSET = 0.4


def tracks(root=None):
    """(drone airborne xy (N, 2), helmet xy (M, 2), helmet times (M,), drone's first airborne xy)."""
    from catchme.eval.data import flights

    f = flights.load_run(LOG, root)
    d = f.drone
    ok = np.isfinite(d.pos).all(axis=1) & (d.pos[:, 2] > AIRBORNE_Z)
    h = f.helmet
    okh = np.isfinite(h.pos).all(axis=1)
    return d.pos[ok, :2], h.pos[okh, :2], h.t[okh], d.pos[ok][0, :2]


def legs(drone_xy) -> dict:
    """The ring's legs: medians of the points within :data:`LEG_BAND` of each extreme."""
    x, y = drone_xy[:, 0], drone_xy[:, 1]
    return {"west": float(np.median(x[x < x.min() + LEG_BAND])), "east": float(np.median(x[x > x.max() - LEG_BAND])),
            "south": float(np.median(y[y < y.min() + LEG_BAND])), "north": float(np.median(y[y > y.max() - LEG_BAND]))}


def passage(helmet_xy, helmet_t, lg) -> float:
    """The north-south passage's x: the helmet's median x on its walk through the middle."""
    m = ((helmet_t > PASSAGE_T[0]) & (helmet_t < PASSAGE_T[1]) & (helmet_xy[:, 1] > lg["south"] + PASSAGE_INSET)
         & (helmet_xy[:, 1] < lg["north"] - PASSAGE_INSET))
    if m.sum() < 10:
        raise ValueError(f"{LOG}: no walk through the middle in {PASSAGE_T} s")
    return float(np.median(helmet_xy[m, 0]))


def theta_plan(lg, xc: float, w: float) -> dict:
    """Outer rectangle and the two blocks (xmin, ymin, xmax, ymax), Vicon frame."""
    h = w / 2
    s, n = lg["south"] + h, lg["north"] - h
    return {"outer": (lg["west"] - h, lg["south"] - h, lg["east"] + h, lg["north"] + h),
            "blocks": [(lg["west"] + h, s, xc - h, n), (xc + h, s, lg["east"] - h, n)]}


def violations(plan, xy, r) -> int:
    """Points of ``xy`` closer than ``r`` to being outside the outer rectangle or inside a block."""
    x, y = xy[:, 0], xy[:, 1]
    ox0, oy0, ox1, oy1 = plan["outer"]
    bad = (x < ox0 + r) | (x > ox1 - r) | (y < oy0 + r) | (y > oy1 - r)
    for bx0, by0, bx1, by1 in plan["blocks"]:
        bad |= (x > bx0 - r) & (x < bx1 + r) & (y > by0 - r) & (y < by1 + r)
    return int(bad.sum())


def segment_violations(walls, xy, r) -> int:
    """Points of ``xy`` within ``r`` of a wall segment (rows x0, y0, x1, y1)."""
    p = xy[:, None, :]
    a, b = walls[None, :, :2], walls[None, :, 2:]
    ab = b - a
    u = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    d = np.linalg.norm(p - (a + u[..., None] * ab), axis=-1)
    return int((d.min(axis=1) < r).sum())


def fit(root=None) -> dict:
    """The plan's parameters from the log: the legs, the passage, the narrowest
    width holding every logged point (``width``), and the plan at
    :data:`CORRIDOR` (``plan``)."""
    D, H, Ht, start = tracks(root)
    lg = legs(D)
    xc = passage(H, Ht, lg)
    widths = np.round(np.arange(0.8, (lg["east"] - lg["west"]) / 2, WIDTH_STEP), 3)
    w = next((float(v) for v in widths
              if violations(theta_plan(lg, xc, v), D, DRONE_RADIUS) == 0
              and violations(theta_plan(lg, xc, v), H, PERSON_RADIUS) == 0), None)
    if w is None:
        raise ValueError(f"{LOG}: no corridor width up to {widths[-1]} m holds the log")
    plan = theta_plan(lg, xc, CORRIDOR)
    return {"legs": lg, "passage_x": xc, "width": w, "corridor": CORRIDOR, "plan": plan, "drone_start": [float(v) for v in start],
            "helmet_first": [float(v) for v in H[0]], "points": {"drone": len(D), "helmet": len(H)}}


def walls_room_frame(res) -> tuple[list, tuple, list]:
    """The plan as ``[room] rectangle`` and ``walls`` in the room's frame (its
    south-west corner at the origin), and the offset from Vicon to room."""
    ox0, oy0, ox1, oy1 = res["plan"]["outer"]
    off = (-ox0, -oy0)
    rect = [0.0, 0.0, round(ox1 - ox0, 2), round(oy1 - oy0, 2)]
    walls = []
    for bx0, by0, bx1, by1 in res["plan"]["blocks"]:
        x0, y0, x1, y1 = (round(v, 2) for v in (bx0 + off[0], by0 + off[1], bx1 + off[0], by1 + off[1]))
        walls += [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]
    return rect, off, walls


def vicon_room(res) -> dict:
    """The plan as a ``[room]`` table in the Vicon frame (rectangle, ceiling
    3 m, the blocks' walls), for replaying maze1's windows."""
    ox0, oy0, ox1, oy1 = res["plan"]["outer"]
    walls = []
    for bx0, by0, bx1, by1 in res["plan"]["blocks"]:
        x0, y0, x1, y1 = (round(float(v), 3) for v in (bx0, by0, bx1, by1))
        walls += [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]
    return {"rectangle": [round(float(v), 3) for v in (ox0, oy0, ox1, oy1)], "ceiling": 3.0, "walls": walls}


def check_scenario(path, res, root=None) -> dict:
    """Logged points in a scenario's walls, its ring's centre put on the log's
    (the room's centre on the legs' centre)."""
    from catchme.eval.sim import load

    sc = load(path)
    x0, y0, x1, y1 = map(float, sc.world.bounds)
    lg = res["legs"]
    shift = np.array([(lg["west"] + lg["east"]) / 2 - (x0 + x1) / 2, (lg["south"] + lg["north"]) / 2 - (y0 + y1) / 2])
    segs = np.asarray(sc.world.seg, float).reshape(-1, 4)  # (x0, y0, x1, y1) per wall face
    segs = segs + np.concatenate([shift, shift])
    D, H, _, _ = tracks(root)
    return {"drone": segment_violations(segs, D, DRONE_RADIUS), "helmet": segment_violations(segs, H, PERSON_RADIUS)}


#: The drone's own motion: what the width is chosen by.
FIT_STATS = (("speed", "p50"), ("speed", "p90"), ("moving_share", None))
#: The statistics with the person in them: checks the width is not chosen by.
CHECK_STATS = (("separation", "p5"), ("separation", "p50"), ("separation", "p90"),
               ("away_within_1m_p50", None), ("close_share", None))


def _stat(row, key):
    k, q = key
    v = row.get(k)
    return (v or {}).get(q) if q else v


def motion_loss(real: dict, sim_medians: dict) -> float:
    """Sum over :data:`FIT_STATS` of the squared relative error of the
    simulated median against the real value."""
    return float(sum(((sim_medians[k] - _stat(real, k)) / _stat(real, k)) ** 2 for k in FIT_STATS))


def plan_scenario(res, width: float, folder) -> "Path":
    """The shipped maze.toml with its room, walls and starts from the plan at ``width``."""
    from pathlib import Path

    from catchme.eval.harness.simhook import scenario_path

    r = dict(res, width=width, plan=theta_plan(res["legs"], res["passage_x"], width))
    rect, off, walls = walls_room_frame(r)
    text = scenario_path("maze").read_text()
    a, b = text.index("[room]"), text.index("[drone]")
    room = (f"[room]\nrectangle = {rect}\nceiling = 3.0\nwalls = [\n" + "".join(f"  {w},\n" for w in walls)
            + "]\n\n")
    text = text[:a] + room + text[b:]
    starts = iter([res["drone_start"], res["helmet_first"]])
    lines = []
    for line in text.splitlines():
        if line.startswith("start = ["):
            x, y = next(starts)
            line = f"start = [{x + off[0]:.2f}, {y + off[1]:.2f}]"
        lines.append(line)
    path = Path(folder) / f"maze-w{width:.2f}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def width_sweep(widths, runs: int, res, root=None, outcome: bool = False) -> dict:
    """Per width: the median over ``runs`` seeds of every fit and check
    statistic, the person-behind share, and the motion loss; with
    ``outcome``, also the harness's score of the same seeds flown to their
    end (share of the possible flight time), which the fit never sees."""
    import tempfile
    from dataclasses import replace

    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.seeds import run_seed
    from catchme.eval.sim import calibration, run_episode
    from catchme.eval.studies import chase_side
    from catchme.eval.studies import readings_evidence as ev
    from catchme.eval.data import flights

    real = ev.chase_stats(ev.from_flight(flights.load_run(LOG, root), landing_s=ev.LANDING_S))
    real_behind = chase_side.real(LOG, root)[0]
    cell0 = PROTOCOLS["maze"].make_cells()[0]
    folder = tempfile.mkdtemp(prefix="catchme-maze-")
    out = {"real": {**{"/".join(filter(None, k)): _stat(real, k) for k in FIT_STATS + CHECK_STATS},
                    "behind": real_behind}, "widths": {}}
    for w in widths:
        cell = replace(cell0, scenario=str(plan_scenario(res, w, folder)))
        sc = simhook.scenario_for(cell, calibration.values())
        rows, behind = [], []
        for i in range(runs):
            traj = run_episode(sc, simhook.policy_for(cell), run_seed(20230601, cell0, i), log_frames=False,
                               stop_on_crash=False)
            rows.append(ev.chase_stats(ev.from_trajectory(traj)))
            k = slice(0, None, 5)
            behind.append(chase_side.behind_share(traj.t[k], traj.pose[k, :2], traj.people[k, 0])[0])
        med = {k: float(np.median([v for v in (_stat(r, k) for r in rows) if v is not None]))
               for k in FIT_STATS + CHECK_STATS}
        out["widths"][float(w)] = {**{"/".join(filter(None, k)): v for k, v in med.items()},
                                   "behind": float(np.nanmedian(behind)), "loss": motion_loss(real, med)}
        if outcome:
            flown = sum(run_episode(sc, simhook.policy_for(cell), run_seed(20230601, cell0, i),
                                    log_frames=False).flight_time for i in range(runs))
            out["widths"][float(w)]["flight_time_share"] = flown / (runs * sc.duration)
    return out


def sweep_table(sw) -> list[str]:
    keys = ["/".join(filter(None, k)) for k in FIT_STATS] + ["loss"] + \
        ["/".join(filter(None, k)) for k in CHECK_STATS] + ["behind"]
    lines = ["| corridor (m) | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys),
             "| maze1 (real) | " + " | ".join("-" if k == "loss" else f"{sw['real'][k]:.2f}" for k in keys) + " |"]
    for w, row in sw["widths"].items():
        lines.append(f"| {w:.2f} | " + " | ".join(f"{row[k]:.2f}" if k != "loss" else f"{row[k]:.3f}"
                                                  for k in keys) + " |")
    best = min(sw["widths"], key=lambda w: sw["widths"][w]["loss"])
    lines += ["", f"Least motion loss: {best:.2f} m (fitted on {', '.join(keys[:3])}; the rest are checks)."]
    if all("flight_time_share" in r for r in sw["widths"].values()):
        lines += ["", "Outcome (not a fit statistic): share of the possible flight time, the same seeds flown "
                  "to their end: " + ", ".join(f"{w:.2f} m {r['flight_time_share']:.1%}"
                                               for w, r in sw["widths"].items()) + "."]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", metavar="FILE", help="also check a scenario's walls against the log")
    ap.add_argument("--toml", action="store_true", help="print the plan's [room] walls in the room frame")
    ap.add_argument("--widths", help="comma-separated corridor widths (m) to fly the maze cell at")
    ap.add_argument("--runs", type=int, default=10, help="seeds per width (with --widths)")
    ap.add_argument("--outcome", action="store_true",
                    help="with --widths, also the harness's flight-time share per width (not used by the fit)")
    a = ap.parse_args(argv)
    from catchme.eval.data import flights

    if flights.data_root() is None:
        ap.error("the thesis's Vicon logs are absent (shared/data/thesis-flights or CATCHME_SHARED)")
    res = fit()
    lg = res["legs"]
    print(f"{LOG}: legs west {lg['west']:.2f}, east {lg['east']:.2f}, south {lg['south']:.2f}, north "
          f"{lg['north']:.2f} m; passage x {res['passage_x']:.2f} m; narrowest corridor holding every logged "
          f"point {res['width']:.2f} m ({res['points']['drone']} drone, {res['points']['helmet']} helmet points)")
    rect, off, walls = walls_room_frame(res)
    print(f"shipped corridors {res['corridor']:.2f} m: room {rect[2]:.2f} x {rect[3]:.2f} m; Vicon -> room offset ({off[0]:.2f}, {off[1]:.2f}); drone's first "
          f"airborne point ({res['drone_start'][0] + off[0]:.2f}, {res['drone_start'][1] + off[1]:.2f}), helmet's "
          f"first ({res['helmet_first'][0] + off[0]:.2f}, {res['helmet_first'][1] + off[1]:.2f}) in the room frame")
    if a.check:
        c = check_scenario(a.check, res)
        print(f"{a.check}: logged points within reach of its walls: drone {c['drone']}, helmet {c['helmet']}")
    if a.toml:
        print(f"rectangle = {rect}")
        print("walls = [\n" + "".join(f"  {w},\n" for w in walls) + "]")
    if a.widths:
        try:
            widths = [float(x) for x in a.widths.split(",")]
        except ValueError:
            ap.error("--widths takes comma-separated numbers")
        top = (lg["east"] - lg["west"]) / 2
        if any(not res["width"] - 1e-9 <= w < top for w in widths):
            ap.error(f"--widths: each in [{res['width']:.2f}, {top:.2f}) m (the log's narrowest, the blocks' end)")
        print("\n".join(sweep_table(width_sweep(widths, a.runs, res, outcome=a.outcome))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
