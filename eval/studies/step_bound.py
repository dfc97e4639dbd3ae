"""The MPC step's worst case, part by part (docs/codegen.md, "A bound, not a sample").

Prints, on QEMU's STM32F405 at -Os with the firmware's flags:

- the step bench (``catchme codegen bench --step``: 300 recorded steps and
  the adversarial ones) as shipped, and with the safety layer disabled
  (``SafetySettings(enabled=False)``: its update still runs, its command
  returns at once), so the second is the step's worst without the layer's
  command;
- the safety layer's command at its loops' bounds (``codegen.safety_bench``:
  a full memory whose every point is in reach in a blind segment, the
  sweeps' projections at their cap ``SafetySettings.projections``), and the
  layer's bounds for the QP (``catchme_safety_qp_bounds``) on that memory
  (with the layer disabled the step skips them: they are added here);
- their sum: the step's worst case with every part at its worst at once, an
  upper estimate (the parts' worst inputs need not be one input) set
  against the 250 k budget::

    python -m catchme.eval.studies.step_bound [--instances 300] [--layer-rows]

``--layer-rows``: the MPC with ``constraints.layer_rows`` (the layer's
bounds as rows of its QP; off by default).

``--cap-use`` prints instead how much of the sweeps' cap
(``SafetySettings.projections``) the Python MPC's layer uses in the walls
protocol's twelve MPC cells (10 s each, seed 7): per step the table's size
(this frame's, virtual and remembered points in reach) and the visits the
sweeps make without the cap (``mpc.safety.sweep_visits``), max and p99, and
the steps where the cap acts::

    python -m catchme.eval.studies.step_bound --cap-use

``--iterations N [N ...]`` prints instead the solver's float32 model's
NOT_CONVERGED rate with ``RHO`` per recorded frame set at each iteration
count (``codegen.convergence.iteration_rates``): what iterations beyond the
bound's spare would buy::

    python -m catchme.eval.studies.step_bound --iterations 22 24 26 28 30 32

with ``--shift``, the same with the model's warm start time-shifted
(``codegen.mpc_source.shift_maps``)::

    python -m catchme.eval.studies.step_bound --iterations 26 30 --shift
"""
from __future__ import annotations

import argparse
import sys


BUDGET = 250_000


def parts(mpc, instances: int = 300, log=print) -> dict:
    """The parts and their sum for the MPC settings ``mpc`` (needs the
    recordings, the ARM toolchain and QEMU): ``rows`` (label -> the step
    bench's -Os row, as shipped and with the layer disabled), ``safety``
    (``safety_bench.worst``), ``base`` (the step's worst without the layer's
    command), ``extra`` (the QP bounds with ``layer_rows``), ``total``."""
    from catchme.codegen import safety_bench, step_bench
    from catchme.eval.data import recordings as R
    rows = {}
    for label, m in (("as shipped", mpc), ("safety layer disabled", mpc.replace(safety={"enabled": False}))):
        res = step_bench.run(n_steps=instances, opts=("-Os",), backend="mpc", mpc=m,
                             recordings=(R.load_run(n) for n in R.list_runs()))
        rows[label] = r = res["rows"][0]
        log(f"step, {label}: mean {r['instr_mean']:.0f}, worst recorded {r['instr_worst']:.0f}, "
            f"worst adversarial {r['instr_worst_adversarial']:.0f} ({res['steps']} steps)")
    sb = safety_bench.worst(mpc)
    log(f"safety layer at its bounds ({sb['cases']} cases): command {sb['command_worst']:.0f} "
        f"(case d, turn, v, u = {sb['case']}), update {sb['update_worst']:.0f}, "
        f"QP bounds {sb['bounds_worst']:.0f}")
    off = rows["safety layer disabled"]
    base = max(off["instr_worst"], off["instr_worst_adversarial"])
    extra = sb["bounds_worst"] if mpc.constraints.layer_rows else 0.0
    return {"rows": rows, "safety": sb, "base": base, "extra": extra, "total": base + sb["command_worst"] + extra}


