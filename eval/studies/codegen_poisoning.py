"""Issue 14's poisoning reproducers on the host build of the MPC's solver.

    python -m catchme.eval.studies.codegen_poisoning [--json FILE]

1. A recorded focus flight (seed 0) with one ``cmqp_solve`` whose q entries
   are all 1e5 at frame 40: how many later frames are more than 1e-2 off the
   converged optimum, and how many of those are unflagged with errors above 0.1.
2. The QP ``q = 0`` with the nominal parameters' bounds (answer x = 0) right
   after one call with q = 1e5: its x and status.
3. 300 trials through ``cmqp_solve_params``: five recorded frames, one
   extreme parameter vector (box corners, uniform in the box, out of range),
   then the next recorded frame: how many are unflagged and worse than a
   cold solve by more than 0.05, and the largest unflagged error.

4. No bad call: the recorded flights of :mod:`catchme.eval.studies.codegen_flights`
   in order (cold at each flight's start): cold starts, command errors,
   frames worse than a cold solve by more than 1e-2, largest dual residual
   bound (``--flights``; about a minute).

"Unflagged": no flag of CMQP_MAY_BE_WRONG (31; before issue 14 no flag at
all). Errors are the command's (u_0, m/s and rad/s) against OSQP at 1e-9.
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np


MAY_BE_WRONG = 31
TOL = 0.05


def main(flights: bool = False) -> dict:
    from catchme.codegen.admm import osqp_reference
    from catchme.codegen.emit import SolverSpec
    from catchme.codegen.host import CSolver
    from catchme.codegen.mpc_source import mpc_problem
    from catchme.eval.studies.codegen_flights import record

    pr = mpc_problem()
    tmp = tempfile.TemporaryDirectory(prefix="cmqp-poison-")
    cs = CSolver(SolverSpec(pr), folder=tmp.name)
    cold = CSolver.load(tmp.name)
    params = record((("focus", 0),))[0]
    q, l, u = pr.vectors(params)
    ref = osqp_reference(pr.P, pr.A)
    xs = np.array([ref(q[i], l[i], u[i])[0] for i in range(len(q))])
    err = lambda x, i: float(np.abs(x[:3] - xs[i, :3]).max())  # noqa: E731
    out = {}
    # 1
    k = 40
    cs.reset()
    for i in range(k):
        cs.solve(q[i], l[i], u[i])
    _, st_bad = cs.solve(np.full(pr.n, 1e5), l[k], u[k])
    e, s = zip(*[(err(x, i), st) for i in range(k + 1, len(q)) for x, st in [cs.solve(q[i], l[i], u[i])]])
    e, s = np.array(e), np.array(s)
    out["focus_q1e5"] = {"bad_call_status": int(st_bad), "frames_after": len(e), "off_by_1e-2": int((e > 1e-2).sum()),
                         "unflagged_above_0.1": int((((s & MAY_BE_WRONG) == 0) & (e > 0.1)).sum()),
                         "max_error": float(e.max())}
    # 2
    _, l0, u0 = pr.vectors(pr.p_nominal)
    cs.reset()
    for i in range(10):
        cs.solve(q[i], l[i], u[i])
    cs.solve(np.full(pr.n, 1e5), l[10], u[10])
    x, st = cs.solve(np.zeros(pr.n), l0, u0)
    out["trivial_after_bad"] = {"x_u0": [round(float(v), 4) for v in x[:3]], "status": int(st)}
    # 3
    rng = np.random.default_rng(0)
    bad, worst = 0, 0.0
    for t in range(300):
        i = int(rng.integers(5, len(params)))
        cs.reset()
        for j in range(i - 5, i):
            cs.solve_params(params[j])
        kind = t % 3
        p = (np.where(rng.uniform(size=pr.n_p) < 0.5, pr.p_lo, pr.p_hi) if kind == 0 else
             rng.uniform(pr.p_lo, pr.p_hi) if kind == 1 else params[i] + rng.normal(0, 3, pr.n_p) * (pr.p_hi - pr.p_lo))
        cs.solve_params(p)
        x, st = cs.solve_params(params[i])
        cold.reset()
        ec = err(cold.solve_params(params[i])[0], i)
        if not st & MAY_BE_WRONG:
            worst = max(worst, err(x, i))
            bad += err(x, i) > ec + TOL
    out["extreme_params"] = {"trials": 300, "unflagged_worse_than_cold": int(bad), "max_unflagged_error": worst}
    if flights:
        out["flights"] = clean_flights(cs, cold, pr, ref)
    return out


def clean_flights(cs, cold, pr, ref) -> dict:
    """Part 4: the recorded flights without any bad call."""
    from catchme.eval.studies.codegen_flights import record
    params, ep, _ = record()
    q, l, u = pr.vectors(params)
    e, ec, st, rd = (np.empty(len(q)) for _ in range(4))
    for i in range(len(q)):
        if i == 0 or ep[i] != ep[i - 1]:
            cs.reset()
        xr = ref(q[i], l[i], u[i])[0]
        x, st[i] = cs.solve(q[i], l[i], u[i])
        rd[i] = cs.last_dual_residual if hasattr(cs, "last_dual_residual") else np.nan
        cold.reset()
        e[i], ec[i] = np.abs(x[:3] - xr[:3]).max(), np.abs(cold.solve(q[i], l[i], u[i])[0][:3] - xr[:3]).max()
    st = st.astype(int)
    return {"frames": len(q), "cold_starts": int(np.count_nonzero(st & 32)),
            "not_converged": int(np.count_nonzero(st & 4)), "not_optimal": int(np.count_nonzero(st & 16)),
            "err_median_p95_p99_max": [float(v) for v in np.percentile(e, [50, 95, 99, 100])],
            "worse_than_cold_by_1e-2": int((e > ec + 1e-2).sum()), "max_excess_over_cold": float((e - ec).max()),
            "dual_residual_bound_p99_max": [float(v) for v in np.nanpercentile(rd, [99, 100])] if np.isfinite(rd).any() else None}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--flights", action="store_true", help="also part 4 (the clean recorded flights)")
    a = ap.parse_args()
    res = main(a.flights)
    print(json.dumps(res, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1))
