"""How often the low rows read the floor, by hover height: real against the model.

Why it matters: a zone that reads the floor makes the floor a cluster, and
the as-flown policy follows the closest cluster of each sensor. A floor the
model shows where the real sensor does not hides every person farther than
it from the moving-object detector (docs/simulator.md, "Why the simulated
detector misses a walker").

Real: every recording with a Vicon drone track (shared/data/matrix-tof-flights),
the frames with the drone airborne and nothing nearer than ``clear`` m in rows
2-5 (so a reading in rows 6-7 is the floor), binned by Vicon height. Model:
the simulator's deck (``ToFDeck.measure``, noise and validity included) at each
frame's height, level, over a bare floor of the scenarios' default reflectance
(0.5), once per frame for each ``incidence`` setting. Nothing here is fitted:
the Lambert law has no parameter, and the range and validity parameters were
fitted on the panel, not on the floor.

Run ``python -m catchme.eval.studies.floor_visibility``.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

import numpy as np

HEIGHT_BINS = ((0.25, 0.5), (0.5, 0.65), (0.65, 0.8), (0.8, 0.95), (0.95, 1.3))
CLEAR = 2.6  # m: rows 2-5 read nothing nearer, so rows 6-7 see the floor or nothing
FLOOR_REACH = 3.0  # m: a low-row reading nearer than this counts as the floor


def real_frames(root=None):
    """(height (m), rows 6-7 of the frame (2, 8)) of every usable frame."""
    from catchme.eval.data.recordings import list_runs
    from catchme.eval.studies.recordings_common import load_run, pose_at

    hs, lows = [], []
    for name in list_runs(root):
        rec = load_run(name, root)
        if not rec.vicon or "Drone" not in rec.vicon:
            continue
        pos, _ = pose_at(rec.vicon["Drone"], rec.t)
        mid = np.nan_to_num(rec.frames[:, 2:6, :], nan=np.inf).reshape(len(rec.t), -1).min(axis=1)
        keep = (mid > CLEAR) & (pos[:, 2] > HEIGHT_BINS[0][0])
        hs.append(pos[keep, 2])
        lows.append(rec.frames[keep, 6:8, :])
    if not hs:
        return np.zeros(0), np.zeros((0, 2, 8))
    return np.concatenate(hs), np.concatenate(lows)


def model_frames(heights, incidence: str, seed: int = 0, floor_reflectance: float = 0.5):
    """The model's rows 6-7 of the front sensor at each height, shape (N, 2, 8)."""
    from catchme.eval.sim.sensor import SensorParams, ToFDeck
    from catchme.eval.sim.world import World

    deck = ToFDeck(replace(SensorParams(), incidence=incidence))
    world = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0),
                  floor=0.0, floor_reflectance=floor_reflectance, bounds=(-50, -50, 50, 50))
    rng = np.random.default_rng(seed)
    return np.array([deck.measure(world, (0.0, 0.0, float(h), 0.0, 0.0, 0.0), None, rng)[0, 6:8]
                     for h in heights])


def floor_share(lows) -> tuple[float, float]:
    """Share of row-6 and row-7 zones reading nearer than :data:`FLOOR_REACH`."""
    lows = np.asarray(lows, float)
    if lows.size == 0:
        return math.nan, math.nan
    near = np.isfinite(lows) & (lows < FLOOR_REACH)
    return float(near[:, 0].mean()), float(near[:, 1].mean())


def table(root=None, seed: int = 0) -> list[dict]:
    """Per height bin: frames, median height, real and model floor shares."""
    h, real = real_frames(root)
    if len(h) == 0:
        return []
    models = {inc: model_frames(h, inc, seed) for inc in ("lambert", "none")}
    rows = []
    for lo, hi in HEIGHT_BINS:
        m = (h >= lo) & (h < hi)
        if not m.any():
            continue
        row = {"heights": f"{lo:.2f}-{hi:.2f}", "frames": int(m.sum()), "median_h": float(np.median(h[m]))}
        row["real"] = floor_share(real[m])
        for inc, mod in models.items():
            row[inc] = floor_share(mod[m])
        rows.append(row)
    return rows


def report_lines(rows) -> list[str]:
    out = ["| height (m) | frames | median (m) | real row 6 / 7 | model, Lambert | model, no incidence |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        cells = [f"{a:.2f} / {b:.2f}" for a, b in (r["real"], r["lambert"], r["none"])]
        out.append(f"| {r['heights']} | {r['frames']} | {r['median_h']:.2f} | " + " | ".join(cells) + " |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.floor_visibility",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--root", default=None, help="recordings folder (default: the shared data)")
    args = ap.parse_args(argv)
    rows = table(args.root)
    if not rows:
        print("floor_visibility: no recording with a Vicon drone track found; nothing measured",
              file=sys.stderr)
        return 2
    print("\n".join(report_lines(rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
