"""How the thesis's chases begin: the take-off hold, the SEARCH start, where
the person stands, and the first approach (issue 21, points 3 and 7).

In each chase log (general1, test1, test2) the drone takes off, hovers
without turning, then turns at a constant rate (SEARCH) while the person
stands a couple of metres away; the person then walks in and the drone
detects and flies. The open-space scenario's start is built from these:

- ``hold``: take-off (the drone first above ``AIRBORNE`` m) to the first
  search-like window (:func:`catchme.eval.studies.readings_evidence.search_signature`'s
  rule: a 1 s window turning at a constant rate in the SEARCH band); the C
  app's START_TIME is 5 s (``c-app/App_defines.h``);
- ``search_rate``: the median rate of the search-like windows before the
  first approach (deg/s; the C app commands 25, the Python controller 15);
- ``start_separation``: the person's horizontal distance at the SEARCH start
  (the first tracked sample after it);
- ``to_approach``: SEARCH start to the person's first sample within
  :data:`APPROACH` m, and ``approach_speed``, the separation's fall over the
  :data:`SPAN` s before that sample (m/s);
- ``to_flight``: that sample to the drone's first speed above :data:`FLYING` m/s.

A log whose drone is already turning when it is first airborne (general1)
has no hold. Run ``python -m catchme.eval.studies.chase_start``.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

LOGS = ("general1", "test1", "test2")
AIRBORNE = 0.5  # m (readings_evidence.from_flight's airborne height)
APPROACH = 2.0  # m: the person comes within this
SPAN = 1.0  # s over which the approach speed is measured
FLYING = 0.3  # m/s: the drone flies (avoids)


def start_facts(flight) -> dict:
    """The facts of the module docstring for one chase log (None where undefined)."""
    from catchme.eval.studies.readings_evidence import GRID, EvidenceError, from_flight, search_like, turn_windows

    tr = from_flight(flight)
    up = tr.t[np.isfinite(tr.drone[:, 0])]
    if up.size == 0:
        raise EvidenceError(f"{flight.name}: the drone is never airborne")
    take_off = float(up[0])
    win = turn_windows(tr)
    search = search_like(win)
    if not search.any():
        raise EvidenceError(f"{flight.name}: no SEARCH rotation found")
    t_search = float(win[search, 0][0])
    rel = tr.person - tr.drone
    sep = np.hypot(rel[:, 0], rel[:, 1])
    after = (tr.t >= t_search) & np.isfinite(sep)
    out = {"name": flight.name, "take_off": take_off, "search_start": t_search,
           "hold": None if t_search - take_off < 2 * GRID else t_search - take_off,
           "start_separation": float(sep[after][0]) if after.any() else None,
           "search_rate": None, "to_approach": None, "approach_speed": None, "to_flight": None}
    near = np.flatnonzero(after & (sep < APPROACH))
    if not near.size:
        return out
    i = int(near[0])
    t_near = float(tr.t[i])
    before = search & (win[:, 0] + 1.0 <= t_near)
    out["search_rate"] = float(np.median(win[before, 1])) if before.any() else None
    out["to_approach"] = t_near - t_search
    j = int(np.searchsorted(tr.t, t_near - SPAN))
    if np.isfinite(sep[j]):
        out["approach_speed"] = float((sep[j] - sep[i]) / (tr.t[i] - tr.t[j]))
    v = np.gradient(tr.drone, tr.t, axis=0)
    sp = np.hypot(v[:, 0], v[:, 1])
    fly = np.flatnonzero((tr.t >= t_near) & (sp > FLYING))
    out["to_flight"] = float(tr.t[fly[0]] - t_near) if fly.size else None
    return out


def markdown(rows) -> str:
    def f(x, fmt="{:.2f}"):
        return "-" if x is None else fmt.format(x)

    lines = ["| log | hold after take-off (s) | SEARCH rate (deg/s) | person at the SEARCH start (m) | "
             f"SEARCH start to within {APPROACH:.0f} m (s) | approach speed (m/s) | then to flying (s) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {f(r['hold'], '{:.1f}')} | {f(r['search_rate'], '{:.0f}')} | "
                     f"{f(r['start_separation'])} | {f(r['to_approach'], '{:.1f}')} | {f(r['approach_speed'])} | "
                     f"{f(r['to_flight'], '{:.2f}')} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.chase_start", description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=None, help="the thesis-flights folder (default: the shared data)")
    a = ap.parse_args(argv)
    from catchme.eval.data import flights as F
    from catchme.eval.studies.readings_evidence import EvidenceError

    try:
        rows = [start_facts(F.load_run(n, a.data)) for n in LOGS]
    except (OSError, EvidenceError, F.FlightLogError) as e:
        print(f"chase_start: {e}", file=sys.stderr)
        return 2
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
