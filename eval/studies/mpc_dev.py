"""Closed-loop development sweeps of the MPC in the simulator, on dev seeds.

Seeds are plain integers from 10000 on, passed straight to
``catchme.eval.sim.run_episode``: disjoint from the harness's evaluation seeds (those
are spawned from its master seed by ``numpy.random.SeedSequence``), so the
tuning never sees the comparison's own test. Cells are built exactly as the
harness builds them (``catchme.eval.harness.simhook.scenario_for``, calibration
included) and scored by its metric (``outcome_from``)::

    python -m catchme.eval.studies.mpc_dev avoid-through/v2.50 cage/default --seeds 8
    python -m catchme.eval.studies.mpc_dev focus/r1.0 --policy mpc --set yaw.bearing_alpha=0.6 --set cost.w_psi=40
    python -m catchme.eval.studies.mpc_dev maze/default --policy avoid      # the heuristic, same seeds
    python -m catchme.eval.studies.mpc_dev maze/default --seed0 20000 --seeds 60 --against constraints.margin=0.35 \
        --against cost.w_slack_obs=1000.0 --against cost.w_slack_obs2=1000.0   # paired: current vs those

Overrides name a settings part and its field, ``part.field=value`` (``catchme.mpc.settings``:
model, constraints, cost, yaw, escape, solver), or the top-level
``perception_rows``; values are Python literals.

Prints per cell: success rate, mean flight time, outcomes, fallbacks. With
``--against`` it flies the cell a second time with those overrides (on top of
``--set``) on the same seeds and prints the paired tests of the harness
(``catchme.eval.harness.stats``): exact McNemar on success, Wilcoxon signed-rank on
the flight times.
"""
from __future__ import annotations

import argparse
import ast
import sys
import time

import numpy as np


DEV_SEED0 = 10_000


def run_cell(spec: str, policy: str, seeds, overrides: dict | None = None) -> list[dict]:
    """Outcomes of ``policy`` on cell ``protocol/cell`` for each seed."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.sim import run_episode

    pid, cid = spec.split("/")
    proto = PROTOCOLS[pid]
    pol_name = proto.policies[0] if policy == "thesis" else policy
    # as the harness builds it: scenario, score rule and variant come with the cell
    (cell,) = [c for c in proto.make_cells(pol_name, extended=True) if c.cell == cid]
    sc = simhook.scenario_for(cell)
    out = []
    for seed in seeds:
        pol = simhook.policy_for(cell)
        if overrides and hasattr(pol, "settings") and type(pol).__name__ == "MpcPolicy":
            import catchme.mpc as mpc
            pol = mpc.MpcPolicy(apply_overrides(pol.settings, overrides), variant=pol.variant)
        tr = run_episode(sc, pol, seed, log_frames=False)
        o = simhook.outcome_from(tr, cell)
        o["fallbacks"] = getattr(pol, "fallbacks", 0)
        out.append(o)
    return out


def _value(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def apply_overrides(settings, overrides: dict):
    """``settings`` with dotted overrides (``{"cost.w_poc": 30.0}``) applied."""
    parts: dict = {}
    for name, value in overrides.items():
        part, _, fld = name.rpartition(".")
        if part:
            parts.setdefault(part, {})[fld] = value
        else:
            parts[name] = value
    return settings.replace(**parts)


def _summary(o: list[dict]) -> str:
    kinds = {}
    for x in o:
        kinds[x["outcome"]] = kinds.get(x["outcome"], 0) + 1
    return (f"success {np.mean([x['success'] for x in o]):.2f}, "
            f"mean flight time {np.mean([x['flight_time'] for x in o]):.1f} s, {kinds}, "
            f"fallbacks {sum(x['fallbacks'] for x in o)}")


def _overrides(items) -> dict:
    return {k: _value(v) for k, v in (s.split("=", 1) for s in items)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cells", nargs="+", help="protocol/cell, e.g. avoid-wall/v2.50, cage/default, focus/r1.0")
    ap.add_argument("--policy", default="mpc", help="harness policy name (mpc, mpc-full, avoid, thesis, ...)")
    ap.add_argument("--seeds", type=int, default=8, help="number of dev seeds")
    ap.add_argument("--seed0", type=int, default=DEV_SEED0, help=f"first dev seed (default {DEV_SEED0})")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="MpcSettings override, part.field=value, e.g. cost.w_poc=30 (repeatable)")
    ap.add_argument("--against", action="append", default=[], metavar="FIELD=VALUE",
                    help="also fly with this override on top of --set, same seeds, paired tests (repeatable)")
    args = ap.parse_args(argv)
    overrides = _overrides(args.set)
    against = {**overrides, **_overrides(args.against)} if args.against else None
    import catchme.mpc as mpc
    for o in (overrides, against or {}):
        try:
            apply_overrides(mpc.MpcSettings(), o)
        except (ValueError, TypeError) as e:
            ap.error(str(e))
    seeds = range(args.seed0, args.seed0 + args.seeds)
    for spec in args.cells:
        t0 = time.perf_counter()
        o = run_cell(spec, args.policy, seeds, overrides)
        print(f"{spec} {args.policy} {overrides or ''}: {_summary(o)} ({time.perf_counter() - t0:.0f} s)",
              flush=True)
        if against is None:
            continue
        from catchme.eval.harness.stats import mcnemar_exact, paired_flight_times
        b = run_cell(spec, args.policy, seeds, against)
        print(f"{spec} {args.policy} {against}: {_summary(b)}", flush=True)
        mc = mcnemar_exact([x["success"] for x in o], [x["success"] for x in b])
        ft = paired_flight_times([x["flight_time"] for x in o], [x["flight_time"] for x in b])
        print(f"  paired, {ft.n_pairs} seeds from {args.seed0}: success only first {mc.only_a}, only second "
              f"{mc.only_b}, McNemar p = {mc.pvalue:.2g}; flight time first/second {ft.ratio.estimate:.3f} "
              f"[{ft.ratio.lo:.3f}, {ft.ratio.hi:.3f}], Wilcoxon p = {ft.wilcoxon_p:.2g}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
