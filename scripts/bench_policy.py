"""Benchmark: wall time of one HeuristicPolicy.step (full variant) in Python.

Steps the policy through the demo's synthetic approach (frames rendered
beforehand, so only the policy is timed) and prints the median and 99th
percentile per step over several repeats.

    python scripts/bench_policy.py [--steps 2000] [--repeats 5]
"""
import argparse
import json
import math
import time

import numpy as np

from eval.synthetic import render
from policy import HeuristicPolicy, Variant


def scene(n):
    rng = np.random.default_rng(0)
    frames, yaws = [], []
    for k in range(n):
        t = k / 15
        yaw = math.radians(25) * t
        ang = 0.3 * math.sin(0.5 * t)
        dist = 1.0 + 1.5 * (1 + math.cos(0.7 * t)) / 2
        person = (3.5 + dist * math.cos(ang), 3.5 + dist * math.sin(ang), 0.22)
        f = render((3.5, 3.5), yaw, people=[person])
        f[rng.random(f.shape) < 0.05] = np.nan  # some invalid zones
        frames.append(f * (1 + 0.02 * rng.standard_normal(f.shape)))
        yaws.append(yaw)
    return frames, yaws


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variant", default="full", choices=[v.value for v in Variant])
    args = ap.parse_args()
    frames, yaws = scene(args.steps)
    per_step = []
    for _ in range(args.repeats):
        pol = HeuristicPolicy(variant=args.variant)
        for k, (f, y) in enumerate(zip(frames, yaws)):
            t0 = time.perf_counter()
            pol.step(f, y, k / 15)
            per_step.append(time.perf_counter() - t0)
    us = np.array(per_step) * 1e6
    out = {"variant": args.variant, "steps": len(us), "median_us": round(float(np.median(us)), 1),
           "p99_us": round(float(np.percentile(us, 99)), 1)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
