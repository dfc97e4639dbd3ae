"""Synthetic-scene sanity figures of the MPC against the heuristic (docs/mpc.md section 6).

Focus scene (tests/test_mpc_policy.py): fraction of frames from detection on
with the person in the moving-object sensor's view, per radius. Approach scene
(tests/test_mpc_scenes.py): minimum separation (m) per approach speed, for
heuristic avoid, MPC avoid, MPC full. Run: ``python scripts/mpc_scenes.py``.
"""
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from test_mpc_policy import focus_scene, in_view_fraction  # noqa: E402
from test_mpc_scenes import approach_scene  # noqa: E402

from mpc import MpcPolicy  # noqa: E402
from policy import HeuristicPolicy  # noqa: E402

if __name__ == "__main__":
    for r in (0.5, 0.75, 1.0):
        print(f"focus r={r}: yaw PID {in_view_fraction(focus_scene(HeuristicPolicy(variant='focus'), r)):.2f}, "
              f"MPC {in_view_fraction(focus_scene(MpcPolicy(), r)):.2f}")
    for v in (1.5, 2.5, 3.5):
        seps = [float(approach_scene(p, speed=v)["sep"].min()) for p in
                (HeuristicPolicy(variant="avoid"), MpcPolicy(variant="avoid"), MpcPolicy(variant="full"))]
        print(f"approach {v} m/s: heuristic avoid {seps[0]:.2f}, MPC avoid {seps[1]:.2f}, MPC full {seps[2]:.2f}")
