"""``catchme codegen bench``: host and QEMU figures for cmqp and the OSQP peer.

Both solve the same sampled instances in the same order (warm starts chain),
on QEMU's STM32F405 with ``-icount shift=4``; accuracy is against OSQP in
double converged to 1e-9, over the command entries (``n_out``) and over x.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from codegen import build, peer, target
from codegen.admm import osqp_reference
from codegen.emit import SolverSpec
from codegen.host import CSolver
from codegen.problem import get_problem

MAX_IMAGE_INSTANCES = 800  # (q, l, u, x) of the MPC's QP are 1 KB an instance; flash is 1 MB
CHAIN = ("cmqp_solve_params", "cmqp_solve", "cmqp_iter")  # deepest call chain of a solve


def _errors(x: np.ndarray, ref: np.ndarray, n_out: int) -> dict:
    e_cmd = np.abs(x[:, :n_out] - ref[:, :n_out]).max(axis=1)
    e_all = np.abs(x - ref).max(axis=1)
    return {"cmd_err_median": float(np.median(e_cmd)), "cmd_err_p95": float(np.percentile(e_cmd, 95)),
            "cmd_err_max": float(e_cmd.max()), "x_err_max": float(e_all.max())}


def _size_image(folder: Path, builder, q, l, u) -> dict:
    """Flash and RAM of an image holding a single instance (solver + harness)."""
    target.write_instances(folder, q[:1], l[:1], u[:1], np.zeros((1, q.shape[1])), 1e30)
    return build.size(builder(folder))


def load_recorded(path) -> np.ndarray:
    """Parameter vectors recorded from flights (``params`` in an ``.npz``), in flight order."""
    with np.load(path) as f:
        return np.asarray(f["params"], dtype=float)


def run(problem: str = "auto", iters: int = 20, n: int = 200, seed: int = 0, workdir=None,
        recorded=None, tol: float = 0.0) -> dict:
    """Build everything in ``workdir`` (a temporary directory if None); return the table.

    ``recorded``: an ``.npz`` of parameter vectors recorded from flights
    (``python tests/test_codegen_flights.py FILE``); its first ``n`` are solved
    in order (warm starts chain as flown). Else ``n`` random instances of the
    problem's sampler; at most ``MAX_IMAGE_INSTANCES`` (the test image's
    flash). ``tol``: the C's early-termination tolerance (0: off).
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
    q, l, u = pr.vectors(params)
    ref_solve = osqp_reference(pr.P, pr.A)
    ref = np.array([ref_solve(q[i], l[i], u[i])[0] for i in range(n)])
    cs.reset()
    t0 = time.perf_counter()
    host, host_iters = [], []
    for i in range(n):
        host.append(cs.solve(q[i], l[i], u[i]))
        host_iters.append(cs.last_iters)
    host_us = (time.perf_counter() - t0) / n * 1e6
    hx = np.array([h[0] for h in host])
    out = {"problem": pr.name, "n": pr.n, "m": pr.m, "instances": n, "iters": iters, "tol": tol,
           "source": f"recorded {recorded}" if recorded else f"random (seed {seed})",
           "iters_mean": float(np.mean(host_iters)),
           "rho": cs.meta["rho"], "host_us_per_solve": host_us, "host": _errors(hx, ref, pr.n_out)}
    if not build.have_arm():
        out["arm"] = "skipped: arm-none-eabi-gcc or qemu-system-arm missing"
        return out
    # cmqp on QEMU
    f = work / "cmqp"
    mem = _size_image(f, target.build_cmqp_image, q, l, u)
    target.write_instances(f, q, l, u, hx, 1e-4)
    elf = target.build_cmqp_image(f)
    r = target.run_qemu(elf)
    st, x, ins = r.select("r")
    frames = build.stack_usage(f, CHAIN)
    rows = {"cmqp": {"instr_mean": float(ins.mean()), "instr_worst": float(ins.max()),
                     "flash": mem["flash"], "ram": mem["ram"], "stack": sum(frames.values()),
                     "matches_host": r.returncode == 0, "aeabi_d": build.check_no_double(elf),
                     "status_nonzero": int(np.count_nonzero(st)), **_errors(x, ref, pr.n_out)}}
    # the OSQP peer on QEMU
    g = work / "osqp"
    g.mkdir(parents=True, exist_ok=True)
    peer.generate(pr.P, pr.A, q[0], l[0], u[0], g)
    pmem = _size_image(g, peer.build_image, q, l, u)
    target.write_instances(g, q, l, u, np.zeros_like(q), 1e30)
    pelf = peer.build_image(g)
    pr_run = target.run_qemu(pelf, timeout=600)
    pst, px, pins = pr_run.select("r")
    pframes = build.stack_usage(g, ("osqp_solve",))
    rows["osqp"] = {"instr_mean": float(pins.mean()), "instr_worst": float(pins.max()),
                    "flash": pmem["flash"], "ram": pmem["ram"], "stack": sum(pframes.values()),
                    "matches_host": None, "aeabi_d": build.check_no_double(pelf),
                    "status_nonzero": int(np.count_nonzero(pst != 1)), **_errors(px, ref, pr.n_out)}
    out["arm"] = rows
    out["ratio_instr_mean"] = rows["osqp"]["instr_mean"] / rows["cmqp"]["instr_mean"]
    out["ratio_instr_worst"] = rows["osqp"]["instr_worst"] / rows["cmqp"]["instr_worst"]
    out["qemu"] = target.run_image_cmd("app.elf")
    return out


def table(res: dict) -> str:
    """The result as a plain-text table."""
    lines = [f"problem {res['problem']} (n={res['n']}, m={res['m']}), {res['instances']} {res['source']} instances, "
             f"cmqp at most {res['iters']} iterations (mean {res['iters_mean']:.1f}, tol {res['tol']:g}), "
             f"rho {res['rho']}; host {res['host_us_per_solve']:.0f} us/solve, "
             f"host cmd err max {res['host']['cmd_err_max']:.2e}"]
    if isinstance(res.get("arm"), str):
        return "\n".join(lines + [res["arm"]])
    cols = ("instr_mean", "instr_worst", "flash", "ram", "stack", "cmd_err_median", "cmd_err_p95",
            "cmd_err_max", "x_err_max", "status_nonzero")
    lines.append(f"{'solver':8s}" + "".join(f"{c:>15s}" for c in cols))
    for name, row in res["arm"].items():
        cells = "".join(f"{row[c]:15.3e}" if isinstance(row[c], float) and "err" in c else f"{row[c]:15.0f}"
                        for c in cols)
        lines.append(f"{name:8s}{cells}")
    lines.append(f"OSQP / cmqp instructions: mean {res['ratio_instr_mean']:.1f}x, worst {res['ratio_instr_worst']:.1f}x;"
                 f" cmqp matches host: {res['arm']['cmqp']['matches_host']}; __aeabi_d*: "
                 f"cmqp {res['arm']['cmqp']['aeabi_d'] or 'none'}, osqp {res['arm']['osqp']['aeabi_d'] or 'none'}")
    return "\n".join(lines)


def main(problem: str, iters: int, n: int, json_path: str | None, workdir=None, recorded=None,
         tol: float = 0.0) -> int:
    res = run(problem, iters, n, workdir=workdir, recorded=recorded, tol=tol)
    print(table(res))
    if json_path:
        Path(json_path).write_text(json.dumps(res, indent=1))
        print(f"wrote {json_path}")
    return 0
