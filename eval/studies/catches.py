"""Who closes the gap in the last moment before a catch: the drone or the person.

For the caught runs of one protocol's first cell (the heuristic in the
protocol's thesis reading, the harness's seeds and calibration), the closing
speeds over the last :data:`WINDOW` s before the catch: the drone's velocity
toward the person and the person's toward the drone (m/s, along the line
between them at the catch). A drone flown into a person has the larger
share; a person walking into a drone, or a drone cornered, the other.

``python -m catchme.eval.studies.catches maze --runs 30`` (also ``cage``,
``open-space``).
"""
from __future__ import annotations

import argparse

import numpy as np

#: The span before the catch the closing speeds are taken over (s).
WINDOW = 0.2


def closing(traj, window: float = WINDOW) -> tuple[float, float]:
    """(drone toward the person, person toward the drone), m/s, over the last
    ``window`` s of a trajectory that ends in a catch of person 0."""
    k = len(traj.t) - 1
    j = int(np.searchsorted(traj.t, traj.t[k] - window))
    d, p = traj.pose[k, :2], traj.people[k, 0]
    u = (p - d) / np.linalg.norm(p - d)
    span = traj.t[k] - traj.t[j]
    vd = (traj.pose[k, :2] - traj.pose[j, :2]) / span
    vp = (traj.people[k, 0] - traj.people[j, 0]) / span
    return float(vd @ u), float(-vp @ u)


def study(protocol: str, runs: int) -> dict:
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.harness.seeds import run_seed
    from catchme.eval.sim import calibration
    from catchme.eval.sim.runner import run_episode

    cell = PROTOCOLS[protocol].make_cells()[0]
    vals = calibration.values()
    rows = []
    for i in range(runs):
        tr = run_episode(simhook.scenario_for(cell, vals), simhook.policy_for(cell),
                         run_seed(20230601, cell, i), log_frames=False)
        if tr.outcome == "caught":
            rows.append(closing(tr))
    r = np.array(rows).reshape(-1, 2)
    return {"protocol": protocol, "policy": cell.policy, "runs": runs, "caught": len(rows),
            "drone_toward_p50": float(np.median(r[:, 0])) if rows else None,
            "person_toward_p50": float(np.median(r[:, 1])) if rows else None,
            "drone_closes_more": int((r[:, 0] > r[:, 1]).sum())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("protocol")
    ap.add_argument("--runs", type=int, default=30)
    a = ap.parse_args(argv)
    s = study(a.protocol, a.runs)
    if not s["caught"]:
        print(f"{a.protocol} ({s['policy']}): no catch in {a.runs} runs")
        return 0
    print(f"{a.protocol} ({s['policy']}): {s['caught']} caught of {a.runs}; in the last {WINDOW} s the drone "
          f"closed at a median {s['drone_toward_p50']:.2f} m/s, the person at {s['person_toward_p50']:.2f}; "
          f"the drone closed more in {s['drone_closes_more']} of {s['caught']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
