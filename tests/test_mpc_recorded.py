"""The MPC on instances from the real VL53L5CX flights: every QP posed from
recorded frames solves, meets the hard constraints and has a small KKT
residual. Skips when the recordings are absent (as tests/test_recordings.py)."""
import numpy as np
import pytest

from catchme.mpc import MpcPolicy, kkt_residuals, layout, qp_vectors
from catchme.eval.data import recordings as R

ROOT = R.data_root()
needs_data = pytest.mark.skipif(ROOT is None, reason="real recordings not found (CATCHME_DATA)")


@pytest.mark.slow
@needs_data
@pytest.mark.parametrize("variant", ["full", "avoid"])
def test_recorded_instances(variant):
    runs = R.list_runs()
    pol = MpcPolicy(variant=variant)
    s, lay = pol.settings, layout(pol.settings)
    n = 0
    for name in runs[:: max(1, len(runs) // 3)][:3]:
        rec = R.load_run(name)
        pol.reset()
        m = min(len(rec.t), 120)
        yaws = rec.yaw_at(rec.t[:m])
        for k in range(m):
            cmd = pol.step(rec.frames[k], yaws[k], rec.t[k])
            a = cmd.as_array()
            assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= [s.model.max_speed, s.model.max_speed, s.model.max_yaw_rate])
            res = pol.result
            assert res.ok, (name, k, res.status)
            q, lo, up = qp_vectors(s, pol.params)
            prim, dual, _ = kkt_residuals(pol.solver.P, q, pol.solver.A, lo, up, res.z, res.y)
            assert prim < 1e-4 and dual < 1e-4 * max(1.0, np.abs(q).max()), (name, k, prim, dual)
            az = pol.solver.A @ res.z
            for block in ("budget", "obstacle"):
                assert np.all(az[lay.rows[block]] <= up[lay.rows[block]] + 1e-4)
            n += 1
    assert pol.fallbacks == 0 and n > 100
