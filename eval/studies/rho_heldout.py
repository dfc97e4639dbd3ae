"""Command error of the embedded ADMM at fixed iterations on held-out flights.

The per-row rho (``catchme.codegen.mpc_source.RHO``) is searched on the flights of
:mod:`catchme.eval.studies.codegen_flights`; this flies six others (seeds the search
never saw), solves their QPs in flight order with warm starts at ``--iters``,
and prints median / p95 / p99 / max of the command error against OSQP
converged to 1e-9, for the current rho and any ``--rho`` given as JSON.
``--searched`` flies the search's own flights instead (in-sample)::

    python -m catchme.eval.studies.rho_heldout
    python -m catchme.eval.studies.rho_heldout --searched --iters 40
    python -m catchme.eval.studies.rho_heldout --rho '[0.1, {"box": 10, "slack": 0.316, "budget": 3.16, "obstacle": 0.316, "view": 0.01}]'
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np


HELD_OUT = (("avoid-wall", 5), ("avoid-stop", 5), ("avoid-through", 5), ("focus", 2), ("detection", 3),
            ("open-space", 3))


def main(argv=None) -> int:
    from catchme.codegen.admm import Admm, osqp_reference, sequence_errors
    from catchme.codegen.mpc_source import RHO, mpc_problem
    from catchme.eval.studies.codegen_flights import FLIGHTS, record

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rho", action="append", default=[], help="[base, {block: multiplier}] as JSON (repeatable)")
    ap.add_argument("--iters", type=int, default=20)
    ap.add_argument("--searched", action="store_true", help="the rho search's flights, not the held-out ones")
    args = ap.parse_args(argv)
    flights = FLIGHTS if args.searched else HELD_OUT
    params, episode, _ = record(flights)
    prob = mpc_problem()
    solve = osqp_reference(prob.P, prob.A)
    q, l, u = prob.vectors(params)
    ref = np.array([solve(q[i], l[i], u[i])[0] for i in range(len(params))])
    print(f"{len(params)} {'searched' if args.searched else 'held-out'} frames from {len(flights)} flights, "
          f"{args.iters} iterations")
    for label, (base, mult) in [("current", RHO)] + [(r, json.loads(r)) for r in args.rho]:
        adm = Admm.setup(prob.P, prob.A, prob.rho_rows(base, mult), args.iters)
        e = sequence_errors(adm, q, l, u, episode, ref, prob.n_out)
        print(f"{label}: median {np.median(e):.2g}, p95 {np.percentile(e, 95):.2g}, "
              f"p99 {np.percentile(e, 99):.2g}, max {e.max():.2g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
