"""The shipped default episode (``catchme sim``: the open space, the heuristic
as flown) over the first seeds, under named sensor and body settings.

Issue 21, point 7 asks that this default show the thesis's behaviour (the
drone detects the person, turns to it and escapes; median flight over seeds
0-7 at least 60 s). This study measures it, and what each model change does
to it, with everything else as ``catchme sim`` flies it (the packaged
calibration, the scenario's variant).

Run ``python -m catchme.eval.studies.default_episode`` (add ``--incidence none``
or ``--body walker`` to fly another world).
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np


def scenario(name: str = "open-space", incidence: str | None = None, body: str | None = None,
             mix: float | None = None):
    """The shipped scenario as ``catchme sim`` flies it, with the settings given."""
    from catchme.eval.sim import calibration as cal
    from catchme.eval.sim import load
    from catchme.eval.sim.body import BodyKind, BodyParams

    sc = cal.apply(load(name), cal.values(cal.PATH))
    if incidence is not None or mix is not None:
        sens = sc.sensor
        if incidence is not None:
            sens = replace(sens, incidence=incidence)
        if mix is not None:
            sens = replace(sens, person_mix_min=mix)
        sc = replace(sc, sensor=sens)
    if body is not None:
        sc = replace(sc, people=tuple(replace(p, params=replace(p.params, body=BodyParams(kind=BodyKind(body))))
                                      for p in sc.people))
    return sc


def episode_row(sc, seed: int, policy) -> dict:
    """Outcome, flight time, share of time moving (> 0.1 m/s) and in SEARCH."""
    from catchme.eval.sim import run_episode

    tr = run_episode(sc, policy, seed)
    speed = np.hypot(*tr.velocity.T)
    states = [str(d.get("state")) for d in tr.diagnostics]
    search = float(np.mean([s.endswith("search") or s.endswith("SEARCH") for s in states])) if states else np.nan
    return {"seed": seed, "outcome": tr.outcome, "flight_time": float(tr.flight_time),
            "moving": float(np.mean(speed > 0.1)), "search": search,
            "focus_entered": any(s.endswith("focus") or s.endswith("FOCUS") for s in states)}


def rows(seeds=range(8), **settings) -> list[dict]:
    import catchme.policy as policy

    sc = scenario(**settings)
    out = []
    for seed in seeds:
        pol = policy.HeuristicPolicy(policy.HeuristicSettings.as_flown(), variant=policy.Variant(sc.variant))
        out.append(episode_row(sc, seed, pol))
    return out


def report_lines(rs) -> list[str]:
    lines = ["| seed | outcome | flight (s) | moving | in SEARCH | entered FOCUS |", "|---|---|---|---|---|---|"]
    for r in rs:
        lines.append(f"| {r['seed']} | {r['outcome']} | {r['flight_time']:.1f} | {r['moving']:.2f} | "
                     f"{r['search']:.2f} | {'yes' if r['focus_entered'] else 'no'} |")
    ft = [r["flight_time"] for r in rs]
    outs = sorted({r["outcome"] for r in rs})
    lines.append("")
    lines.append(f"median flight {np.median(ft):.1f} s; " + ", ".join(
        f"{o} {sum(r['outcome'] == o for r in rs)}" for o in outs) + f" of {len(rs)}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.default_episode",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=8, help="seeds 0..N-1 (default 8)")
    ap.add_argument("--scenario", default="open-space")
    ap.add_argument("--incidence", choices=("lambert", "none"), default=None,
                    help="sensor incidence law (default: the scenario's)")
    ap.add_argument("--body", choices=("cylinder", "walker"), default=None,
                    help="the person's body (default: the scenario's)")
    ap.add_argument("--mix", type=float, default=None, help="SensorParams.person_mix_min (default: the scenario's)")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds: must be >= 1")
    if args.mix is not None and not 0.0 <= args.mix <= 1.0:
        ap.error("--mix: must be in [0, 1]")
    rs = rows(range(args.seeds), name=args.scenario, incidence=args.incidence, body=args.body, mix=args.mix)
    print("\n".join(report_lines(rs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
