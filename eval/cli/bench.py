"""``catchme bench {policy,mpc,sim}``: speed benchmarks (not tests).

- ``policy``: wall time of one ``HeuristicPolicy.step`` in Python over a
  synthetic approach (frames rendered beforehand, so only the policy is timed);
  median and 99th percentile per step; ``--against REV`` times REV's step on
  the same frames, pass by pass in turn, and reports the ratio.
- ``mpc``: the MPC's Python solve per step with OSQP (warm-started) on the QP
  instances of closed-loop synthetic scenes (``catchme.eval.studies.scenes``), plus their KKT
  residuals; ``--sim`` adds simulator episodes' instances.
- ``sim``: simulated seconds per wall-clock (and per CPU) second of a 120 s
  open-space chase with the heuristic as flown (``--policy``, ``--preset``:
  ``catchme sim``'s; ``thesis-c`` the step in C) on one core, which cast of
  the deck ran (``sensor_cast``), and where the time goes; ``--against REV``
  flies the same seeds with git revision REV in turn (this tree, REV, this
  tree, ...) and reports the median of the per-seed ratios with its spread.

Each prints its figures and with ``--json FILE`` writes them with what
produced them (command, git commit, library versions, machine, load).
Timings are noisy: quote medians, with the machine they came from.
"""
from __future__ import annotations

import argparse
import sys

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.sim import POLICIES as SIM_POLICIES, PRESETS as SIM_PRESETS
from catchme.eval.cli.validators import at_most, duration, out_file, positive_int


def register(subparsers):
    """Add the ``bench`` command and its subcommands."""
    p = subparsers.add_parser("bench", help="speed benchmarks: policy step, MPC solve, simulator",
                              description=plain(__doc__), formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="bench", metavar="BENCH", required=True)

    b = sub.add_parser("policy", help="one HeuristicPolicy.step: median and p99 (us)",
                       description="Wall time of one HeuristicPolicy.step over a synthetic approach "
                                   "(frames rendered beforehand); median and 99th percentile per step.")
    b.add_argument("--steps", type=at_most(positive_int, 10_000_000, "frames of the scene"), default=2000,
                   help="frames of the scene (default 2000)")
    b.add_argument("--repeats", type=positive_int, default=5, help="passes over the scene (default 5)")
    b.add_argument("--variant", default="full", choices=("full", "search", "focus", "avoid"))
    b.add_argument("--preset", default="as_flown", choices=("as_flown", "as_written"),
                   help="HeuristicSettings preset: the C app as flown (default, as `catchme sim` and "
                        "`catchme reproduce`) or the prose reading")
    b.add_argument("--against", metavar="REV", default=None,
                   help="also time git revision REV's step on the same frames, alternating passes "
                        "(REPEATS pairs); report the ratio REV / this tree with its spread")
    b.set_defaults(func=_policy)

    b = sub.add_parser("mpc", help="the MPC's OSQP solve per step: median, p99, max (ms)",
                       description="MPC solve time per step with warm-started OSQP, on the parameter "
                                   "vectors MpcPolicy packed at every frame of the approach scene (1.5, "
                                   "2.5, 3.5 m/s; full and avoid) and the focus scene (radius 0.75, 1 m), "
                                   "re-solved in sequence; plus OSQP's own solve time and KKT residuals.")
    b.add_argument("--repeats", type=positive_int, default=3, help="passes over the instances (default 3)")
    b.add_argument("--sim", action="store_true",
                   help="add the instances of simulator episodes (dev seed 10000): avoid-through at "
                        "2.5 m/s, the cage, focus at 1 m, the first 30 s of the open space")
    b.add_argument("--quick", action="store_true", help="one approach speed and one radius (for tests)")
    b.set_defaults(func=_mpc)

    b = sub.add_parser("sim", help="simulated seconds per wall-clock second of an episode",
                       description="Simulated seconds per wall-clock and per CPU second of a scenario "
                                   "(flying on after a catch so every run covers the whole duration), "
                                   "seeds 0..N-1; then a cProfile of seed 0 by part. With --against REV, "
                                   "git revision REV (exported clean to a temporary folder, removed "
                                   "afterwards) flies the same seeds in a second process, alternating "
                                   "with this tree (seed 0 here, seed 0 there, seed 1 here, ...); the "
                                   "figure is the median of the per-seed ratios (this tree / REV, per "
                                   "CPU second) with its interquartile range and a 95 %% bootstrap "
                                   "interval.")
    b.add_argument("--runs", type=at_most(positive_int, 10000, "seeds of the benchmark"), default=5,
                   help="seeds 0..N-1 (default 5); with --against, pairs")
    b.add_argument("--scenario", default="open-space", help="scenario file or shipped name (default open-space)")
    b.add_argument("--policy", default="heuristic", choices=SIM_POLICIES,
                   help="as `catchme sim --policy` (default heuristic)")
    b.add_argument("--preset", default="as_flown", choices=SIM_PRESETS,
                   help="the heuristic's reading, as `catchme sim --preset`: the C app as flown "
                        "(default) or the prose")
    b.add_argument("--subrays", type=positive_int, default=None,
                   help="override sensor.subrays (default: the scenario's)")
    b.add_argument("--duration", type=duration, default=None, help="override the scenario's duration (s)")
    b.add_argument("--against", metavar="REV", default=None,
                   help="also fly git revision REV (hash, branch, HEAD~1), alternating; report the ratio")
    b.add_argument("--no-profile", action="store_true", help="skip the profiled run")
    b.set_defaults(func=_sim)

    b = sub.add_parser("executors", help="one sweep on the local pool and on Dask: identical rows? throughput",
                       description="The same simulator sweep (cells, seeds) on the local process pool, on a "
                                   "Dask LocalCluster of as many workers and, with --scheduler, on that "
                                   "cluster; per executor its throughput per worker and whether its rows "
                                   "equal the local pool's (timing columns aside). Exit 1 when they differ.")
    b.add_argument("--protocol", action="append", metavar="ID",
                   help="protocol(s), repeatable or comma-separated (default: the thesis's eight)")
    b.add_argument("--policy", default=None, metavar="NAME",
                   help="a registered policy name (default: each protocol's thesis variant, as flown)")
    b.add_argument("--runs", type=at_most(positive_int, 100000, "runs per cell"), default=None,
                   help="runs per cell (default: catchme reproduce --quick's)")
    b.add_argument("--workers", type=positive_int, default=2, help="local pool and LocalCluster workers (default 2)")
    b.add_argument("--scheduler", metavar="ADDR", default=None, help="also this Dask scheduler's cluster")
    b.add_argument("--no-local-cluster", action="store_true", help="skip the LocalCluster")
    b.set_defaults(func=_executors)

    for b in sub.choices.values():
        b.add_argument("--json", type=out_file, metavar="FILE", help="also write the figures here")


