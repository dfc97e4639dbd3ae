"""Benchmark (not a test): simulated seconds per wall-clock second of a 120 s
open-space chase with the heuristic (full variant), one core.

The episode flies on after a catch (``stop_on_crash=False``) so that every
run covers the full 120 s. Prints each run's ratio, the median, and where the
time goes (cProfile of one run, grouped by module).

Usage: python scripts/bench_sim.py [--runs N]
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--scenario", default="open-space")
    ap.add_argument("--subrays", type=int, default=None, help="override sensor.subrays (default: scenario's)")
    args = ap.parse_args()
    import policy
    from eval.sim import load, run_episode

    sc = load(args.scenario)
    if args.subrays:
        from dataclasses import replace
        sc = replace(sc, sensor=replace(sc.sensor, subrays=args.subrays))
    ratios, cpu_ratios = [], []
    for seed in range(args.runs):
        pol = policy.HeuristicPolicy(variant=policy.Variant(sc.variant))
        t0, c0 = time.perf_counter(), time.process_time()
        tr = run_episode(sc, pol, seed, stop_on_crash=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        ratios.append(sc.duration / wall)
        cpu_ratios.append(sc.duration / cpu)
        print(f"seed {seed}: {sc.duration:.0f} s simulated in {wall:.2f} s wall ({cpu:.2f} s CPU) = "
              f"{ratios[-1]:.0f}x real time ({cpu_ratios[-1]:.0f}x per CPU second; "
              f"{len(tr.frame_t)} frames, first outcome {tr.outcome})")
    print(f"median {statistics.median(ratios):.0f}x real time (wall clock), "
          f"{statistics.median(cpu_ratios):.0f}x per CPU second, over {args.runs} runs")
    try:
        import os
        print(f"load average while running: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    except OSError:
        pass
    prof = cProfile.Profile()
    pol = policy.HeuristicPolicy(variant=policy.Variant(sc.variant))
    prof.enable()
    run_episode(sc, pol, 0, stop_on_crash=False)
    prof.disable()
    st = pstats.Stats(prof)
    total = max(v[3] for v in st.stats.values())  # cumulative time of run_episode
    parts = {"sensor (ToFDeck.measure)": ("sensor.py", "measure"),
             "policy (HeuristicPolicy.step)": ("heuristic.py", "step"),
             "people (Person.step)": ("people.py", "step"),
             "flight model (flight.step)": ("flight.py", "step"),
             "collision checks (nearest_distance)": ("world.py", "nearest_distance")}
    print("where the time goes (one profiled run, cumulative time per part):")
    for label, (mod, func) in parts.items():
        cum = sum(v[3] for (fn, _, fu), v in st.stats.items() if fn.endswith(mod) and fu == func
)
        print(f"  {label:38s} {100 * cum / total:5.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
