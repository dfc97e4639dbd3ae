"""The MPC's QP (``catchme.mpc.qp.build``) as a ``QpProblem``.

``mpc_qp: p -> (P, q, A, l, u)`` has P and A independent of p; the generator
takes them at p = 0 and generates ``p -> (q, l, u)`` as C. The parameter
ranges the C clamps to are set here from the MPC's settings (``PARAM_RANGES``
in ``catchme.mpc.qp`` overrides them if the MPC ever defines it).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from catchme.codegen.qpproblem import QpProblem
from catchme.mpc.packing import VEL_BOUND_CAP
from catchme.policy.avoidance import N_SEGMENTS


# Per-row rho, (base, block multipliers): coordinate search (``admm.search_rho``)
# on the instances recorded from simulated flights, warm-started in flight
# order, at 20 iterations; re-run with
# ``python -m catchme.eval.studies.codegen_flights flights.npz --search-rho``. The base
# was then scaled by 0.7 (0.1 -> 0.07) and alpha raised to 1.7 (admm.Admm)
# at 22 iterations: below OSQP's generated float code's command error at median,
# p95 and max on the recorded and on held-out flights (docs/codegen.md, issue 14).
RHO = (0.05, {"box": 3.223, "slack": 13.43, "budget": 8.5, "obstacle": 7.0, "view": 10.0, "velocity": 7.0})
#: the per-row rho shipped before issue 23 (the comparisons of docs/codegen.md
#: measured before it used it); RHO above is a coordinate search
#: (``catchme.codegen.convergence.search``) for the fewest NOT_CONVERGED steps
#: on recorded frame sets of the first ten runs, checked on the other nineteen
#: (docs/codegen.md, "A bound, not a sample")
RHO_ISSUE14 = (0.07, {"box": 3.16, "slack": 31.6, "budget": 3.16, "obstacle": 1.0, "view": 10.0, "velocity": 7.0})


def shift_maps(settings=None) -> tuple[np.ndarray, np.ndarray]:
    """The MPC's time-shifted warm start as index maps ``(xmap, rowmap)``
    (``admm.Admm.shifted``): command k takes command k + 1 (the last one
    repeated), the slacks keep theirs; a command's box rows follow it, a
    budget step's rows take the next step's when that step has budget rows
    too (else they keep theirs); the obstacle and view rows keep theirs (their
    steps are not consecutive, 5 and 10, 2 to 10 by two). What
    ``convergence.model_rates(shift=True)`` measures: within a few tenths of a
    point of the warm start as it is, either way (docs/codegen.md,
    "NOT_CONVERGED on recorded frames").
    """
    from catchme.mpc import qp
    from catchme.mpc.model import NU
    from catchme.mpc.settings import MpcSettings

    s = settings or MpcSettings()
    lay, nn = qp.layout(s), s.model.horizon
    xmap = np.arange(lay.n)
    for k in range(nn):
        xmap[NU * k: NU * (k + 1)] = np.arange(NU) + NU * min(k + 1, nn - 1)
    rowmap = np.arange(lay.m)
    box = lay.rows["box"]
    rowmap[box] = box.start + xmap[: NU * nn]
    steps, b0 = list(s.model.budget_steps), lay.rows["budget"].start
    for i, k in enumerate(steps):
        if k + 1 in steps:
            j = steps.index(k + 1)
            rowmap[b0 + 8 * i: b0 + 8 * (i + 1)] = np.arange(8) + b0 + 8 * j
    return xmap, rowmap


def _ranges(settings, params: dict) -> dict:
    """name -> (lo, hi, nominal), per entry broadcast."""
    s, cap = settings.model, settings.constraints.range_cap
    return {
        "v": (-2 * s.max_speed, 2 * s.max_speed, 0.0),
        "r": (-2 * s.max_yaw_rate, 2 * s.max_yaw_rate, 0.0),
        "u_prev": (np.array([-s.max_speed, -s.max_speed, -s.max_yaw_rate]),
                   np.array([s.max_speed, s.max_speed, s.max_yaw_rate]), 0.0),
        "poc": (0.0, 1.0, 0.0),
        "free": (0.0, cap, cap),
        "margin": (0.0, cap, settings.constraints.margin),
        "closing": (0.0, 10.0, 0.0),
        "view_on": (0.0, 1.0, 0.0),
        "ref0": (-math.pi, math.pi, 0.0),
        "ref_rate": (-2 * settings.yaw.omega_max, 2 * settings.yaw.omega_max, 0.0),
        "vel_bound": (0.0, VEL_BOUND_CAP, VEL_BOUND_CAP),
        "yaw_lim": (0.0, s.max_yaw_rate, s.max_yaw_rate),
    }


def mpc_problem(settings=None) -> QpProblem:
    """Build the MPC's QP from ``mpc/`` with its default settings."""
    from catchme.mpc import qp
    from catchme.mpc.settings import MpcSettings

    s = settings or MpcSettings()
    f = qp.build(s)
    n_p = f.size1_in(0)
    P, _, A, _, _ = (np.array(v) for v in f(np.zeros(n_p)))
    p = ca.SX.sym("p", n_p)
    _, q, _, lo, up = f(p)
    pack = ca.Function("pack", [p], [q, lo, up], ["p"], ["q", "l", "u"])
    rng_tab = getattr(qp, "PARAM_RANGES", None) or _ranges(s, qp.PARAMS)
    lo_p, hi_p, nom = (np.empty(n_p) for _ in range(3))
    for name, sl in qp.param_slices().items():
        if sl.stop > n_p:  # the layer rows' entries, only with constraints.layer_rows (qp.n_params)
            continue
        a, b, c = rng_tab[name]
        lo_p[sl], hi_p[sl], nom[sl] = a, b, c
    sl = qp.param_slices()
    m, cs = s.model, s.constraints

    def sample(rng: np.random.Generator, k: int) -> np.ndarray:
        """Plausible frames: random states, histograms, free space and targets."""
        out = np.empty((k, n_p))
        out[:, sl["v"]] = rng.uniform(-1.2, 1.2, (k, 2))
        out[:, sl["r"]] = rng.uniform(-2, 2, (k, 1))
        out[:, sl["u_prev"]] = rng.uniform(-1, 1, (k, 3)) * [m.max_speed, m.max_speed, m.max_yaw_rate]
        out[:, sl["poc"]] = rng.uniform(0, 1, (k, N_SEGMENTS)) * (rng.uniform(size=(k, N_SEGMENTS)) < 0.6)
        out[:, sl["free"]] = rng.uniform(0.3, cs.range_cap, (k, 16))
        out[:, sl["margin"]] = np.where(rng.uniform(size=(k, 16)) < 0.2, cs.margin_moving, cs.margin)
        out[:, sl["closing"]] = rng.exponential(0.5, (k, 16)) * (rng.uniform(size=(k, 16)) < 0.2)
        out[:, sl["view_on"]] = (rng.uniform(size=(k, 1)) < 0.6).astype(float)
        out[:, sl["ref0"]] = rng.uniform(-0.4, 0.4, (k, 1))
        out[:, sl["ref_rate"]] = rng.uniform(-3, 3, (k, 1))
        if n_p <= sl["vel_bound"].start:
            return out
        out[:, sl["vel_bound"]] = np.where(rng.uniform(size=(k, N_SEGMENTS)) < 0.2,
                                           rng.uniform(0.0, 1.5, (k, N_SEGMENTS)), VEL_BOUND_CAP)
        out[:, sl["yaw_lim"]] = np.where(rng.uniform(size=(k, 1)) < 0.3, rng.uniform(1.57, m.max_yaw_rate, (k, 1)),
                                         m.max_yaw_rate)
        return out

    return QpProblem("mpc", P, A, pack, lo_p, hi_p, nom, sample, 3, dict(qp.layout(s).rows), RHO)
