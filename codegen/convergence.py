"""How often the MPC step's solver ends NOT_CONVERGED on recorded frames,
for the shipped per-row rho (``mpc_source.RHO``) and the one before it
(``mpc_source.RHO_ISSUE14``), in and out of the sample the rho was searched on.

``catchme codegen bench --convergence`` replays the real recordings through
the C step (MPC back-end, host build: ``CMpcStepPolicy``) as the step bench
does (``step_bench.recorded_inputs``) and counts the steps whose solver status
has ``CMQP_NOT_CONVERGED`` (a row of the answer, clamped to its box rows,
violated by more than 1e-2). The sets: the bench's 300 steps (seed 3) and two more of
600 (seeds 12, 13), all from the first ten runs (the search's sample,
:data:`FIT`); seed 11 on the same ten runs (other stretches of the sample's
runs); and seeds 11 and 21 on the other nineteen runs (held out: runs the
search never saw, :data:`HELD_OUT`). Then the same parameter vectors, warm-started
in order, through the solver's float32 model (``admm.Admm.run``) for both rho:
the NOT_CONVERGED rate and the command error against OSQP converged to 1e-9
(the model counts as the C does, but chains its warm starts without the C's
cold restarts).
``search`` is the coordinate search that gave ``RHO``. Needs the recordings
(``CATCHME_DATA`` or ../shared/data/matrix-tof-flights).
"""
from __future__ import annotations

import numpy as np

from catchme.codegen.emit import SolverSpec
from catchme.codegen.mpc_source import RHO, RHO_ISSUE14

#: the shipped solver's iteration count (``emit.SolverSpec.iters``)
ITERS = SolverSpec.iters

#: the search's sample: (label, first or other runs, steps, seed)
FIT = (("bench, seed 3", "first", 300, 3), ("seed 12", "first", 600, 12), ("seed 13", "first", 600, 13))
#: out of the sample: other stretches of the sample's runs, and runs it never saw
HELD_OUT = (("seed 11, the sample's runs", "first", 600, 11), ("seed 11, the other 19 runs", "other", 1140, 11),
            ("seed 21, the other 19 runs", "other", 1140, 21))
N_FIT_RUNS = 10


def frame_sets(recordings, sets, settings=None) -> dict:
    """label -> (parameter vectors per sequence, the C step's NOT_CONVERGED
    rate); ``recordings()`` gives a fresh list of recorded runs in order;
    ``settings``: the MPC's (None: the defaults)."""
    out = {}
    for label, which, n, seed in sets:
        runs = recordings()
        runs = runs[:N_FIT_RUNS] if which == "first" else runs[N_FIT_RUNS:]
        out[label] = recorded_params(iter(runs), n, seed, settings)
    return out


def recorded_params(recordings, n_steps: int, seed: int, settings=None) -> tuple[list, float]:
    """Parameter vectors of the C step on recorded sequences (one array per
    sequence) and the C step's own NOT_CONVERGED rate on them; ``recordings``
    as ``step_bench.recorded_inputs`` takes them."""
    from catchme.codegen import step, step_bench
    seqs = step_bench.recorded_inputs(recordings, n_steps, seed=seed)
    pol = step.CMpcStepPolicy(settings)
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


def model_rates(params: list, rho: tuple, iters: int, alpha: float = 1.7, viol_tol: float = 1e-2,
                settings=None, shift: bool = False) -> dict:
    """NOT_CONVERGED rate and command error (vs OSQP 1e-9) of the float32 model;
    ``shift``: each warm start time-shifted first (``mpc_source.shift_maps``)."""
    from catchme.codegen.admm import Admm, osqp_reference
    from catchme.codegen.mpc_source import mpc_problem, shift_maps
    pr = mpc_problem(settings)
    maps = shift_maps(settings) if shift else None
    ref = osqp_reference(pr.P, pr.A)
    adm = Admm.setup(pr.P, pr.A, pr.rho_rows(*rho), iters)
    adm.alpha = alpha
    nc, err = 0, []
    for ps in params:
        warm = None
        for p in ps:
            q, l, u = (np.array(v).ravel() for v in pr.pack(p))
            if maps is not None and warm is not None:
                warm = adm.shifted(warm, *maps)
            x, warm = adm.run(q, l, u, warm=warm, dtype=np.float32)
            ax = pr.A @ x
            nc += np.maximum(np.maximum(l - ax, ax - u), 0).max() > viol_tol
            err.append(np.abs(x[:3] - ref(q, l, u)[0][:3]).max())
    err = np.array(err)
    return {"not_converged": nc / len(err), "err_p50": float(np.percentile(err, 50)),
            "err_p95": float(np.percentile(err, 95)), "err_max": float(err.max()), "steps": len(err)}


#: where the search started: the candidate of the session before (a grid on the
#: bench's 300 steps), itself from RHO_ISSUE14
START = (0.05, {"box": 3.16, "slack": 31.6, "budget": 10.0, "obstacle": 7.0, "view": 10.0, "velocity": 7.0})