def _head() -> str:
    import subprocess
    from pathlib import Path

    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def _provenance(args) -> dict:
    """What produced a benchmark: the command, the commit and tree name
    (``code_version`` marks a dirty tree), library versions, the machine."""
    import os
    import platform

    from catchme.eval.harness.provenance import code_version, library_versions

    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        pass
    try:
        load = round(os.getloadavg()[0], 2)
    except OSError:
        load = None
    options = {k: v for k, v in vars(args).items()
               if k not in ("func", "command", "bench", "json") and not k.startswith("_")}
    flags = [f"--{k.replace('_', '-')}" + ("" if v is True else f" {v}")
             for k, v in options.items() if v is not None and v is not False]
    return {"command": " ".join(["catchme bench", args.bench, *flags]), "options": options,
            "git_commit": _head(), "code_version": code_version(), "versions": library_versions(),
            "machine": {"platform": platform.platform(), "machine": platform.machine(), "cpu": cpu,
                        "cpus": os.cpu_count(), "load_average_1min": load}}


def _finish(args, figures: dict, details: dict | None = None) -> int:
    """Print ``figures``; with ``--json`` write them, ``details`` and the provenance."""
    import json

    for k, v in figures.items():
        w = max(map(len, figures)) + 2
        print(f"{k:{w}s} {v:.4g}" if isinstance(v, float) else f"{k:{w}s} {v}")
    if args.json:
        from catchme.eval.harness.analysis import jsonable

        args.json.parent.mkdir(parents=True, exist_ok=True)
        doc = {"bench": args.bench, **figures, **(details or {}), "produced_by": _provenance(args)}
        args.json.write_text(json.dumps(jsonable(doc), indent=2))
    return 0


# ------------------------------------------------------------------ policy


