"""Python solve time of the MPC per step with OSQP (warm-started), on the QP
instances of closed-loop synthetic scenes, plus their KKT residuals.

Run: ``python scripts/bench_mpc.py [--repeats 3] [--sim] [--json out.json]``.

Instances: the parameter vectors MpcPolicy packed at every frame of the
approach scene (1.5, 2.5, 3.5 m/s, full and avoid) and the focus scene
(radius 0.75 and 1 m). Each is re-solved in sequence with one warm-started
OSQP instance; times are of ``OsqpSolver.solve`` (CasADi evaluation of q, l, u
plus OSQP update and solve) and of OSQP's own solve alone.

``--sim`` adds the instances of simulator episodes (dev seed 10000, cells as
the harness builds them): avoid-through at 2.5 m/s and the cage (avoid), focus
at 1 m (focus), the first 30 s of the open space (full).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_mpc_scenes import approach_scene, focus_scene  # noqa: E402

from mpc import MpcPolicy, MpcSettings, OsqpSolver, kkt_residuals, layout, qp_vectors  # noqa: E402


class _Recorder(MpcPolicy):
    """MpcPolicy that keeps every parameter vector it packs."""

    def __init__(self, *a, **k):
        self.recorded = []
        super().__init__(*a, **k)

    def step(self, frames, yaw, t):
        cmd = super().step(frames, yaw, t)
        self.recorded.append(self.params.copy())
        return cmd


def instances() -> list[np.ndarray]:
    out = []
    for speed in (1.5, 2.5, 3.5):
        for variant in ("full", "avoid"):
            pol = _Recorder(variant=variant)
            approach_scene(pol, speed=speed)
            out += pol.recorded
    for radius in (0.75, 1.0):
        pol = _Recorder()
        focus_scene(pol, radius)
        out += pol.recorded
    return out


def sim_instances() -> list[np.ndarray]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from dataclasses import replace

    from eval.harness import simhook
    from eval.harness.protocols import PROTOCOLS, Cell
    from eval.sim import run_episode

    out = []
    for pid, cid, dur in (("avoid-through", "v2.50", None), ("cage", "default", None),
                          ("focus", "r1.0", None), ("open-space", "default", 30.0)):
        proto = PROTOCOLS[pid]
        cell = Cell(pid, cid, "mpc", dict(proto.cells[cid]))
        sc = simhook.scenario_for(cell)
        if dur is not None:
            sc = replace(sc, duration=dur)
        pol = _Recorder(variant=simhook.policy_for(cell).variant)
        run_episode(sc, pol, 10000, log_frames=False)
        out += pol.recorded
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--sim", action="store_true", help="add simulator-episode instances")
    args = ap.parse_args(argv)
    s = MpcSettings()
    ps = instances() + (sim_instances() if args.sim else [])
    total, iters, prim, dual = [], [], [], []
    for rep in range(args.repeats):
        sol = OsqpSolver(s)
        for p in ps:
            t0 = time.perf_counter()
            r = sol.solve(p)
            total.append(time.perf_counter() - t0)
            iters.append(r.iterations)
            if rep == 0:
                q, lo, up = qp_vectors(s, p)
                pr, du, _ = kkt_residuals(sol.P, q, sol.A, lo, up, r.z, r.y)
                prim.append(pr)
                dual.append(du / max(1.0, np.abs(q).max()))
    # OSQP's own solve time (its info.solve_time) on a separate pass.
    sol = OsqpSolver(s)
    own = []
    for p in ps:
        q, lo, up = qp_vectors(s, p)
        sol.prob.update(q=q, l=lo, u=up)
        own.append(sol.prob.solve(raise_error=False).info.solve_time)
    lay = layout(s)
    ms = lambda a, f: float(np.percentile(np.asarray(a) * 1e3, f))  # noqa: E731
    rep = {
        "instances": len(ps), "repeats": args.repeats, "n": lay.n, "m": lay.m,
        "step_ms_median": ms(total, 50), "step_ms_p99": ms(total, 99), "step_ms_max": ms(total, 100),
        "osqp_ms_median": ms(own, 50), "osqp_ms_p99": ms(own, 99),
        "iterations_median": float(np.median(iters)), "iterations_p99": float(np.percentile(iters, 99)),
        "iterations_max": int(np.max(iters)),
        "primal_residual_max": float(np.max(prim)), "dual_residual_rel_max": float(np.max(dual)),
        "python": platform.python_version(), "machine": platform.machine(),
    }
    for k, v in rep.items():
        print(f"{k:24s} {v:.4g}" if isinstance(v, float) else f"{k:24s} {v}")
    if args.json:
        args.json.write_text(json.dumps(rep, indent=2))
    return rep


if __name__ == "__main__":
    main()
