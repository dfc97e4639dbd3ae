"""Why the focus is lost at 1 m: the moving-object sensor's cluster label in
the FOCUS frames where the tracker had no object (docs/calibration.md).

    python scripts/focus_loss_probe.py --runs 4 --cell r1.0
"""
from __future__ import annotations

import argparse
import collections

from eval.harness import PROTOCOLS
from eval.harness.seeds import run_seed
from eval.harness.simhook import policy_for, scenario_for
from eval.sim import run_episode
from policy.clustering import cluster_features_all
from policy.frames import sanitize
from policy.settings import HeuristicSettings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--cell", default="r1.0")
    args = ap.parse_args()
    cell = {c.cell: c for c in PROTOCOLS["focus"].make_cells()}[args.cell]
    s, labels, untracked, focus = HeuristicSettings(), collections.Counter(), 0, 0
    for i in range(args.runs):
        tr = run_episode(scenario_for(cell), policy_for(cell), run_seed(20230601, cell, i))
        for k, d in enumerate(tr.diagnostics):
            if d["state"] != "focus":
                continue
            focus += 1
            if d["tracked_bearing"] is None:
                untracked += 1
                ft = cluster_features_all(sanitize(tr.frames[k]), s)[d["moving_sensor"]]
                edge = ft is not None and ft.seed[1] in (0, 7)
                labels[("none" if ft is None else ft.label.value) + (" (edge column)" if edge else "")] += 1
    print(f"{args.cell}, {args.runs} runs: {focus} FOCUS frames, {untracked} without the object:")
    for k, v in labels.most_common():
        print(f"  {v:4d}  {k}")


if __name__ == "__main__":
    main()
