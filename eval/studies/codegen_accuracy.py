"""Command error of the embedded ADMM over iterations x rho scale x alpha (issue 14 item 4).

Solves recorded frames in order with warm starts chained across flights (as
``catchme codegen bench --recorded``), in float32 (``admm.sequence_errors``,
the C's algorithm without its safety restarts), against OSQP converged to
1e-9, and prints median / p95 / p99 / max per setting. The rho is the MPC's
per-row rho (``catchme.codegen.mpc_source.RHO``) times each scale. ``--record``
writes the frames as an ``.npz`` the bench takes::

    python -m catchme.eval.studies.codegen_accuracy --record heldout.npz --held-out
    python -m catchme.eval.studies.codegen_accuracy --npz flights.npz --first 800
    python -m catchme.eval.studies.codegen_accuracy --npz heldout.npz --first 800 --iters 20 22 --scale 0.6 0.7 1.0 --alpha 1.6 1.7
"""
from __future__ import annotations

import argparse
import sys

import numpy as np



def main(argv=None) -> int:
    from catchme.codegen.admm import Admm, osqp_reference, sequence_errors
    from catchme.codegen.mpc_source import RHO, mpc_problem

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--npz", help="recorded frames (params) to evaluate")
    ap.add_argument("--record", metavar="NPZ", help="fly and write the frames here, then evaluate them")
    ap.add_argument("--held-out", action="store_true", help="--record: the held-out flights of catchme.eval.studies.rho_heldout")
    ap.add_argument("--first", type=int, default=0, help="only the first N frames (0: all)")
    ap.add_argument("--iters", type=int, nargs="+", default=[20, 22])
    ap.add_argument("--scale", type=float, nargs="+", default=[1 / 0.7, 0.6 / 0.7, 1.0])
    ap.add_argument("--alpha", type=float, nargs="+", default=[1.6, 1.7])
    args = ap.parse_args(argv)
    if args.record:
        from catchme.eval.studies.rho_heldout import HELD_OUT
        from catchme.eval.studies.codegen_flights import FLIGHTS, record
        params, episode, commands = record(HELD_OUT if args.held_out else FLIGHTS)
        np.savez(args.record, params=params, episode=episode, commands=commands)
        print(f"wrote {args.record}: {len(params)} frames")
    elif not args.npz:
        ap.error("give --npz FILE or --record FILE")
    with np.load(args.record or args.npz) as f:
        params = np.asarray(f["params"], dtype=float)
    params = params[:args.first] if args.first else params
    pr = mpc_problem()
    q, l, u = pr.vectors(params)
    solve = osqp_reference(pr.P, pr.A)
    ref = np.array([solve(q[i], l[i], u[i])[0] for i in range(len(params))])
    chained = np.zeros(len(params), dtype=int)
    print(f"{len(params)} frames; rho = {RHO[0]:g} x scale per row block; chained warm starts")
    for it in args.iters:
        for s in args.scale:
            for al in args.alpha:
                adm = Admm.setup(pr.P, pr.A, pr.rho_rows(*RHO) * s, it, alpha=al)
                e = sequence_errors(adm, q, l, u, chained, ref, pr.n_out)
                print(f"iters {it} rho x {s * RHO[0] / 0.1:.3g} (of 0.1) alpha {al:g}: median {np.median(e):.2e}, "
                      f"p95 {np.percentile(e, 95):.2e}, p99 {np.percentile(e, 99):.2e}, max {e.max():.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
