"""``catchme codegen``: write the C folder, or benchmark it (``bench``)."""
from __future__ import annotations

import argparse
import sys

from catchme.eval.cli.validators import at_most, nonneg_float, out_dir, out_file, positive_int


def _run(args: argparse.Namespace) -> int:
    from catchme.codegen.problem import ProblemError
    try:
        return _action(args)
    except ProblemError as e:  # a failing MPC build: one line naming the cause, never the test QP
        print(f"catchme codegen: {e}", file=sys.stderr)
        return 1


def _action(args: argparse.Namespace) -> int:
    if args.action == "bench" and args.convergence:
        from catchme.codegen import budget, convergence
        from catchme.eval.data import recordings as R
        mpc = None
        if args.settings:  # the MPC's settings of a TOML file (budget.load_settings)
            try:
                mpc = budget.load_settings(args.settings)
            except budget.SettingsError as e:
                return _fail(str(e).splitlines()[0])
        if R.data_root() is None:
            return _fail("the recordings are needed: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights")
        return convergence.main(lambda: [R.load_run(n) for n in R.list_runs()], settings=mpc)
    if args.settings:
        return _with_settings(args)
    if args.backend is None:
        args.backend = "thesis"
    if args.action == "bench":  # the JSON path, checked before minutes of builds and QEMU runs
        from catchme.eval.errors import UserError

        path = "codegen-bench-step.json" if args.step and args.json == "codegen-bench.json" else args.json
        try:
            out_file(path)
        except argparse.ArgumentTypeError as e:
            raise UserError(f"--json {e}") from None
    if args.action == "bench" and args.step:
        from catchme.codegen import step_bench
        from catchme.eval.data import recordings as R
        path = "codegen-bench-step.json" if args.json == "codegen-bench.json" else args.json
        runs = None if R.data_root() is None else (lambda: (R.load_run(n) for n in R.list_runs()))
        try:
            return step_bench.main(path, args.instances, args.workdir,
                                   step_bench.OPTS if args.opt == "both" else (f"-{args.opt}",), recordings=runs,
                                   seed=args.seed)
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


def _fail(msg: str, code: int = 2) -> int:
    print(f"catchme codegen: {msg}", file=sys.stderr)
    return code


def _with_settings(args: argparse.Namespace) -> int:
    """``--settings FILE``: the solver (``write``: OUT/solver) and the app
    (``write``: OUT/app; ``app``: OUT) for those MPC settings, then the budget check."""
    from pathlib import Path

    from catchme.codegen import budget, build
    from catchme.eval.data import recordings as R
    if args.action == "bench":
        return _fail("--settings goes with 'write', 'app' or 'bench --convergence' (it runs the budget check itself)")
    if args.backend == "thesis":
        return _fail("--settings are the MPC's: use --backend mpc (or leave --backend out)")
    if not args.out:
        return _fail("--out DIR is required with --settings")
    try:
        mpc = budget.load_settings(args.settings)
    except budget.SettingsError as e:
        return _fail(str(e).splitlines()[0])
    if not build.have_arm():
        return _fail(f"{build.ARM_CC} and {build.QEMU} are needed for the budget check; install them "
                     "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")
    if R.data_root() is None:
        return _fail("the budget check replays the real recordings: set CATCHME_DATA or provide "
                     "../shared/data/matrix-tof-flights")
    out = Path(args.out)
    args.backend = "mpc"
    if args.action == "write":
        from catchme.codegen.emit import SolverSpec, generate
        from catchme.codegen.mpc_source import mpc_problem
        try:
            problem = mpc_problem(mpc)
        except Exception as e:  # noqa: BLE001 - the settings' QP does not build: one line naming why
            return _fail(f"the MPC's QP for {args.settings} does not build: {type(e).__name__}: "
                         f"{str(e).splitlines()[0] if str(e) else ''}", 1)
        meta = generate(SolverSpec(problem, iters=args.iters, tol=args.tol), out / "solver")
        print(f"wrote {out / 'solver'}: {meta['problem']} QP for {args.settings}, n={meta['n']}, m={meta['m']}, "
              f"{meta['iters']} iterations")
        args.out = str(out / "app")
    rc = _app(args, mpc)
    if rc:
        return rc
    runs = lambda: (R.load_run(n) for n in R.list_runs())  # noqa: E731
    res = budget.check(mpc, args.instances, runs(), args.workdir)
    print(budget.report(res))
    if not res["fits"]:
        over = [f"{k} {v:.0f} > {lim}" for k, (v, lim, ok) in res["items"].items() if not ok]
        return _fail("these settings do not fit the budget: " + ", ".join(over or ["software double linked"]), 1)
    return 0


def _app(args: argparse.Namespace, mpc=None) -> int:
    from catchme.codegen import app, uld
    try:
        meta = app.write_app(args.out, args.backend, crazyflie_base=args.crazyflie_base, sensors=args.sensors,
                             uld_source=args.uld_source, mpc=mpc)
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
    p.add_argument("--iters", type=at_most(positive_int, 100000, "ADMM iterations per solve"), default=30,
                   help="ADMM iteration bound, >= 1 (default 30, the shipped solver's: emit.SolverSpec.iters)")
    p.add_argument("--tol", type=nonneg_float, default=0.0,
                   help="early-termination tolerance, tested every 5 iterations (default 0: off)")
    p.add_argument("--recorded", metavar="NPZ",
                   help="bench: parameter vectors recorded from flights, solved in order "
                   "(an .npz of the MPC's parameter vectors in flight order); default: random instances")
    p.add_argument("--instances", type=at_most(positive_int, 1_000_000, "instances solved on QEMU"), default=200,
                   help="bench: instances, >= 1 (default 200); with --step: recorded frame sets replayed")
    p.add_argument("--step", action="store_true",
                   help="bench: the whole step (codegen/c/step), both back-ends (thesis heuristic, MPC with "
                   "its solver), replayed on QEMU over recorded frame sequences instead of the QP solver "
                   "(JSON default codegen-bench-step.json)")
    p.add_argument("--seed", type=int, default=3,
                   help="bench --step: which recorded stretches are replayed (default 3, the documented set)")
    p.add_argument("--convergence", action="store_true",
                   help="bench: how often the MPC step's solver ends NOT_CONVERGED on recorded frames (host build), "
                   "and the float32 model with the shipped and a candidate per-row rho (docs/onboard.md); "
                   "with --settings FILE for those MPC settings")
    p.add_argument("--json", default="codegen-bench.json", help="bench: JSON output path")
    p.add_argument("--workdir", help="bench: keep the builds here (default: a temporary directory)")
    p.add_argument("--opt", choices=("Os", "O2", "both"), default="both",
                   help="bench: optimisation level of the ARM builds, with the firmware's other flags (default both)")
    p.add_argument("--backend", choices=("thesis", "mpc"), default=None,
                   help="app: the step's decision after the as-flown perception, the thesis heuristic or "
                   "the MPC with its generated solver (default thesis; mpc with --settings)")
    p.add_argument("--settings", metavar="FILE",
                   help="a TOML file of the MPC's settings (MpcSettings' parts as tables: [model], [cost], ...): "
                   "write the solver (write: OUT/solver) and the app (write: OUT/app; app: OUT) for them and "
                   "check them on QEMU against the MPC step's budget (flash, RAM, stack, worst instructions); "
                   "exit 1 when they do not fit")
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