def cap_use(duration: float = 10.0, seed: int = 7) -> dict:
    """Table sizes and uncapped visits of the layer's sweeps per step in the
    walls protocol's MPC cells (``--cap-use``)."""
    from dataclasses import replace

    import numpy as np

    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import PROTOCOLS
    from catchme.eval.sim import run_episode
    from catchme.mpc import MpcPolicy
    from catchme.mpc.safety import body_velocity, sweep_visits
    rows, cells = [], PROTOCOLS["walls"].make_cells("mpc")
    for cell in cells:
        pol = MpcPolicy()
        command = pol.safety.command

        def recording(cmd, free, yaw, v_world, pol=pol, command=command):  # the layer's inputs, then its command
            rows.append(sweep_visits(cmd, free, pol.safety.memory, yaw, pol.safety.settings,
                                     body_velocity(v_world, yaw)))
            return command(cmd, free, yaw, v_world)
        pol.safety.command = recording
        run_episode(simhook.scenario_for(replace(cell, params={**cell.params, "duration": duration})), pol,
                    seed=seed, log_frames=False)
    a = np.array(rows)
    cap = MpcPolicy().settings.safety.projections
    return {"cells": len(cells), "steps": len(a), "table_max": int(a[:, 0].max()),
            "table_p99": float(np.percentile(a[:, 0], 99)), "visits_max": int(a[:, 1].max()),
            "visits_p99": float(np.percentile(a[:, 1], 99)), "cap": cap, "over_cap": int((a[:, 1] > cap).sum())}


def main(argv=None) -> int:
    from catchme.eval.data import recordings as R
    from catchme.mpc import MpcSettings
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.step_bound")
    ap.add_argument("--instances", type=int, default=300)
    ap.add_argument("--layer-rows", action="store_true", help="constraints.layer_rows on (off by default)")
    ap.add_argument("--cap-use", action="store_true", help="how much of the sweeps' cap the layer uses in flight")
    ap.add_argument("--iterations", type=int, nargs="+", help="the model's NOT_CONVERGED rate at these counts")
    ap.add_argument("--shift", action="store_true",
                    help="with --iterations: the model with the time-shifted warm start (mpc_source.shift_maps)")
    a = ap.parse_args(argv)
    if a.iterations:
        from catchme.codegen import convergence
        from catchme.eval.data import recordings as R
        table = convergence.iteration_rates(lambda: [R.load_run(n) for n in R.list_runs()], tuple(a.iterations),
                                             shift=a.shift)
        labels = list(next(iter(table.values())))
        held = {label for label, *_ in convergence.HELD_OUT}
        print("| iterations | " + " | ".join(f"{lb}{' (held out)' if lb in held else ''}" for lb in labels) + " |")
        print("|---:|" + "---:|" * len(labels))
        for it, row in table.items():
            print(f"| {it} | " + " | ".join(f"{100 * row[lb]:.1f} %" for lb in labels) + " |")
        return 0
    if a.cap_use:
        r = cap_use()
        print(f"{r['steps']} steps of {r['cells']} cells: table max {r['table_max']} (p99 {r['table_p99']:.0f}), "
              f"uncapped visits max {r['visits_max']} (p99 {r['visits_p99']:.0f}); "
              f"steps over the cap of {r['cap']}: {r['over_cap']}")
        return 0
    shipped = MpcSettings().replace(constraints={"layer_rows": True}) if a.layer_rows else MpcSettings()
    if R.data_root() is None:
        print("the recordings are needed: set CATCHME_DATA or provide ../shared/data/matrix-tof-flights",
              file=sys.stderr)
        return 1
    p = parts(shipped, a.instances, log=lambda m: print(m, flush=True))
    total = p["total"]
    print(f"sum: {p['base']:.0f} + {p['safety']['command_worst']:.0f} + {p['extra']:.0f} = {total:.0f} "
          f"against {BUDGET}: {'fits' if total <= BUDGET else 'does NOT fit'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
