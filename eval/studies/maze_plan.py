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
    """The plan's parameters from the log, and its check."""
    D, H, Ht, start = tracks(root)
    lg = legs(D)
    xc = passage(H, Ht, lg)
    widths = np.round(np.arange(0.8, (lg["east"] - lg["west"]) / 2, WIDTH_STEP), 3)
    w = next((float(v) for v in widths
              if violations(theta_plan(lg, xc, v), D, DRONE_RADIUS) == 0
              and violations(theta_plan(lg, xc, v), H, PERSON_RADIUS) == 0), None)
    if w is None:
        raise ValueError(f"{LOG}: no corridor width up to {widths[-1]} m holds the log")
    plan = theta_plan(lg, xc, w)
    return {"legs": lg, "passage_x": xc, "width": w, "plan": plan, "drone_start": [float(v) for v in start],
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", metavar="FILE", help="also check a scenario's walls against the log")
    ap.add_argument("--toml", action="store_true", help="print the plan's [room] walls in the room frame")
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
    print(f"room {rect[2]:.2f} x {rect[3]:.2f} m; Vicon -> room offset ({off[0]:.2f}, {off[1]:.2f}); drone's first "
          f"airborne point ({res['drone_start'][0] + off[0]:.2f}, {res['drone_start'][1] + off[1]:.2f}), helmet's "
          f"first ({res['helmet_first'][0] + off[0]:.2f}, {res['helmet_first'][1] + off[1]:.2f}) in the room frame")
    if a.check:
        c = check_scenario(a.check, res)
        print(f"{a.check}: logged points within reach of its walls: drone {c['drone']}, helmet {c['helmet']}")
    if a.toml:
        print(f"rectangle = {rect}")
        print("walls = [\n" + "".join(f"  {w},\n" for w in walls) + "]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
