"""Closed-loop golden regression: MpcPolicy (full and avoid) against a person
walking at the drone at 2.5 m/s in the synthetic 7 x 7 m room.

Regenerate (after an intended change of the MPC, and say so in the commit):

    python -m catchme.eval.studies.mpc_golden --regenerate
    python -m catchme.eval.studies.mpc_golden --summary [FILE]   # separation, peak speed, fallbacks
"""
from pathlib import Path

import numpy as np
import pytest

from catchme.eval.studies.mpc_golden import arrays, run

GOLDEN = Path(__file__).parent / "golden" / "mpc_approach.npz"


@pytest.mark.skipif(not GOLDEN.exists(),
                    reason="golden file missing: python -m catchme.eval.studies.mpc_golden --regenerate")
def test_closed_loop_matches_golden():
    gold = np.load(GOLDEN)
    now = arrays()
    assert set(gold.files) == set(now)
    for k in gold.files:
        # OSQP stops at a tolerance, so allow small differences across BLAS/CPU.
        np.testing.assert_allclose(now[k], gold[k], atol=2e-3, err_msg=k)


def test_closed_loop_keeps_clear_without_fallback():
    for variant in ("full", "avoid"):
        r = run(variant)
        assert int(r["fallbacks"]) == 0
        assert r["sep"].min() > 0.1, (variant, r["sep"].min())