def search(sets: list, iters: int = 22, start=START, rounds: int = 3,
           factors=(0.5, 0.7, 0.85, 1.2, 1.4, 2.0), log=print) -> tuple:
    """Coordinate search of the per-row rho (each block's multiplier, then the
    base) for the fewest NOT_CONVERGED steps of the float32 model, the mean
    rate over ``sets`` (each a list of sequences of parameter vectors), each
    value tried at ``factors`` of its current one, for ``rounds`` rounds or
    until none improves. RHO came from it on the parameter vectors of the C
    step before RHO (with RHO_ISSUE14, the same runs, steps and seeds as
    :data:`FIT`); on those of the step with RHO (``search([p for p, _ in
    frame_sets(runs, FIT).values()])``, ``runs`` as ``main`` takes it) it gives
    base 0.05 and box 2.686, slack 15.8, budget 8.5, obstacle 7.0, view 8.5:
    close to RHO, not the same (the vectors depend on the solver that made
    them), not shipped."""
    base, mult = start[0], dict(start[1])

    def rate(rho):
        return float(np.mean([model_rates(p, rho, iters)["not_converged"] for p in sets]))
    best = rate((base, mult))
    for _ in range(rounds):
        improved = False
        for name in [*mult, "base"]:
            for f in factors:
                b2, m2 = (base * f, mult) if name == "base" else (base, {**mult, name: mult[name] * f})
                r = rate((b2, m2))
                if r < best - 1e-12:
                    best, base, mult, improved = r, b2, m2, True
                    log(f"{name} x{f}: {100 * r:.2f} %")
        if not improved:
            break
    return base, mult


def parameter_moves(sets: dict, settings=None, n_extreme: int = 300, seed: int = 0) -> dict:
    """What ``cmqp_solve_params``' cold start on a jump (``CMQP_JUMP_MAX``,
    ``emit.JUMP_MAX``) compares, the mean move in range widths
    (``emit.parameter_jump``): its largest between consecutive recorded steps
    of each set (label -> move), and (``"extreme"``) its smallest from
    ``n_extreme`` in-range extreme vectors (box corners, uniform in the box,
    a recorded step plus 3 range widths of noise clamped into the box, in
    turn) to a recorded step drawn at random."""
    from catchme.codegen.emit import parameter_jump
    from catchme.codegen.mpc_source import mpc_problem
    pr = mpc_problem(settings)
    out = {label: max(parameter_jump(pr, s[i - 1], s[i]) for s in params for i in range(1, len(s)))
           for label, (params, _) in sets.items()}
    rec = np.vstack([s for params, _ in sets.values() for s in params])
    rng, w = np.random.default_rng(seed), pr.p_hi - pr.p_lo
    moves = []
    for k in range(n_extreme):
        r = rec[rng.integers(len(rec))]
        if k % 3 == 0:
            p = np.where(rng.uniform(size=pr.n_p) < 0.5, pr.p_lo, pr.p_hi)
        elif k % 3 == 1:
            p = rng.uniform(pr.p_lo, pr.p_hi)
        else:
            p = np.clip(rec[rng.integers(len(rec))] + rng.normal(0, 3, pr.n_p) * w, pr.p_lo, pr.p_hi)
        moves.append(parameter_jump(pr, p, r))
    out["extreme"] = min(moves)
    return out


def main(recordings, iters: int = ITERS, settings=None) -> int:
    """Print the tables; ``recordings()`` gives a fresh list of recorded runs in order;
    ``settings``: the MPC's (None: the defaults)."""
    sets = frame_sets(recordings, (*FIT, *HELD_OUT), settings)
    held = {label for label, *_ in HELD_OUT}
    print(f"C step (host build, the shipped solver: RHO, {ITERS} iterations), NOT_CONVERGED:")
    print("\n| frame set | in the search's sample | steps | NOT_CONVERGED |\n|---|---|---:|---:|")
    for label, (params, rate) in sets.items():
        print(f"| {label} | {'no' if label in held else 'yes'} | {sum(len(p) for p in params)} | {100 * rate:.1f} % |")
    from catchme.codegen.emit import JUMP_MAX
    mv = parameter_moves(sets, settings)
    print(f"\nMean parameter move in range widths (the cold start's, above {JUMP_MAX}): largest between "
          "consecutive steps " + ", ".join(f"{lb} {mv[lb]:.3f}" for lb in sets)
          + f"; smallest from 300 extreme vectors to a recorded step {mv['extreme']:.3f}")
    print("\nThe solver's float32 model on the same parameter vectors:")
    print("\n| rho | set | NOT_CONVERGED | command error p50 / p95 / max |\n|---|---|---:|---|")
    for name, rho in (("RHO", RHO), ("RHO_ISSUE14", RHO_ISSUE14)):
        for label, (params, _) in sets.items():
            r = model_rates(params, rho, iters, settings=settings)
            print(f"| {name} | {label} | {100 * r['not_converged']:.1f} % | "
                  f"{r['err_p50']:.2g} / {r['err_p95']:.2g} / {r['err_max']:.2g} |", flush=True)
    return 0


def iteration_rates(recordings, iters=(22, 24, 26, 28, 30), settings=None, shift: bool = False) -> dict:
    """The float32 model's NOT_CONVERGED rate with ``RHO`` per frame set at each
    iteration count of ``iters``, on the C step's parameter vectors (as
    :func:`main` gets them): what more iterations would buy, at about 4.1 k
    instructions each on the STM32F405 (docs/codegen.md;
    ``python -m catchme.eval.studies.step_bound --iterations 22 24 ...``);
    ``shift``: with the time-shifted warm start (``model_rates``)."""
    sets = frame_sets(recordings, (*FIT, *HELD_OUT), settings)
    return {it: {label: model_rates(p, RHO, it, settings=settings, shift=shift)["not_converged"]
                 for label, (p, _) in sets.items()}
            for it in iters}
