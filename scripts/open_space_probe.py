"""Open-space sensitivity probe: the calibrated scenario with a slower chaser.

Prints, per chaser mean speed, the share of full flights, the flight-time
ratio and why the runs ended (docs/reproduction.md). Usage:

    python scripts/open_space_probe.py --runs 20 --speeds 1.5 1.0 0.7
"""
from __future__ import annotations

import argparse
import collections
from multiprocessing import Pool

from eval.harness import PROTOCOLS
from eval.harness.seeds import run_seed
from eval.harness.simhook import _set_person, policy_for, scenario_for
from eval.sim import run_episode

CELL = PROTOCOLS["open-space"].make_cells()[0]


def _one(args):
    speed, seed = args
    sc = _set_person(scenario_for(CELL), 0, {"mean_speed": speed, "peak_speed": speed + 0.5})
    tr = run_episode(sc, policy_for(CELL), seed, log_frames=False)
    states = [d["state"] for d in tr.diagnostics]
    detected = "focus" in states
    return tr.outcome, tr.flight_time / sc.duration, detected


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--speeds", type=float, nargs="+", default=[1.5, 1.0, 0.7])
    args = ap.parse_args()
    with Pool(2) as pool:
        for v in args.speeds:
            res = pool.map(_one, [(v, run_seed(20230601, CELL, i)) for i in range(args.runs)])
            full = sum(r[0] == "survived" for r in res)
            ratio = sum(r[1] for r in res) / len(res)
            undetected = sum(r[0] != "survived" and not r[2] for r in res)
            ends = collections.Counter(r[0] for r in res)
            print(f"mean {v:.2f} m/s (peak {v + 0.5:.2f}): full {full}/{len(res)}, "
                  f"flight-time ratio {ratio:.3f}, ended {dict(ends)}, "
                  f"caught before any FOCUS {undetected}")


if __name__ == "__main__":
    main()
