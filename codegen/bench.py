"""``catchme codegen bench``: host and QEMU figures for cmqp and the OSQP peer.

Both solve the same sampled instances in the same order (warm starts chain),
on QEMU's STM32F405 with ``-icount shift=4``; accuracy is against OSQP in
double converged to 1e-9, over the command entries (``n_out``) and over x.
"""
from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np

from catchme.codegen import build, peer, target
from catchme.codegen.admm import osqp_reference
from catchme.codegen.emit import SolverSpec
from catchme.codegen.host import CSolver
from catchme.codegen.problem import get_problem

MAX_IMAGE_INSTANCES = 800  # (q, l, u, x) of the MPC's QP are 1 KB an instance; flash is 1 MB
OPTS = ("-Os", "-O2")
CHAIN = ("cmqp_solve_params", "cmqp_solve", "cmqp_iter")  # the call chain to an iteration stage
FPU_FRAME = 104  # bytes an interrupt pushes on top of the stack with the FPU context (26 words)


def _errors(x: np.ndarray, ref: np.ndarray, n_out: int) -> dict:
    e_cmd = np.abs(x[:, :n_out] - ref[:, :n_out]).max(axis=1)
    e_all = np.abs(x - ref).max(axis=1)
    return {"cmd_err_median": float(np.median(e_cmd)), "cmd_err_p95": float(np.percentile(e_cmd, 95)),
            "cmd_err_max": float(e_cmd.max()), "x_err_max": float(e_all.max())}


def load_recorded(path) -> np.ndarray:
    """Parameter vectors recorded from flights (``params`` in an ``.npz``), in flight order."""
    with np.load(path) as f:
        return np.asarray(f["params"], dtype=float)


def _static_chain(folder: Path) -> int:
    """``-fstack-usage`` estimate: the chain to ``cmqp_iter`` plus its largest
    stage's frame (the generated ``cmqp_gen_f*``), for comparison with the
    painted peak."""
    frames = build.stack_usage(folder, CHAIN)
    stages = [int(m) for su in folder.glob("*cmqp_gen.su")
              for m in re.findall(r":cmqp_gen_f\d+\S*\s+(\d+)", su.read_text())]
    return sum(frames.values()) + max(stages, default=0)


def _arm_rows(pr, work: Path, params, q, l, u, hx, hp, ref, opt: str) -> dict:
    """Both solvers on QEMU at one optimisation level: instruction counts,
    the solver's own flash and RAM (image minus the stub-solver image, same
    instances) and the painted stack peak plus an interrupt's FPU frame."""
    f = work / "cmqp"
    # p-image: every instance through cmqp_solve_params (the entry point a user calls)
    target.write_instances(f, q[:1], l[:1], u[:1], hx[:1], 1e-4, params=params, expect_p=hp, tol_p=1e-4)
    elf = target.build_cmqp_image(f, opt)
    mem = target.solver_memory(elf, target.build_null_image(f, opt))
    rp = target.run_qemu(elf)
    st, x, ins = rp.select("p")
    peak = rp.stack.get("p", (0, 0))[0]
    # r-image: cmqp_solve on (q, l, u), for the accuracy without packing and its count
    target.write_instances(f, q, l, u, hx, 1e-4)
    rr = target.run_qemu(target.build_cmqp_image(f, opt))
    _, xr, insr = rr.select("r")
    rows = {"cmqp": {"instr_mean": float(ins.mean()), "instr_worst": float(ins.max()),
                     "flash": mem["flash"], "ram": mem["ram"], "stack": peak + FPU_FRAME, "stack_peak": peak,
                     "stack_static": _static_chain(f),
                     "solve_instr_mean": float(insr.mean()), "solve_instr_worst": float(insr.max()),
                     "matches_host": rp.returncode == 0 and rr.returncode == 0,
                     "aeabi_d": build.check_no_double(elf),
                     "status_nonzero": int(np.count_nonzero(st)), **_errors(x, ref, pr.n_out),
                     "solve_errors": _errors(xr, ref, pr.n_out)}}
    g = work / "osqp"
    g.mkdir(parents=True, exist_ok=True)
    peer.generate(pr.P, pr.A, q[0], l[0], u[0], g)
    target.write_instances(g, q, l, u, np.zeros_like(q), 1e30)
    pelf = peer.build_image(g, opt)
    pmem = target.solver_memory(pelf, target.build_null_image(g, opt))
    pr_run = target.run_qemu(pelf, timeout=1800)
    pst, px, pins = pr_run.select("r")
    ppeak = pr_run.stack.get("r", (0, 0))[0]
    rows["osqp"] = {"instr_mean": float(pins.mean()), "instr_worst": float(pins.max()),
                    "flash": pmem["flash"], "ram": pmem["ram"], "stack": ppeak + FPU_FRAME, "stack_peak": ppeak,
                    "matches_host": None, "aeabi_d": build.check_no_double(pelf),
                    "status_nonzero": int(np.count_nonzero(pst != 1)), **_errors(px, ref, pr.n_out)}
    return rows


