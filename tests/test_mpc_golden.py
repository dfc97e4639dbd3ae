"""Closed-loop golden regression: MpcPolicy (full and avoid) against a person
walking at the drone at 2.5 m/s in the synthetic 7 x 7 m room.

Regenerate (after an intended change of the MPC, and say so in the commit):

    python tests/test_mpc_golden.py --regenerate
    python tests/test_mpc_golden.py --summary [FILE]   # separation, peak speed, fallbacks
"""
import sys
from pathlib import Path

import numpy as np
import pytest

from catchme.eval.studies.scenes import approach_scene
from catchme.mpc import MpcPolicy

GOLDEN = Path(__file__).parent / "golden" / "mpc_approach.npz"
SCENE = {"speed": 2.5, "duration": 4.0, "start": (6.0, 4.0)}


def run(variant):
    pol = MpcPolicy(variant=variant)
    out = approach_scene(pol, **SCENE)
    out["fallbacks"] = np.array(pol.fallbacks)
    return out


def _arrays():
    out = {}
    for variant in ("full", "avoid"):
        for k, v in run(variant).items():
            out[f"{variant}_{k}"] = v
    return out


@pytest.mark.skipif(not GOLDEN.exists(), reason="golden file missing: run with --regenerate")
def test_closed_loop_matches_golden():
    gold = np.load(GOLDEN)
    now = _arrays()
    assert set(gold.files) == set(now)
    for k in gold.files:
        # OSQP stops at a tolerance, so allow small differences across BLAS/CPU.
        np.testing.assert_allclose(now[k], gold[k], atol=2e-3, err_msg=k)


def test_closed_loop_keeps_clear_without_fallback():
    for variant in ("full", "avoid"):
        r = run(variant)
        assert int(r["fallbacks"]) == 0
        assert r["sep"].min() > 0.1, (variant, r["sep"].min())


def summary(path=GOLDEN) -> str:
    """Per variant: minimum separation (m), peak commanded planar speed (m/s), fallbacks."""
    g = np.load(path)
    return "\n".join(f"{v}: min separation {g[v + '_sep'].min():.3f} m, peak speed "
                     f"{np.hypot(*g[v + '_cmds'][:, :2].T).max():.3f} m/s, fallbacks {int(g[v + '_fallbacks'])}"
                     for v in ("full", "avoid"))


if __name__ == "__main__" and "--regenerate" in sys.argv:
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **_arrays())
    print(f"wrote {GOLDEN}")
elif __name__ == "__main__" and "--summary" in sys.argv:  # python tests/test_mpc_golden.py --summary [FILE]
    rest = [a for a in sys.argv[1:] if a != "--summary"]
    print(summary(rest[0] if rest else GOLDEN))