def _policy_scene(n):
    import math

    import numpy as np

    from catchme.eval.studies.scenes import PERSON_R
    from catchme.eval.studies.synthetic import render
    from catchme.policy.frames import FRAME_PERIOD

    rng = np.random.default_rng(0)
    frames, yaws = [], []
    for k in range(n):
        t = k * FRAME_PERIOD
        yaw = math.radians(25) * t
        ang = 0.3 * math.sin(0.5 * t)
        dist = 1.0 + 1.5 * (1 + math.cos(0.7 * t)) / 2
        person = (3.5 + dist * math.cos(ang), 3.5 + dist * math.sin(ang), PERSON_R)
        f = render((3.5, 3.5), yaw, people=[person])
        f[rng.random(f.shape) < 0.05] = np.nan  # some invalid zones
        frames.append(f * (1 + 0.02 * rng.standard_normal(f.shape)))
        yaws.append(yaw)
    return frames, yaws


def _policy(args) -> int:
    import time

    import numpy as np

    from catchme.policy import FRAME_PERIOD, HeuristicPolicy, HeuristicSettings, State

    frames, yaws = _policy_scene(args.steps)
    if args.against is not None:
        from catchme.eval.harness.simbench import compare_policy

        res = compare_policy(args.against, frames, yaws, args.repeats, args.variant, args.preset)
        per_pair = res.pop("per_pair")
        print(f"{res['against'][:7]} / this tree: median ratio {res['ratio_median']:.3f} per step "
              f"(IQR {res['ratio_q25']:.3f}-{res['ratio_q75']:.3f}, 95 % bootstrap interval of the median "
              f"{res['ratio_ci_low']:.3f}-{res['ratio_ci_high']:.3f}; {res['pairs']} pairs, "
              f"{res['identical_passes']} with the same outputs)")
        return _finish(args, {"variant": args.variant, "preset": args.preset, "steps": len(frames),
                              "repeats": args.repeats, **res}, {"per_pair": per_pair})
    settings = getattr(HeuristicSettings, args.preset)()
    per_step, focus = [], 0
    for _ in range(args.repeats):
        pol = HeuristicPolicy(settings, variant=args.variant)
        for k, (f, y) in enumerate(zip(frames, yaws)):
            t0 = time.perf_counter()
            pol.step(f, y, k * FRAME_PERIOD)
            per_step.append(time.perf_counter() - t0)
            focus += pol.state is State.FOCUS
    us = np.array(per_step) * 1e6
    return _finish(args, {"variant": args.variant, "preset": args.preset, "steps": len(us),
                          "repeats": args.repeats, "focus_fraction": round(focus / len(us), 3),
                          "median_us": round(float(np.median(us)), 1),
                          "p99_us": round(float(np.percentile(us, 99)), 1)})


# --------------------------------------------------------------------- mpc


def _recorder():
    from catchme.mpc import MpcPolicy

    class Recorder(MpcPolicy):
        """MpcPolicy that keeps every parameter vector it packs."""

        def __init__(self, *a, **k):
            self.recorded = []
            super().__init__(*a, **k)

        def step(self, frames, yaw, t):
            cmd = super().step(frames, yaw, t)
            self.recorded.append(self.params.copy())
            return cmd

    return Recorder


def _scene_instances(quick: bool) -> list:
    from catchme.eval.studies.scenes import approach_scene, focus_scene

    rec, out = _recorder(), []
    for speed in (2.5,) if quick else (1.5, 2.5, 3.5):
        for variant in ("full", "avoid"):
            pol = rec(variant=variant)
            approach_scene(pol, speed=speed)
            out += pol.recorded
    for radius in (1.0,) if quick else (0.75, 1.0):
        pol = rec()
        focus_scene(pol, radius)
        out += pol.recorded
    return out


def _sim_instances() -> list:
    from dataclasses import replace

    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS, Cell
    from catchme.eval.sim import run_episode

    rec, out = _recorder(), []
    for pid, cid, dur in (("avoid-through", "v2.50", None), ("cage", "default", None),
                          ("focus", "r1.0", None), ("open-space", "default", 30.0)):
        cell = Cell(pid, cid, "mpc", dict(PROTOCOLS[pid].cells[cid]))
        sc = simhook.scenario_for(cell)
        if dur is not None:
            sc = replace(sc, duration=dur)
        pol = rec(variant=simhook.policy_for(cell).variant)
        run_episode(sc, pol, 10000, log_frames=False)
        out += pol.recorded
    return out


