"""Instructions per ``cmqp_solve`` of the MPC's solver at -Os and -O2 on QEMU.

    python scripts/codegen_opt_cost.py [--frames 300]

The first ``--frames`` frames recorded from the flights of
``tests/test_codegen_flights.py``, solved in order (warm starts chain), in
one image per optimisation level (netduinoplus2, ``-icount shift=4``).
Prints mean and worst instructions and the image's text size per level.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def main(frames: int) -> dict:
    from codegen import build, target
    from codegen.emit import SolverSpec
    from codegen.host import CSolver
    from codegen.mpc_source import mpc_problem
    from test_codegen_flights import record

    pr = mpc_problem()
    params = record()[0][:frames]
    tmp = tempfile.TemporaryDirectory(prefix="cmqp-opt-")
    cs = CSolver(SolverSpec(pr), folder=tmp.name)
    q, l, u = pr.vectors(params)
    cs.reset()
    hx = np.array([cs.solve(q[i], l[i], u[i])[0] for i in range(len(q))])
    out = {}
    for opt in ("-Os", "-O2"):
        target.write_instances(cs.folder, q, l, u, hx, 1e-3)
        elf = target.build_cmqp_image(cs.folder, opt)
        r = target.run_qemu(elf)
        _, _, ins = r.select("r")
        out[opt] = {"instr_mean": float(ins.mean()), "instr_worst": float(ins.max()),
                    "matches_host": r.returncode == 0, "text": build.size(elf)["text"]}
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    print(json.dumps(main(ap.parse_args().frames), indent=1))
