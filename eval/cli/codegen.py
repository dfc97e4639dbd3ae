"""``catchme codegen``: write the C folder, or benchmark it (``bench``)."""
from __future__ import annotations

import argparse
import sys

from catchme.eval.cli.validators import nonneg_float, out_dir, positive_int


def _run(args: argparse.Namespace) -> int:
    from catchme.codegen.problem import ProblemError
    try:
        return _action(args)
    except ProblemError as e:  # a failing MPC build: one line naming the cause, never the test QP
        print(f"catchme codegen: {e}", file=sys.stderr)
        return 1


def _action(args: argparse.Namespace) -> int:
    if args.action == "bench" and args.step:
        from catchme.codegen import step_bench
        from catchme.eval.data import recordings as R
        path = "codegen-bench-step.json" if args.json == "codegen-bench.json" else args.json
        runs = None if R.data_root() is None else (lambda: (R.load_run(n) for n in R.list_runs()))
        try:
            return step_bench.main(path, args.instances, args.workdir,
                                   step_bench.OPTS if args.opt == "both" else (f"-{args.opt}",), recordings=runs)
        except ValueError as e:  # no toolchain, no recordings: one line
            print(f"catchme codegen: {e}", file=sys.stderr)
            return 2
    if args.action == "bench":
        from catchme.codegen import bench
        return bench.main(args.problem, args.iters, args.instances, args.json, args.workdir,
                          args.recorded, args.tol, bench.OPTS if args.opt == "both" else (f"-{args.opt}",))
    if not args.out:
        print("catchme codegen: --out DIR is required (or use 'catchme codegen bench')", file=sys.stderr)
        return 2
    if args.action == "app":
        return _app(args)
    from catchme.codegen.emit import SolverSpec, generate
    from catchme.codegen.problem import get_problem
    meta = generate(SolverSpec(get_problem(args.problem), iters=args.iters, tol=args.tol), args.out)
    print(f"wrote {args.out}: {meta['problem']} QP, n={meta['n']}, m={meta['m']}, "
          f"{meta['iters']} iterations, rho {meta['rho']}; API in cmqp.h, sources {' '.join(meta['sources'])}")
    return 0


def _app(args: argparse.Namespace) -> int:
    from catchme.codegen import app, uld
    try:
        meta = app.write_app(args.out, args.backend, crazyflie_base=args.crazyflie_base, sensors=args.sensors,
                             uld_source=args.uld_source)
    except (app.ToolchainMissing, uld.UldError, ValueError) as e:  # one line: what to install or choose
        print(f"catchme codegen: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    st = meta["stack"]
    sensors = ("sensor task for the thesis deck (VL53L5CX ULD " f"{meta['uld']['version']} at "
               f"{meta['uld']['rev'][:12]}, {meta['uld']['licence']}; task stack {meta['tof_stack']['words']} words)"
               if meta["uld"] else "no sensor task (catchme_frames.h)")
    print(f"wrote {args.out}: Crazyflie app, {meta['backend']} back-end, {sensors}, sources "
          f"{' '.join(meta['sources'])}; CONFIG_APP_STACKSIZE={st['words']} words ({st['bytes']} B x {st['margin']}); "
          f"build: cd {args.out} && make -j2 (CRAZYFLIE_BASE {args.crazyflie_base}; docs/onboard.md)")
    return 0


def register(subparsers) -> None:
    """Add the ``codegen`` command."""
    p = subparsers.add_parser("codegen", help="float32 embedded C solver for the MPC's QP (STM32F405)",
                              description="Write the self-contained C folder (--out DIR), or "
                              "'bench': build host and ARM, run QEMU, print the table and write JSON; "
                              "'app': an out-of-tree Crazyflie app around the C step (docs/onboard.md).")
    p.add_argument("action", nargs="?", choices=("write", "bench", "app"), default="write",
                   help="write: the solver's C folder; bench: the table; app: a Crazyflie app (docs/onboard.md)")
    p.add_argument("--out", type=out_dir, help="folder for the generated C (made if missing)")
    p.add_argument("--problem", choices=("mpc", "test"), default="mpc",
                   help="the MPC's QP (default; an error if mpc/ fails to build it) or the documented test QP")
    p.add_argument("--iters", type=positive_int, default=22, help="ADMM iteration bound, >= 1 (default 22)")
    p.add_argument("--tol", type=nonneg_float, default=0.0,
                   help="early-termination tolerance, tested every 5 iterations (default 0: off)")
    p.add_argument("--recorded", metavar="NPZ",
                   help="bench: parameter vectors recorded from flights, solved in order "
                   "(an .npz of the MPC's parameter vectors in flight order); default: random instances")
    p.add_argument("--instances", type=positive_int, default=200,
                   help="bench: instances, >= 1 (default 200); with --step: recorded frame sets replayed")
    p.add_argument("--step", action="store_true",
                   help="bench: the whole step (codegen/c/step), both back-ends (thesis heuristic, MPC with "
                   "its solver), replayed on QEMU over recorded frame sequences instead of the QP solver "
                   "(JSON default codegen-bench-step.json)")
    p.add_argument("--json", default="codegen-bench.json", help="bench: JSON output path")
    p.add_argument("--workdir", help="bench: keep the builds here (default: a temporary directory)")
    p.add_argument("--opt", choices=("Os", "O2", "both"), default="both",
                   help="bench: optimisation level of the ARM builds, with the firmware's other flags (default both)")
    p.add_argument("--backend", choices=("thesis", "mpc"), default="thesis",
                   help="app: the step's decision after the as-flown perception, the thesis heuristic or "
                   "the MPC with its generated solver (default thesis)")
    p.add_argument("--sensors", choices=("thesis-deck", "none"), default="thesis-deck",
                   help="app: the sensor task for the thesis's four VL53L5CX on ST's ULD, fetched at its pinned "
                   "revision (default; CATCHME_ULD_SOURCE or --uld-source for a local clone), or none "
                   "(frames from a sensor task of your own)")
    p.add_argument("--uld-source", metavar="GIT",
                   help="app: where to fetch ST's ULD from (a clone of STMicroelectronics/x-cube-tof1; "
                   "default CATCHME_ULD_SOURCE, else GitHub)")
    p.add_argument("--crazyflie-base", default="../crazyflie-firmware",
                   help="app: CRAZYFLIE_BASE written into the Makefile (default ../crazyflie-firmware)")
    p.set_defaults(func=_run)