def _mpc(args) -> int:
    import time

    import numpy as np

    from catchme.mpc import MpcSettings, OsqpSolver, kkt_residuals, layout, qp_vectors

    s = MpcSettings()
    ps = _scene_instances(args.quick) + (_sim_instances() if args.sim else [])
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
    sol, own = OsqpSolver(s), []
    for p in ps:
        q, lo, up = qp_vectors(s, p)
        sol.prob.update(q=q, l=lo, u=up)
        own.append(sol.prob.solve(raise_error=False).info.solve_time)
    lay = layout(s)

    def ms(a, pct):
        return float(np.percentile(np.asarray(a) * 1e3, pct))

    return _finish(args, {
        "instances": len(ps), "repeats": args.repeats, "sim": args.sim, "quick": args.quick,
        "n": lay.n, "m": lay.m,
        "step_ms_median": ms(total, 50), "step_ms_p99": ms(total, 99), "step_ms_max": ms(total, 100),
        "osqp_ms_median": ms(own, 50), "osqp_ms_p99": ms(own, 99),
        "iterations_median": float(np.median(iters)), "iterations_p99": float(np.percentile(iters, 99)),
        "iterations_max": int(np.max(iters)),
        "primal_residual_max": float(np.max(prim)), "dual_residual_rel_max": float(np.max(dual))})


# --------------------------------------------------------------------- sim

#: Parts of an episode in the profile: (file suffix, function); the policy's
#: entry is the flown policy's own ``step`` (see :func:`_parts`).
_PARTS = {"sensor (ToFDeck.measure)": ("sensor.py", "measure"),
          "policy (HeuristicPolicy.step)": ("heuristic.py", "step"),
          "people (Person.step)": ("people.py", "step"),
          "people, compiled (peoplestep.c)": ("people_native.py", "run"),
          "flight model (flight.step)": ("flight.py", "step"),
          "flight model, compiled (flightloop.c)": ("runner.py", "_fly_stretch"),
          "collision checks (nearest_distance)": ("world.py", "nearest_distance")}


def _parts(pol) -> dict:
    """:data:`_PARTS` with the policy's line naming ``pol``'s class and file."""
    import os

    step = getattr(type(pol), "step", None)
    code = getattr(step, "__code__", None)
    if code is None:
        return dict(_PARTS)
    out = {}
    for label, where in _PARTS.items():
        if label.startswith("policy "):
            # its own step only (by line: a subclass's step calls its base's in the same file)
            label, where = (f"policy ({type(pol).__name__}.step)",
                            (os.sep + os.path.basename(code.co_filename), "step", code.co_firstlineno))
        out[label] = where
    return out


def _scenario(args):
    from dataclasses import replace

    from catchme.eval.errors import UserError
    from catchme.eval.sim import load

    try:
        sc = load(args.scenario)
    except ValueError as e:  # ScenarioError: names the shipped scenarios
        raise UserError(str(e)) from None
    if args.subrays:
        sc = replace(sc, sensor=replace(sc.sensor, subrays=args.subrays))
    if args.duration is not None:
        sc = replace(sc, duration=args.duration)
    return sc


