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


def main(argv=None) -> int:
    from catchme.eval.data import recordings as R
    from catchme.mpc import MpcSettings
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.step_bound")
    ap.add_argument("--instances", type=int, default=300)
    ap.add_argument("--layer-rows", action="store_true", help="constraints.layer_rows on (off by default)")
    a = ap.parse_args(argv)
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
