"""How often the MPC step's solver ends NOT_CONVERGED on recorded frames, and
what a per-row rho retuned on them would change.

``catchme codegen bench --convergence`` replays the real recordings through
the C step (MPC back-end, host build: ``CMpcStepPolicy``) as the step bench
does (``step_bench.recorded_inputs``: the bench's 300 steps, seed 3, and a
held-out 600, seed 11), counts the steps whose solver status has
``CMQP_NOT_CONVERGED`` (a row violated by more than 1e-2 at the end), and
then solves the same parameter vectors, warm-started in order, with the
solver's float32 model (``admm.Admm.run``) for the shipped per-row rho
(``mpc_source.RHO``) and for :data:`CANDIDATE`, at 22 and 30 iterations:
the NOT_CONVERGED rate and the command error against OSQP converged to 1e-9.
Needs the recordings (``CATCHME_DATA`` or ../shared/data/matrix-tof-flights).
"""
from __future__ import annotations

import numpy as np

from catchme.codegen.mpc_source import RHO

#: per-row rho found by a grid over (base, obstacle, budget, slack, box, alpha)
#: on the bench's 300 recorded steps (not the held-out ones), at 22 iterations
CANDIDATE = (0.05, {"box": 3.16, "slack": 31.6, "budget": 10.0, "obstacle": 7.0, "view": 10.0})


def recorded_params(recordings, n_steps: int, seed: int) -> tuple[list, float]:
    """Parameter vectors of the C step on recorded sequences (one array per
    sequence) and the C step's own NOT_CONVERGED rate on them; ``recordings``
    as ``step_bench.recorded_inputs`` takes them."""
    from catchme.codegen import step, step_bench
    seqs = step_bench.recorded_inputs(recordings, n_steps, seed=seed)
    pol = step.CMpcStepPolicy()
    params, st = [], []
    for seq in seqs:
        pol.reset()
        ps = []
        for f, yaw, t in seq:
            pol.step(f, yaw, t)
            ps.append(pol.params.copy())
            st.append(pol.status)
        params.append(np.array(ps))
    solver = (np.array(st) >> step.SOLVER_SHIFT) & 0x3F
    return params, float(((solver & 4) != 0).mean())


def model_rates(params: list, rho: tuple, iters: int, alpha: float = 1.7, viol_tol: float = 1e-2) -> dict:
    """NOT_CONVERGED rate and command error (vs OSQP 1e-9) of the float32 model."""
    from catchme.codegen.admm import Admm, osqp_reference
    from catchme.codegen.mpc_source import mpc_problem
    pr = mpc_problem()
    ref = osqp_reference(pr.P, pr.A)
    adm = Admm.setup(pr.P, pr.A, pr.rho_rows(*rho), iters)
    adm.alpha = alpha
    nc, err = 0, []
    for ps in params:
        warm = None
        for p in ps:
            q, l, u = (np.array(v).ravel() for v in pr.pack(p))
            x, warm = adm.run(q, l, u, warm=warm, dtype=np.float32)
            ax = pr.A @ x
            nc += np.maximum(np.maximum(l - ax, ax - u), 0).max() > viol_tol
            err.append(np.abs(x[:3] - ref(q, l, u)[0][:3]).max())
    err = np.array(err)
    return {"not_converged": nc / len(err), "err_p50": float(np.percentile(err, 50)),
            "err_p95": float(np.percentile(err, 95)), "err_max": float(err.max()), "steps": len(err)}


def main(recordings, steps: int = 300, heldout: int = 600) -> int:
    """Print the table; ``recordings()`` gives a fresh iterable of recorded runs."""
    sets = {"bench (seed 3)": recorded_params(recordings(), steps, 3),
            "held-out (seed 11)": recorded_params(recordings(), heldout, 11)}
    for name, (_, rate) in sets.items():
        print(f"C step (host), shipped solver, {name}: NOT_CONVERGED {100 * rate:.1f} %")
    print("\n| solver (float32 model) | iterations | set | NOT_CONVERGED | command error p50 / p95 / max |")
    print("|---|---:|---|---:|---|")
    for label, rho in (("shipped rho", RHO), ("candidate rho", CANDIDATE)):
        for iters in (22, 30):
            for name, (params, _) in sets.items():
                r = model_rates(params, rho, iters)
                print(f"| {label} | {iters} | {name} | {100 * r['not_converged']:.1f} % | "
                      f"{r['err_p50']:.2g} / {r['err_p95']:.2g} / {r['err_max']:.2g} |", flush=True)
    return 0
