"""How near a wall the hovering drone holds its point (issue 21, point 3).

The avoid-wall test (thesis 5.5, test 3) hovers the drone "closely" in front
of a wall; the thesis gives no distance and the project has no log of it.
The real drone held its hover point until the person came (the issue's
report on the flights kept back); a drone that drifts off before the person
arrives is flying a different test. Here the avoid-wall protocol's scenario
(a harness cell, as ``catchme reproduce`` flies it) is flown with the wall
behind the drone at several distances, for each reading of the heuristic,
and for each run the drift is measured: how far the drone is from its start
when the person first comes within :data:`NEAR` m. The shipped scenario's
distance is the nearest at which the as-flown drone holds (drift under
:data:`HELD` m on every seed). The hover's own wander
(``FlightParams.drift_sd``) is off here (:func:`still_air`): the study
measures what the policy does near a wall, not the wander every hover has.

Run ``python -m catchme.eval.studies.wall_hold`` (``--seeds N``).
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

import numpy as np

#: Wall distances flown (m, drone centre to the wall's face).
DISTANCES = (0.8, 0.9, 1.0, 1.1, 1.2)
READINGS = ("as_flown", "as_python_controller", "as_written")
#: The person is near from this separation on (m; catchme.eval.data.flights.NEAR).
NEAR = 2.0
#: A drift below this counts as holding the point (m: the real avoid runs drift 0.03-0.06 m).
HELD = 0.1
#: The protocol cell flown (the person's peak speed; the drift comes before the person).
CELL = "v1.00"


def drift_before(traj, near: float = NEAR) -> float:
    """Distance (m) of the drone from its first pose when the first person
    comes within ``near`` m (the last sample if never)."""
    d = np.hypot(traj.pose[:, 0] - traj.people[:, 0, 0], traj.pose[:, 1] - traj.people[:, 0, 1])
    k = int(np.argmax(d < near)) if (d < near).any() else len(d) - 1
    return float(math.hypot(traj.pose[k, 0] - traj.pose[0, 0], traj.pose[k, 1] - traj.pose[0, 1]))


def still_air(scenario):
    """The scenario without the hover's wander (``drift_sd`` 0)."""
    return replace(scenario, flight=replace(scenario.flight, drift_sd=0.0))


def at_distance(scenario, distance: float):
    """The scenario with the drone ``distance`` m in front of the room's wall
    behind it (the +x wall: the shipped drone faces -x toward the person)."""
    x_wall = scenario.world.bounds[2]
    return replace(scenario, start=(x_wall - distance, scenario.start[1]))


def rows(seeds: int = 5, distances=DISTANCES, readings=READINGS) -> list[dict]:
    import catchme.policy as policy
    from catchme.eval.sim import run_episode
    from catchme.eval.studies.readings_evidence import harness_scenario

    base = harness_scenario("avoid-wall", "avoid", CELL)
    out = []
    for dist in distances:
        sc = still_air(at_distance(base, dist))
        for r in readings:
            drifts, outcomes = [], []
            for seed in range(seeds):
                pol = policy.HeuristicPolicy(getattr(policy.HeuristicSettings, r)(), variant=policy.Variant("avoid"))
                tr = run_episode(sc, pol, seed, log_frames=False)
                drifts.append(drift_before(tr))
                outcomes.append(tr.outcome)
            out.append({"distance": dist, "reading": r, "drift_median": float(np.median(drifts)),
                        "drift_max": float(np.max(drifts)), "held": bool(np.max(drifts) < HELD),
                        "survived": sum(o == "survived" for o in outcomes), "seeds": seeds})
    return out


def markdown(rs) -> str:
    lines = ["| wall distance (m) | reading | drift before the person, median / max (m) | holds | survived |",
             "|---|---|---|---|---|"]
    for r in rs:
        lines.append(f"| {r['distance']:.1f} | {r['reading']} | {r['drift_median']:.2f} / {r['drift_max']:.2f} | "
                     f"{'yes' if r['held'] else 'no'} | {r['survived']} of {r['seeds']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.wall_hold", description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds per distance and reading (default 5)")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        print("wall_hold: --seeds must be at least 1", file=sys.stderr)
        return 2
    print(markdown(rows(a.seeds)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
