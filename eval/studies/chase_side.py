"""From which side the chaser comes: behind the fleeing drone or at it.

Within :data:`NEAR` m of a drone moving faster than :data:`MOVING` m/s, the
share of time the person is behind the drone's motion (the drone's velocity
and the line from the drone to the person more than 90 deg apart), on the
Vicon chase logs and on simulated runs of a long protocol, computed the same
way on one 0.05 s clock (real: the evidence table's track,
:func:`catchme.eval.studies.readings_evidence.from_flight`, never across a
tracking gap, the drone airborne above :data:`AIRBORNE_Z` m, the last
``LANDING_S`` s of flight left out). A drone flown at its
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


def real(name: str, root=None) -> tuple[float, int]:
    """:func:`behind_share` of one Vicon chase log, on the evidence table's track."""
    from catchme.eval.data import flights
    from catchme.eval.studies import readings_evidence as ev

    tr = ev.from_flight(flights.load_run(name, root), airborne_z=AIRBORNE_Z, landing_s=ev.LANDING_S)
    ok = np.isfinite(tr.drone).all(axis=1) & np.isfinite(tr.person).all(axis=1)
    return behind_share(tr.t[ok], tr.drone[ok], tr.person[ok])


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
