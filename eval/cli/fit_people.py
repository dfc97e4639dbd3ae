"""``catchme fit-people``: fit the simulated people to the thesis's Vicon logs.

Writes, per fit, a JSON of the fitted options with the statistics of the fit,
of every held-in run and of the held-out runs, and a figure of them side by
side (:mod:`catchme.eval.studies.people_fit`). No outcome count enters a fit. The fitted
values are copied into the scenario files and ``eval/sim/calibration.toml`` by
hand (docs/simulator.md, "People fitted to the thesis's flights"), so a fit
never silently changes the shipped world.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import out_dir
from catchme.eval.errors import UserError

FITS = ("focus", "approach", "chase")
#: Closed-loop episodes per candidate chaser of the chase fit (seeds, seconds).
CHASE_SEEDS, CHASE_SECONDS = tuple(range(8)), 60.0


def register(sub):
    p = sub.add_parser("fit-people", help="fit the simulated people to the thesis's Vicon logs",
                       description=plain(__doc__),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=out_dir, default=Path("out/people-fit"),
                   help="folder for FIT.json and FIT.png (default out/people-fit; the committed fits are docs/people-fit)")
    p.add_argument("--fit", action="append", choices=FITS, help="which fit (default all)")
    p.set_defaults(func=run)


def run(args) -> int:
    from catchme.eval.data import flights
    from catchme.eval.studies import people_fit as pf

    if flights.data_root() is None:
        raise UserError("thesis flight logs not found; set CATCHME_SHARED (or CATCHME_FLIGHTS to the "
                        "folder holding vicon/)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for fit in args.fit or FITS:
        if fit == "focus":
            logs = [flights.load_run(n) for n in pf.FOCUS_RUNS]
            result = pf.fit_focus(logs)
            pf.plot_focus(result, {f.name: pf.track_of(f) for f in logs}, out / "focus.png")
        elif fit == "approach":
            result = pf.fit_approach([flights.load_run(n) for n in pf.STOP_RUNS + pf.THROUGH_RUNS])
            pf.plot_approach(result, out / "approach.png")
        else:
            result = pf.fit_chase([flights.load_run(n) for n in pf.CHASE_HELD_IN + pf.CHASE_HELD_OUT],
                                  lambda *a, **k: _simulated_chases(pf, *a, **k))
            pf.plot_chase(result, out / "chase.png")
        (out / f"{fit}.json").write_text(json.dumps(_no_nan(result), indent=1, default=_plain) + "\n")
        print(f"{fit}: {json.dumps(result['options'])} -> {out / (fit + '.json')}")
    return 0


def _plain(x):
    return x.item() if hasattr(x, "item") else list(x)


def _no_nan(x):
    """NaN (a statistic a run does not show) as JSON null."""
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_no_nan(v) for v in x]
    if isinstance(x, float) and x != x:
        return None
    return x


def _simulated_chases(pf, reaction, commit_distance, standoff, mean_speed, peak_speed):
    """Open-space chases of one candidate chaser, closed loop with the thesis's
    (as-flown, ``full``) policy: :data:`CHASE_SECONDS` per seed, from the moment
    the person starts walking until the episode ends (a catch ends it)."""
    from dataclasses import replace

    import numpy as np

    from catchme.eval.sim import calibration
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.sim.runner import run_episode

    cell = PROTOCOLS["open-space"].make_cells()[0]
    cell = replace(cell, params={**cell.params, "pursuer_speed": mean_speed, "pursuer_peak_speed": peak_speed})
    vals = {**calibration.values(), "chaser_reaction": reaction, "chaser_commit_distance": commit_distance,
            "chaser_standoff": standoff}
    tracks = []
    for seed in CHASE_SEEDS:
        sc = replace(simhook.scenario_for(cell, vals), duration=CHASE_SECONDS)
        tr = pf.trajectory_track(run_episode(sc, simhook.policy_for(cell), seed, log_frames=False))
        moving = np.flatnonzero(np.hypot(*np.diff(tr.person, axis=0).T) > 0.05 * pf.DT)
        k0 = int(moving[0]) if moving.size else 0
        tracks.append(pf.Track(t=tr.t[k0:], rel=tr.rel[k0:], person=tr.person[k0:]))
    return tracks