def run(problem: str = "mpc", iters: int = 30, n: int = 200, seed: int = 0, workdir=None,
        recorded=None, tol: float = 0.0, opts: tuple = OPTS) -> dict:
    """Build everything in ``workdir`` (a temporary directory if None); return the table.

    ``recorded``: an ``.npz`` of parameter vectors recorded from flights
    (``python -m catchme.eval.studies.codegen_flights FILE``); its first ``n`` are solved
    in order (warm starts chain as flown). Else ``n`` random instances of the
    problem's sampler; at most ``MAX_IMAGE_INSTANCES`` (the test image's
    flash). ``tol``: the C's early-termination tolerance (0: off). ``opts``:
    the optimisation levels the ARM images are built at (with the rest of
    the firmware's flags).

    cmqp's figures are of ``cmqp_solve_params`` (parameters clamped, packed,
    solved: what a user calls); OSQP's of ``osqp_update_data_vec`` +
    ``osqp_solve`` on the same (q, l, u) (it has no packing).
    """
    import tempfile
    tmp = tempfile.TemporaryDirectory(prefix="cmqp-bench-") if workdir is None else None
    work = Path(tmp.name if tmp else workdir)
    pr = get_problem(problem)
    spec = SolverSpec(pr, iters=iters, tol=tol)
    cs = CSolver(spec, folder=work / "cmqp")
    n = min(n, MAX_IMAGE_INSTANCES)
    params = load_recorded(recorded)[:n] if recorded else pr.sample(np.random.default_rng(seed), n)
    n = len(params)
    q, l, u = (np.atleast_2d(a) for a in pr.vectors(params))
    ref_solve = osqp_reference(pr.P, pr.A)
    ref = np.array([ref_solve(q[i], l[i], u[i])[0] for i in range(n)])
    cs.reset()
    hx = np.array([cs.solve(q[i], l[i], u[i])[0] for i in range(n)])
    cs.reset()
    t0 = time.perf_counter()
    hp, host_iters = [], []
    for i in range(n):
        hp.append(cs.solve_params(params[i])[0])
        host_iters.append(cs.last_iters)
    host_us = (time.perf_counter() - t0) / n * 1e6
    hp = np.array(hp)
    out = {"problem": pr.name, "n": pr.n, "m": pr.m, "instances": n, "iters": iters, "tol": tol,
           "source": f"recorded {recorded}" if recorded else f"random (seed {seed})",
           "iters_mean": float(np.mean(host_iters)),
           "rho": cs.meta["rho"], "host_us_per_solve": host_us, "host": _errors(hp, ref, pr.n_out),
           "flags": " ".join(build.firmware_flags("OPT")), "fpu_frame": FPU_FRAME}
    if not build.have_arm():
        out["arm"] = "skipped: arm-none-eabi-gcc or qemu-system-arm missing"
        return out
    out["arm"] = {opt: _arm_rows(pr, work, params, q, l, u, hx, hp, ref, opt) for opt in opts}
    out["qemu"] = target.run_image_cmd("app.elf")
    return out


COLS = ("instr_mean", "instr_worst", "flash", "ram", "stack", "cmd_err_median", "cmd_err_p95",
        "cmd_err_max", "x_err_max", "status_nonzero")
TARGETS = {"instr_worst": 150e3, "flash": 48 * 1024, "ram": 6 * 1024, "stack": 1.2 * 1024}


def table(res: dict) -> str:
    """The result as a plain-text table (cmqp's rows: ``cmqp_solve_params``;
    stack: the painted peak plus an interrupt's FPU frame)."""
    lines = [f"problem {res['problem']} (n={res['n']}, m={res['m']}), {res['instances']} {res['source']} instances, "
             f"cmqp at most {res['iters']} iterations (mean {res['iters_mean']:.1f}, tol {res['tol']:g}), "
             f"rho {res['rho']}; host {res['host_us_per_solve']:.0f} us/solve, "
             f"host cmd err max {res['host']['cmd_err_max']:.2e}"]
    if isinstance(res.get("arm"), str):
        return "\n".join(lines + [res["arm"]])
    lines.append(f"{'opt':4s}{'solver':8s}" + "".join(f"{c:>15s}" for c in COLS))
    for opt, rows in res["arm"].items():
        for name, row in rows.items():
            cells = "".join(f"{row[c]:15.3e}" if "err" in c else f"{row[c]:15.0f}" for c in COLS)
            lines.append(f"{opt:4s}{name:8s}{cells}")
    for opt, rows in res["arm"].items():
        c, o = rows["cmqp"], rows["osqp"]
        missed = [f"{k} {c[k]:.0f} > {v:.0f}" for k, v in TARGETS.items() if c[k] > v]
        lines.append(f"{opt}: OSQP / cmqp instructions mean {o['instr_mean'] / c['instr_mean']:.1f}x, worst "
                     f"{o['instr_worst'] / c['instr_worst']:.1f}x; cmqp_solve alone {c['solve_instr_mean']:.0f} mean / "
                     f"{c['solve_instr_worst']:.0f} worst; stack peak {c['stack_peak']} + {res['fpu_frame']} FPU frame "
                     f"(static chain {c['stack_static']}); matches host: {c['matches_host']}; __aeabi_d*: "
                     f"cmqp {c['aeabi_d'] or 'none'}, osqp {o['aeabi_d'] or 'none'}; targets "
                     f"{'missed: ' + ', '.join(missed) if missed else 'met'}")
    return "\n".join(lines)


def main(problem: str, iters: int, n: int, json_path: str | None, workdir=None, recorded=None,
         tol: float = 0.0, opts: tuple = OPTS) -> int:
    res = run(problem, iters, n, workdir=workdir, recorded=recorded, tol=tol, opts=opts)
    print(table(res))
    if json_path:
        Path(json_path).write_text(json.dumps(res, indent=1))
        print(f"wrote {json_path}")
    return 0