def _sim(args) -> int:
    import cProfile
    import pstats
    import statistics
    import time

    from catchme.eval.cli.sim import make_policy
    from catchme.eval.sim import run_episode

    sc = _scenario(args)

    def build():
        return make_policy(args.policy, sc.variant, args.preset)

    from catchme.eval.sim import native

    figures = {"scenario": args.scenario, "policy": args.policy, "preset": args.preset,
               "duration_s": sc.duration, "subrays": sc.sensor.subrays, "runs": args.runs,
               "sensor_cast": native.path(), "flight_loop": native.flight_path()}
    details: dict = {}
    if args.against is not None:
        from catchme.eval.harness.simbench import SimOptions, compare

        res = compare(args.against, args.runs, SimOptions(args.scenario, args.policy, args.preset, None,
                                                          args.duration, args.subrays))
        details["per_pair"] = res.pop("per_pair")
        figures.update(res)
        print(f"this tree / {res['against'][:7]}: median ratio {res['ratio_median']:.3f} per CPU second "
              f"(IQR {res['ratio_q25']:.3f}-{res['ratio_q75']:.3f}, 95 % bootstrap interval of the median "
              f"{res['ratio_ci_low']:.3f}-{res['ratio_ci_high']:.3f}; {res['pairs']} pairs, "
              f"{res['identical_runs']} flown identically; sensor cast {res['sensor_cast']} here, "
              f"{res['against_sensor_cast']} there; flight loop {res['flight_loop']} here, "
              f"{res['against_flight_loop']} there; people {res['people_loop']} here, {res['against_people_loop']} there)")
    else:
        runs, ratios, cpu_ratios = [], [], []
        for seed in range(args.runs):
            pol = build()
            t0, c0 = time.perf_counter(), time.process_time()
            tr = run_episode(sc, pol, seed, stop_on_crash=False)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            ratios.append(sc.duration / wall)
            cpu_ratios.append(sc.duration / cpu)
            runs.append({"seed": seed, "wall_s": wall, "cpu_s": cpu, "frames": len(tr.frame_t),
                         "first_outcome": tr.outcome, "people_loop": tr.people_loop})
            print(f"seed {seed}: {sc.duration:.0f} s simulated in {wall:.2f} s wall ({cpu:.2f} s CPU) = "
                  f"{ratios[-1]:.0f}x real time ({cpu_ratios[-1]:.0f}x per CPU second; "
                  f"{len(tr.frame_t)} frames, first outcome {tr.outcome})")
        figures["people_loop"] = ",".join(sorted({r["people_loop"] for r in runs}))
        figures.update({"realtime_median": statistics.median(ratios),
                        "realtime_per_cpu_median": statistics.median(cpu_ratios)})
        details["per_run"] = runs
    if not args.no_profile:
        prof = cProfile.Profile()
        pol = build()
        prof.enable()
        run_episode(sc, pol, 0, stop_on_crash=False)
        prof.disable()
        st = pstats.Stats(prof)
        total = max(v[3] for v in st.stats.values())  # cumulative time of run_episode
        for label, (mod, func, *line) in _parts(pol).items():
            cum = sum(v[3] for (fn, ln, fu), v in st.stats.items()
                      if fn.endswith(mod) and fu == func and (not line or ln == line[0]))
            figures[f"share {label}"] = 100 * cum / total
    try:
        import os
        print(f"load average while running: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    except OSError:
        pass
    return _finish(args, figures, details)


# --------------------------------------------------------------- executors


def _executors(args) -> int:
    from catchme.eval.cli.reproduce import QUICK_RUNS, QUICK_SPEED_RUNS
    from catchme.eval.errors import UserError
    from catchme.eval.harness import PROTOCOLS, SweepSettings, all_cells
    from catchme.eval.harness.protocols import thesis_protocols
    from catchme.eval.harness.scaleout import compare_executors, local_cluster

    ids = [p for v in (args.protocol or []) for p in v.split(",") if p] or thesis_protocols()
    unknown = [p for p in ids if p not in PROTOCOLS]
    if unknown:
        raise UserError(f"--protocol {unknown[0]}: no such protocol (known: {', '.join(PROTOCOLS)})")
    cells = all_cells(ids, policy=args.policy)
    runs = args.runs or {p: QUICK_SPEED_RUNS if PROTOCOLS[p].metric.value == "crash_speed" else QUICK_RUNS
                         for p in ids}
    from catchme.eval.harness.executors import LocalExecutor

    executors: dict = {f"local pool ({args.workers})": lambda: LocalExecutor(args.workers)}
    if not args.no_local_cluster:
        executors[f"dask LocalCluster ({args.workers})"] = lambda: local_cluster(args.workers)
    if args.scheduler:
        executors[f"dask {args.scheduler}"] = args.scheduler  # unreachable: one line within 5 s
    res = compare_executors(cells, SweepSettings(runs=runs), executors)
    figures = {"protocols": ",".join(ids), "cells": len(cells), "rows": res["rows"], "identical": res["identical"]}
    for name, t in res["executors"].items():
        figures[f"{name}: runs/s per worker"] = t["runs_per_s_per_worker"]
        figures[f"{name}: simulated s/s per worker"] = t["simulated_s_per_s_per_worker"]
        figures[f"{name}: wall s"] = t["wall_s"]
    _finish(args, figures, {"executors": res["executors"]})
    return 0 if res["identical"] else 1
