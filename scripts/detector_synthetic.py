"""False detections of the moving-object detector on a noise-free synthetic
scene: one static person (0.22 m cylinder) at a given distance while the drone
turns in place, for both readings of the thesis's speed estimate.

    python scripts/detector_synthetic.py
"""
import math

from eval.synthetic import render
from policy import HeuristicSettings, MovingObjectDetector, sanitize
from policy.settings import SpeedEstimate


def false_per_minute(mode, yaw_rate_deg, distance, turns=1.0):
    det = MovingObjectDetector(HeuristicSettings(moving_speed_estimate=mode))
    n = int(15 * 360 * turns / yaw_rate_deg)
    hits = 0
    for k in range(n):
        yaw = math.radians(yaw_rate_deg) * k / 15
        frames = sanitize(render((3.5, 3.5), yaw, people=[(3.5 + distance, 3.5, 0.22)]))
        if det.update(frames, yaw, k / 15) is not None:
            hits += 1
            det.reset()
    return hits / (n / 15) * 60


def main():
    dists = (1.0, 1.5, 2.0, 2.5)
    print("| estimate | yaw rate (deg/s) | " + " | ".join(f"{d} m" for d in dists) + " |")
    print("|---|---|" + "---|" * len(dists))
    for mode in SpeedEstimate:
        for rate in (25, 50, 70):
            cells = " | ".join(f"{false_per_minute(mode, rate, d):.1f}" for d in dists)
            print(f"| {mode.value} | {rate} | {cells} |")


if __name__ == "__main__":
    main()
