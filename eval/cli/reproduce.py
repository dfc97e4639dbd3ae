"""``catchme reproduce``: re-run the thesis's tests as a statistical statement.

Runs the protocol cells (``catchme.eval.harness``) over many seeds, stores one row per
run under ``OUT/results`` (resumable: a row is reused only while everything it
depends on is unchanged), and writes ``OUT/report.md``, ``OUT/summary.json``
and ``OUT/figures``. With two or more ``--policy`` values every protocol is
also compared pairwise on the same seeds. ``--scenario FILE`` runs the same
sweep, seeds, statistics and report in any scenario file.

Exit code: 0 when every run gave a result; 1 when a run errored or a cell has
no valid run (the report says "not measured"); 2 for a mistake in the command.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import threading
import time
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import at_most, nonneg_int, out_dir, positive_int, workers

#: Runs per cell in ``--quick`` mode (crash-speed protocols: per speed step).
QUICK_RUNS, QUICK_SPEED_RUNS = 20, 5
THESIS = "thesis"
#: Labels that stand for the thesis's own policy of each protocol: the
#: heuristic variant it ran, in the reading its flight logs support
#: (``thesis``: the protocol's ``reading``, as flown but for focus) or as the
#: prose reads (``thesis-written``).
THESIS_LABELS = {THESIS: "", "thesis-written": "-written"}
#: The thesis's eight protocols, for --help without loading the registry.
SHIPPED = ("detection", "focus", "avoid-stop", "avoid-through", "avoid-wall", "open-space", "maze", "cage")
MASTER_SEED = 20230601
#: Most runs per cell ``--runs`` accepts; the whole sweep is bounded by
#: ``catchme.eval.harness.runner.MAX_SWEEP_RUNS``.
MAX_RUNS = 100_000
#: Distinct error messages printed per protocol and policy (the report has all).
ERROR_LINES = 3
#: ``--step``: what flies the ``thesis`` label (python, or its C twin:
#: ``catchme.eval.harness.reference.C_TWIN``).
STEPS = ("python", "c", "auto")


def register(subparsers) -> None:
    p = subparsers.add_parser("reproduce", help="re-run the thesis's eight tests (or any scenario) and report",
                              description=plain(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--protocol", action="append", metavar="ID",
                   help=f"protocol(s) to run, repeatable or comma-separated (default: those with a thesis reference, "
                        f"{', '.join(SHIPPED)}, and plug-ins that have one); 'all' adds those beyond the thesis "
                        "(chase-open-space, chase-maze, chase-cage: the pursuer's speed swept; plug-ins)")
    p.add_argument("--scenario", action="append", metavar="FILE",
                   help="also (or, without --protocol, only) run this scenario file as a protocol of its own: "
                        "one cell, flight time over its duration, no thesis reference; repeatable")
    p.add_argument("--policy", action="append", metavar="NAME",
                   help="policy to run: 'thesis' (the heuristic variant the thesis used per protocol, in the reading "
                        "its logs support: the C app as flown, the Python controller for focus; default), "
                        "'thesis-written' (the same as the thesis's prose reads), a registered "
                        "name (search, focus, avoid, full and their -written and -python forms, mpc, mpc-full, mpc-avoid, "
                        "mpc-focus, mpc-c, plug-ins), or LABEL=module:Class for your own class; repeat to compare "
                        "policies on the same seeds")
    p.add_argument("--runs", type=at_most(positive_int, MAX_RUNS, "a full reproduction runs 100 per cell"),
                   metavar="N", help=f"runs per cell, at most {MAX_RUNS} (default: 100, 20 per speed step)")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_RUNS} runs per cell, {QUICK_SPEED_RUNS} per speed step")
    p.add_argument("--step", choices=STEPS, default=None,
                   help="what flies the 'thesis' label: python (the reference), c (its generated C step, "
                        "codegen/c/step; rows named thesis-c), auto (C where the host compiler builds it, else "
                        "Python); default auto with --quick, else python")
    p.add_argument("--out", type=out_dir, default=Path("out/reproduce"), metavar="DIR",
                   help="output directory (default %(default)s)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address (default: local process pool)")
    p.add_argument("--workers", type=workers, metavar="N", help="local worker processes (default: all cores)")
    p.add_argument("--episode", default="sim", metavar="FN",
                   help="episode function: 'sim' (the simulator, default), 'toy' or module:function")
    p.add_argument("--master-seed", type=nonneg_int, default=MASTER_SEED, metavar="S",
                   help="root of every run's seed (default %(default)s)")
    p.add_argument("--extended", action="store_true",
                   help="add the harder cells (approach speeds to 4 m/s, the cage at 3 m/s, slower open-space chasers)")
    p.add_argument("--keep-errors", action="store_true",
                   help="reuse stored error rows instead of running them again")
    p.set_defaults(func=run)


def parse_policies(values) -> list[tuple[str, str]]:
    """``--policy`` values as (label, module:Class or "") pairs, each checked now."""
    from catchme.eval.errors import UserError
    from catchme.eval.harness.policies import POLICIES
    from catchme.eval.registry import import_ref

    out = []
    for v in values or [THESIS]:
        label, sep, ref = v.partition("=")
        label, ref = label.strip(), ref.strip()
        if not sep and ":" in label:  # module:Class without a label: the class's name
            label, ref = label.rsplit(":", 1)[1].split(".")[-1], label
        if not label or (sep and not ref):
            raise UserError(f"--policy {v!r}: expected NAME or LABEL=module:Class")
        if ref:
            if ":" in label or label in THESIS_LABELS or label in POLICIES:
                raise UserError(f"--policy {v!r}: label {label!r} is taken; pick another LABEL for module:Class")
            cls = import_ref(ref)
            if not callable(cls):
                raise UserError(f"--policy {v!r}: {ref} is not a class")
        elif label not in THESIS_LABELS:
            POLICIES.get(label)  # unknown names: one line listing the known ones
        if label in [x[0] for x in out]:
            raise UserError(f"--policy {label!r} given twice")
        out.append((label, ref))
    return out


def protocols_for(args) -> list:
    """The Protocol objects to run: --protocol ids, then --scenario files."""
    from catchme.eval.errors import UserError
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.protocols import scenario_protocol, thesis_protocols
    from catchme.eval.sim.scenario import ScenarioError

    ids = [x.strip() for v in (args.protocol or []) for x in v.split(",") if x.strip()]
    if not ids and not args.scenario:
        ids = thesis_protocols()
    if "all" in ids:  # every registered protocol, the thesis's and those beyond it
        ids = [p for i in ids for p in (list(PROTOCOLS) if i == "all" else [i])]
    unknown = [p for p in ids if p not in PROTOCOLS]
    if unknown:
        raise UserError(f"unknown protocol(s) {', '.join(unknown)}; known: {', '.join(PROTOCOLS)} "
                        "(or --scenario FILE)")
    out = [PROTOCOLS[p] for p in dict.fromkeys(ids)]
    for f in args.scenario or []:
        try:
            out.append(scenario_protocol(f))
        except (ScenarioError, ValueError) as e:
            raise UserError(str(e)) from None
    names = [p.id for p in out]
    if len(set(names)) != len(names):
        raise UserError(f"two protocols share the id {next(n for n in names if names.count(n) > 1)!r}")
    return out


def _runs(args, protocols):
    if args.runs is not None:
        return args.runs
    if args.quick:
        return {p.id: QUICK_SPEED_RUNS if p.metric.value == "crash_speed" else QUICK_RUNS for p in protocols}
    return None


def policy_name(label: str, protocol) -> str:
    """The registered name a label stands for in ``protocol`` (``thesis`` -> its variant)."""
    if label in THESIS_LABELS:
        from catchme.eval.harness.protocols import READING_SUFFIX
        suffix = THESIS_LABELS[label] or READING_SUFFIX[getattr(protocol, "reading", "as_flown")]
        return (protocol.policies[0] if protocol.policies else "full") + suffix
    return label


def plan_cells(protocols, policies, extended: bool) -> list:
    """Every cell: each protocol with each policy label (``thesis``: its own variant)."""
    return [c for label, ref in policies for p in protocols
            for c in p.make_cells(policy_name(label, p), extended, policy_ref=ref)]


def check_plugins(cells) -> None:
    """Build each user's policy (``LABEL=module:Class``, or a registered name
    that is not shipped) once and step it through synthetic frames
    (:func:`catchme.eval.harness.policy_check.preflight`), before any run:
    a broken plug-in is one line and exit 2, not a sweep of error rows."""
    from catchme.eval.errors import UserError
    from catchme.eval.harness.policies import SHIPPED
    from catchme.eval.harness.policy_check import PolicyError, preflight

    seen = set()
    for cell in cells:
        if (cell.policy, cell.policy_ref) in seen or (not cell.policy_ref and cell.policy in SHIPPED):
            continue
        seen.add((cell.policy, cell.policy_ref))
        try:
            preflight(cell, cell.policy)
        except PolicyError as e:
            raise UserError(str(e)) from None


def c_step_builds() -> str | None:
    """None when the C step builds on this host (one build, the as-flown full
    variant: the host compiler works), else the reason in one line."""
    try:
        from catchme.codegen.step import build_host
        from catchme.policy import HeuristicSettings

        build_host(HeuristicSettings.as_flown(), "full")
    except Exception as e:  # no compiler, a failing one: the reason, once
        return f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else 'no detail'}"
    return None


def with_step(policies, step: str) -> tuple[list, str]:
    """``policies`` with the ``thesis`` label flown by its C twin
    (``reference.C_TWIN``) for ``step`` ``c``, or for ``auto`` where it
    builds, and a line saying which one flies ("" when nothing changed)."""
    from catchme.eval.errors import UserError
    from catchme.eval.harness.reference import C_TWIN

    if step == "python" or not any(label == THESIS for label, _ in policies):
        return policies, ""
    if any(label == C_TWIN for label, _ in policies):  # both asked for: the pair C against Python
        if step == "c":
            raise UserError(f"--step c with --policy {C_TWIN}: the thesis label would fly it twice; "
                            "drop one, or use --step python to pair them")
        return policies, ""
    why = c_step_builds()
    if why is not None:
        if step == "c":
            raise UserError(f"--step c: the C step does not build here ({why}); use --step python")
        return policies, f"the thesis label flies the Python policy: the C step does not build here ({why})"
    return ([(C_TWIN if label == THESIS else label, ref) for label, ref in policies],
            f"the thesis label flies its step in C ({C_TWIN} rows, codegen/c/step; --step python for the "
            "Python reference)")


def run(args) -> int:
    from catchme.eval.errors import EXIT_FAILED, Interrupted, UserError
    from catchme.eval.harness import SweepSettings, run_sweep
    from catchme.eval.harness.episode import resolve
    from catchme.eval.harness.store import DirectoryBusy, ManifestMismatch
    from catchme.eval.registry import RegistryError

    policies, note = parse_policies(args.policy), ""
    if args.episode == "sim":  # the other episode functions do not fly the policies' steps
        policies, note = with_step(policies, args.step or ("auto" if args.quick else "python"))
    elif args.step == "c":
        raise UserError(f"--step c: only the simulator (--episode sim) flies the C step, not {args.episode!r}")
    protocols = protocols_for(args)
    cells = plan_cells(protocols, policies, args.extended)
    try:
        resolve(args.episode)
    except (ImportError, AttributeError, ValueError) as e:
        raise UserError(f"--episode {args.episode!r}: {e}; use 'sim', 'toy' or module:function") from None
    if args.episode == "sim":
        from catchme.eval.harness.simhook import wired

        for cell in cells:  # every cell, before the first run
            ok, why = wired(cell)
            if not ok:
                raise UserError(f"{cell.protocol}/{cell.cell} with policy {cell.policy!r}: {why}")
        check_plugins(cells)
    if args.scheduler and args.workers:
        raise UserError("--workers is for the local pool; with --scheduler the cluster decides")
    from catchme.eval.harness.runner import SweepTooLarge, sweep_size

    try:
        sweep_size(cells, SweepSettings(runs=_runs(args, protocols)))
    except SweepTooLarge as e:
        raise UserError(str(e)) from None
    from catchme.eval.harness import make_executor

    try:
        executor = make_executor(args.scheduler) if args.scheduler else \
            make_executor("local", args.workers, preload=worker_modules(cells, resolve(args.episode)))
    except (OSError, TimeoutError) as e:
        raise UserError(str(e)) from None
    out = Path(args.out)
    sweep = SweepSettings(master_seed=args.master_seed, runs=_runs(args, protocols), progress=not args.json,
                          retry_errors=not args.keep_errors)
    if note and not args.json:
        print(note, flush=True)
    t0 = time.perf_counter()
    try:  # the report's imports (statistics, plots) while the workers fly: the driver only waits then
        res = run_sweep(cells, args.episode, out / "results", sweep, executor=executor,
                        command=getattr(args, "_argv", None) or sys.argv,
                        on_submitted=lambda: threading.Thread(target=_import_all, args=(REPORT_MODULES,), daemon=True,
                                                              name="catchme-report-imports").start())
    except (DirectoryBusy, ManifestMismatch, RegistryError) as e:
        raise UserError(str(e)) from None
    except PermissionError as e:
        raise UserError(f"cannot write {e.filename or out}: permission denied; give another --out") from None
    except KeyboardInterrupt:
        raise Interrupted(f"finished runs are saved in {out / 'results'}; run the same command again to resume")
    finally:
        executor.close()
    wall = time.perf_counter() - t0
    record_plan(out / "results" / "manifest.json", protocols, policies, quick=args.quick and args.runs is None)
    summaries, comparisons, path = render(res.table, out, protocols, policies,
                                          manifest_path=out / "results" / "manifest.json")
    if args.json:
        import json

        from catchme.eval.harness.analysis import jsonable

        print(json.dumps(jsonable({"report": str(path), "runs": res.table.num_rows, "computed": res.computed,
                                   "reused": res.reused, "stale": res.stale, "retried": res.retried,
                                   "wall_time": wall, "protocols": summaries, "comparisons": comparisons}),
                         indent=1, allow_nan=False))
    else:
        extra = "".join(f", {n} {w}" for n, w in ((res.stale, "stale redone (old rows moved to results/superseded/)"),
                                                  (res.retried, "errors retried")) if n)
        print(f"{res.table.num_rows} runs ({res.computed} new, {res.reused} reused{extra}) in {wall:.1f} s; "
              f"report: {path}")
    return verdict_exit(summaries, EXIT_FAILED, quiet=args.json, quick=args.quick and args.runs is None)


#: What :func:`render` imports.
REPORT_MODULES = ("catchme.eval.harness.analysis", "catchme.eval.harness.report",
                  "statsmodels.discrete.discrete_model", "matplotlib.pyplot")


def _import_all(names) -> None:
    for name in names:
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - render imports it again and says why
            pass


def worker_modules(cells, episode) -> tuple:
    """The modules a sweep's workers import: the episode function's and each
    cell's policy modules (a sim sweep's)."""
    names = [getattr(episode, "__module__", None)]
    try:
        from catchme.eval.harness import policies

        for cell in cells:
            names += list(policies.entry_for(cell).modules)
    except (LookupError, ValueError, AttributeError):  # a policy the registry lacks: its episode says so
        pass
    return tuple(dict.fromkeys(n for n in names if n))


def render(table, out: Path, protocols, policies, manifest_path: Path):
    """Summaries, paired comparisons and the report of ``table`` into ``out``
    (shared with ``catchme report``)."""
    import json

    from catchme.eval.harness.analysis import compare_policies, summarise
    from catchme.eval.harness.reference import annotate
    from catchme.eval.harness.report import run_times, write_report
    from catchme.eval.harness.store import check_trees

    trees = check_trees(table)
    by_id = {p.id: p for p in protocols}
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    summaries = annotate(summarise(table, protocols=by_id), episode=manifest.get("episode", ""))
    typed = {(p.id, policy_name(label, p)): label for label, _ in reversed(policies) for p in protocols}
    for s in summaries:  # the label the user typed (--policy thesis -> rows named by the variant)
        s["label"] = typed.get((s["protocol"], s["policy"]), s["policy"])
    comparisons = []
    for p in protocols:
        names = [policy_name(label, p) for label, _ in policies]
        for other in dict.fromkeys(names[1:]):
            if other != names[0]:
                c = compare_policies(table, p.id, names[0], other)
                comparisons.append({**c, "label_a": typed.get((p.id, c["a"]), c["a"]),
                                    "label_b": typed.get((p.id, c["b"]), c["b"])})
    return summaries, comparisons, write_report(summaries, out, comparisons, manifest or None, trees=trees,
                                                times=run_times(table))


def record_plan(manifest_path: Path, protocols, policies, quick: bool = False) -> None:
    """Note the policy labels (in command order), the protocols and whether
    the sweep was ``--quick`` (with its runs per cell) in the manifest, so
    ``catchme report`` re-renders the same comparisons and warnings."""
    import json

    from catchme.eval.harness.store import atomic_write_bytes

    m = json.loads(manifest_path.read_text())
    m["quick"] = bool(quick)
    m["runs_per_cell"] = {"cell": QUICK_RUNS, "speed_step": QUICK_SPEED_RUNS} if quick else None
    m["policies"] = [[label, ref] for label, ref in policies]
    m["protocols"] = [{"id": p.id, "scenario": p.scenario or p.id, "registered": not p.scenario.endswith(".toml")}
                      for p in protocols]
    atomic_write_bytes(manifest_path, json.dumps(m, indent=1, sort_keys=True, default=str).encode())


def verdict_exit(summaries, failed_code: int, quiet: bool = False, quick: bool = False) -> int:
    """0, or ``failed_code`` with one line on stderr per protocol that errored
    or was not measured (and its first error messages, grouped); the
    inconsistent ones are listed on stdout (unless ``quiet``), with how many
    verdicts are the committed full reproduction's and, after a ``quick``
    sweep, that its power is low."""
    bad = [f"{s['protocol']} ({s['policy']})" for s in summaries if s["verdict"] == "inconsistent"]
    if not quiet:
        print("inconsistent with the thesis: " + (", ".join(bad) if bad else "none"))
        ref = [s for s in summaries if s.get("full_reproduction")]
        if ref:
            same = [s for s in ref if s["full_reproduction"]["matches"]]
            differ = [f"{s['protocol']} ({s['policy']}) {s['verdict']} here, {s['full_reproduction']['verdict']} there"
                      for s in ref if not s["full_reproduction"]["matches"]]
            twin = " (the C step's rows against the Python rows')" if any(
                s["full_reproduction"].get("python_twin") for s in ref) else ""
            print(f"verdicts as in the committed full reproduction (docs/reproduction/report.md){twin}: "
                  f"{len(same)} of {len(ref)}" + (f"; differ: {'; '.join(differ)}" if differ else ""))
        if quick:
            print(f"quick mode: {QUICK_RUNS} runs per cell ({QUICK_SPEED_RUNS} per speed step), little power; "
                  "the report lists the cell sizes")
    code = 0
    for s in summaries:
        if s["errors"] or s["verdict"] == "not measured":
            print(f"catchme: {s['protocol']} ({s['policy']}): {s['errors']} of {s['runs']} runs errored"
                  + (", not measured" if s["verdict"] == "not measured" else ""), file=sys.stderr)
            groups = s.get("error_messages") or []
            for g in groups[:ERROR_LINES]:
                print(f"catchme:   {g['runs']} x {g['message']}", file=sys.stderr)
            if len(groups) > ERROR_LINES:
                print(f"catchme:   ... {len(groups) - ERROR_LINES} other message(s): see the report",
                      file=sys.stderr)
            code = failed_code
    return code
