"""From which side the chaser comes: behind the fleeing drone or at it.

Within :data:`NEAR` m of a drone moving faster than :data:`MOVING` m/s, the
share of time the person is behind the drone's motion (the drone's velocity
and the line from the drone to the person more than 90 deg apart), on the
Vicon chase logs and on simulated runs of a long protocol, computed the same
way on one 0.05 s clock (real: never across a tracking gap above
:data:`MAX_GAP` s, the last :data:`LANDING_S` s left out, as
:mod:`catchme.eval.studies.readings_evidence` does). A drone flown at its
chaser has a low share; one chased from behind a high one.

``python -m catchme.eval.studies.chase_side --protocol maze,open-space --runs 10``
"""
from __future__ import annotations

import argparse

import numpy as np

LOGS = ("general1", "test1", "test2", "maze1")
NEAR = 2.0
MOVING = 0.2
CLOCK = 0.05
MAX_GAP = 0.3
LANDING_S = 3.0
AIRBORNE_Z = 0.4


def behind_share(t, drone_xy, person_xy, near=NEAR, moving=MOVING) -> tuple[float, int]:
    """(share of the qualifying samples with the person behind, their count);
    NaN share when none qualify."""
    t = np.asarray(t, float)
    d, p = np.asarray(drone_xy, float), np.asarray(person_xy, float)
    v = np.gradient(d, t, axis=0)
    sp = np.hypot(v[:, 0], v[:, 1])
    rel = p - d
    dist = np.hypot(rel[:, 0], rel[:, 1])
    m = (dist < near) & (sp > moving)
    if not m.any():
        return float("nan"), 0
    cos = (v[m] * rel[m]).sum(axis=1) / (sp[m] * dist[m])
    return float(np.mean(cos < 0.0)), int(m.sum())


def _on_clock(t_src, pos, t):
    xy = np.column_stack([np.interp(t, t_src, pos[:, 0]), np.interp(t, t_src, pos[:, 1])])
    k = np.clip(np.searchsorted(t_src, t), 1, len(t_src) - 1)
    return xy, (t_src[k] - t_src[k - 1])


def real(name: str, root=None) -> tuple[float, int]:
    """:func:`behind_share` of one Vicon chase log."""
    from catchme.eval.data import flights

    f = flights.load_run(name, root)
    d, h = f.drone, f.helmet
    okd = np.isfinite(d.pos).all(axis=1) & (d.pos[:, 2] > AIRBORNE_Z)
    okh = np.isfinite(h.pos).all(axis=1)
    td, th = d.t[okd], h.t[okh]
    t = np.arange(max(td[0], th[0]), min(td[-1], th[-1]) - LANDING_S, CLOCK)
    D, gd = _on_clock(td, d.pos[okd, :2], t)
    P, gp = _on_clock(th, h.pos[okh, :2], t)
    ok = (gd < MAX_GAP) & (gp < MAX_GAP)
    return behind_share(t[ok], D[ok], P[ok])


def simulated(protocol: str, runs: int) -> list[tuple[float, int]]:
    """:func:`behind_share` of the first ``runs`` seeds of the protocol's first
    cell (the harness's seeds and calibration, its thesis reading); flown the
    whole duration (a caught drone flies on), as the evidence table flies them."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.seeds import run_seed
    from catchme.eval.sim import calibration
    from catchme.eval.sim.runner import run_episode

    cell = PROTOCOLS[protocol].make_cells()[0]
    sc = simhook.scenario_for(cell, calibration.values())
    out = []
    for i in range(runs):
        tr = run_episode(sc, simhook.policy_for(cell), run_seed(20230601, cell, i), log_frames=False,
                         stop_on_crash=False)
        k = slice(0, None, max(1, int(round(CLOCK / float(tr.t[1] - tr.t[0])))))
        out.append(behind_share(tr.t[k], tr.pose[k, :2], tr.people[k, 0]))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--protocol", default="maze,open-space", help="comma-separated long protocols to simulate")
    ap.add_argument("--runs", type=int, default=10)
    a = ap.parse_args(argv)
    from catchme.eval.data import flights
    from catchme.eval.harness.protocols import PROTOCOLS

    protos = [p for p in a.protocol.split(",") if p]
    bad = [p for p in protos if p not in PROTOCOLS]
    if bad:
        ap.error(f"unknown protocol {bad[0]!r}")
    lines = ["| flights | person behind the moving drone, within 2 m | samples |", "|---|---|---|"]
    if flights.data_root() is None:
        lines.append("| Vicon chase logs | not measured (shared/data/thesis-flights absent) | - |")
    else:
        for name in LOGS:
            s, n = real(name)
            lines.append(f"| {name} (real) | {s:.2f} | {n} |")
    for p in protos:
        rows = simulated(p, a.runs)
        sh = [s for s, _ in rows if np.isfinite(s)]
        lines.append(f"| {p}, {a.runs} runs (simulated) | median {np.median(sh):.2f} "
                     f"[{min(sh):.2f}, {max(sh):.2f}] | {sum(n for _, n in rows)} |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
