"""QP instances of the MPC recorded from simulated flights: the benchmark's and
the embedded solver's tests' inputs (about 1500 frames: approaches, a wall
behind, focus, search)::

    python -m catchme.eval.studies.codegen_flights flights.npz [--search-rho ITERS]
    catchme codegen bench --recorded flights.npz
"""
from __future__ import annotations

import sys

import numpy as np

from catchme.eval.sim import run_episode, scenario
from catchme.eval.sim.scenario import SCENARIO_DIR as SCENARIOS
from catchme.mpc.policy import MpcPolicy

#: (scenario, seed) of the recorded flights.
FLIGHTS = (("avoid-wall", 0), ("avoid-stop", 0), ("avoid-through", 0), ("focus", 0), ("detection", 0),
           ("avoid-wall", 1), ("avoid-stop", 1), ("avoid-through", 1), ("detection", 1))


def _variant(sc) -> str:
    """The scenario's variant when the MPC has it, else ``full``."""
    from catchme.mpc.policy import VARIANTS
    return sc.variant if sc.variant in VARIANTS else "full"


def record(flights=FLIGHTS, solver="osqp", settings=None, edit=None):
    """Fly ``flights`` with the MPC; return (params (k, 89), episode (k,), commands (k, 3)).

    ``edit(scenario) -> scenario``, if given, changes each scenario first
    (a test that must keep flying one flight while the shipped files move on)."""
    out, ep, cmd = [], [], []
    for i, (name, seed) in enumerate(flights):
        sc = scenario.load(str(SCENARIOS / f"{name}.toml"))
        if edit is not None:
            sc = edit(sc)
        pol = MpcPolicy(settings, variant=_variant(sc), solver=solver)
        tr = run_episode(sc, pol, seed, log_frames=False)
        rows = [(d["params"], c) for d, c in zip(tr.diagnostics, tr.commands) if d["params"] is not None]
        out += [r[0] for r in rows]
        cmd += [r[1] for r in rows]
        ep += [i] * len(rows)
    return np.array(out), np.array(ep), np.array(cmd)


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(description="Record MPC instances from simulated flights (for the benchmark).")
    ap.add_argument("out", nargs="?", default="flights.npz")
    ap.add_argument("--search-rho", type=int, metavar="ITERS", help="then search the per-row rho at ITERS")
    a = ap.parse_args(argv)
    params, episode, commands = record()
    np.savez_compressed(a.out, params=params, episode=episode, commands=commands)
    print(f"wrote {a.out}: {len(params)} instances from {len(FLIGHTS)} flights")
    if a.search_rho:
        from catchme.codegen.admm import search_rho
        from catchme.codegen.mpc_source import mpc_problem
        print("RHO =", search_rho(mpc_problem(), params, episode, a.search_rho, log=print))
    return 0


if __name__ == "__main__":
    sys.exit(main())
