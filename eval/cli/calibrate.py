"""``catchme calibrate``: fit the simulator's free person parameters to the
thesis's outcome counts, on the open-space and focus protocols only.

The shipped calibration, ``eval/sim/calibration.toml``, is not this fit: its
people are fitted to the thesis's Vicon logs (``catchme fit-people``,
docs/calibration.md). This command is the outcome-count alternative; write
its result to a file of your own (``--write FILE``) and fly it with
``catchme sim --calibration FILE``.

Loss: the negative log-likelihood of the thesis's counts under the simulated
rates, each rate smoothed as (s + 0.5) / (n + 1) so that 0/n or n/n never
gives an infinite loss:

- focus, per radius: binomial of the thesis's k of 5 "kept focus";
- open-space: binomial of the thesis's 9 of 10 full 120 s flights; ties
  (e.g. no full flight anywhere) go to the larger simulated flight-time ratio.

The two parts share no parameter (the chaser's reaction and lunge distance act
in open-space only, the focus walker's lateral acceleration and reversal
interval in focus only), so
each is a small grid of its own. Runs use the harness's per-run seeds (common
random numbers across grid points). The chosen point is then confirmed with
``--confirm`` runs per cell on fresh run indices.

The fit is written only where ``--write FILE`` says; the packaged
``eval/sim/calibration.toml`` (which the harness uses) changes only when FILE is
that path.
"""
from __future__ import annotations

import argparse
import datetime
import itertools
import json
import sys
import time
from pathlib import Path

from catchme.eval.cli.helptext import plain
from catchme.eval.cli.validators import at_most, out_dir, out_file, positive_int, workers
from catchme.eval.errors import UserError

MASTER = 20230601
#: Grid per part: parameter -> candidate values.
GRID = {
    "open-space": {"chaser_reaction": (0.3, 0.8, 1.5), "chaser_commit_distance": (0.5, 1.0, 2.0)},
    "focus": {"circle_lateral_accel": (1.0, 1.5, 2.0), "circle_reversal_interval": (2.0, 4.0, 8.0)},
}


def thesis_counts() -> dict:
    """The thesis's counts the loss uses: protocol -> cell -> (successes, trials)."""
    from catchme.eval.harness import PROTOCOLS

    return {
        "open-space": {"default": (9, 10)},
        "focus": {c: (r.successes, r.trials) for c, r in PROTOCOLS["focus"].thesis.items()},
    }


def register(subparsers) -> None:
    """Add the ``calibrate`` subcommand."""
    p = subparsers.add_parser("calibrate", help="fit the simulator's free parameters (open-space, focus)",
                              description=plain(__doc__),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--runs", type=at_most(positive_int, 10000, "runs per candidate and cell"), default=10,
                   help="runs per cell and grid point, >= 1 (default %(default)s)")
    p.add_argument("--confirm", type=at_most(positive_int, 100000, "confirmation runs per cell"), default=40,
                   help="runs per cell to confirm the chosen point, >= 1 (default %(default)s)")
    p.add_argument("--workers", type=workers, default=2, help="worker processes, >= 1 (default 2)")
    p.add_argument("--write", metavar="FILE", type=out_file, default=None,
                   help="write the fitted calibration to FILE (`catchme sim --calibration FILE` flies "
                        "it); the packaged calibration the harness uses changes only if FILE is "
                        "its path, eval/sim/calibration.toml")
    p.add_argument("--out", type=out_dir, default=Path("out/calibration"),
                   help="directory for the fit table and figure (default out/calibration)")
    p.set_defaults(func=run)


def _episode(args):
    from catchme.eval.harness.simhook import outcome_from, policy_for, scenario_for
    from catchme.eval.sim import run_episode

    cell, vals, seed = args
    sc = scenario_for(cell, vals)
    tr = run_episode(sc, policy_for(cell), seed, log_frames=False)
    return bool(outcome_from(tr, cell)["success"]), tr.flight_time / sc.duration


def _rates(pool, pid, vals, runs, first=0):
    from catchme.eval.harness import PROTOCOLS
    from catchme.eval.harness.seeds import run_seed

    cells = PROTOCOLS[pid].make_cells()
    jobs = [(c, vals, run_seed(MASTER, c, i)) for c in cells for i in range(first, first + runs)]
    res = pool.map(_episode, jobs, chunksize=2)
    ok = [r[0] for r in res]
    ratio = sum(r[1] for r in res) / len(res)
    return {c.cell: int(sum(ok[j * runs:(j + 1) * runs])) for j, c in enumerate(cells)}, ratio


def nll(pid: str, successes: dict, runs: int) -> float:
    """Negative log-likelihood of the thesis's counts under the simulated rates."""
    from scipy.stats import binom

    total = 0.0
    for cell, (k, n) in thesis_counts()[pid].items():
        p = (successes[cell] + 0.5) / (runs + 1)
        total -= float(binom.logpmf(k, n, p))
    return total


def fit(runs: int, workers: int) -> dict:
    """Grid search per part; returns the grid results and the best point."""
    from multiprocessing import Pool

    out = {}
    with Pool(workers) as pool:
        for pid, grid in GRID.items():
            rows = []
            for combo in itertools.product(*grid.values()):
                vals = dict(zip(grid, combo))
                s, ratio = _rates(pool, pid, vals, runs)
                rows.append({"values": vals, "successes": s, "runs": runs, "loss": nll(pid, s, runs),
                             "time_ratio": ratio})
                print(f"{pid} {vals} {s} ratio {ratio:.3f} loss {rows[-1]['loss']:.3f}",
                      file=sys.stderr, flush=True)
            out[pid] = {"grid": rows, "best": min(rows, key=lambda r: (round(r["loss"], 9), -r["time_ratio"]))}
    return out


def confirm(best: dict, runs: int, first: int, workers: int) -> dict:
    """Success counts and loss at each part's chosen point, on run indices from ``first``."""
    from multiprocessing import Pool

    with Pool(workers) as pool:
        res = {}
        for pid, b in best.items():
            s, ratio = _rates(pool, pid, b["values"], runs, first)
            res[pid] = {"successes": s, "runs": runs, "loss": nll(pid, s, runs), "time_ratio": ratio}
    return res


def write_toml(vals: dict, prov: dict, path) -> None:
    """Write a calibration file (eval/sim/calibration.toml's format) to ``path``.

    Parameters
    ----------
    vals : dict
        Calibrated values (checked by :func:`catchme.eval.sim.calibration.check` first).
    prov : dict
        Provenance: JSON-representable scalars.
    path : str or pathlib.Path
        Where to write; there is no default, so the packaged file is
        written only when named.
    """
    from catchme.eval.sim import calibration as cal

    cal.check({"values": vals}, "fitted calibration")
    lines = ["# Simulator parameters that neither physics nor the recordings fix, fitted on",
             "# the open-space and focus protocols only (docs/calibration.md); every other",
             "# protocol is out-of-sample. Written by `catchme calibrate --write FILE`.", "[values]"]
    lines += [f"{k} = {float(v)!r}  # {cal.PARAMETERS[k]}" for k, v in vals.items()]
    lines += ["", "[provenance]"] + [f"{k} = {json.dumps(v)}" for k, v in prov.items()]
    Path(path).write_text("\n".join(lines) + "\n")


def run(args) -> int:
    t0 = time.perf_counter()
    res = fit(args.runs, args.workers)
    best = {pid: r["best"] for pid, r in res.items()}
    conf = confirm(best, args.confirm, args.runs, args.workers)
    vals = {k: v for b in best.values() for k, v in b["values"].items()}
    wall = time.perf_counter() - t0
    prov = {
        "command": "catchme " + " ".join(sys.argv[1:]),
        "date": datetime.date.today().isoformat(), "master_seed": MASTER,
        "grid_runs_per_cell": args.runs, "confirm_runs_per_cell": args.confirm,
        "loss": "binomial NLL of the thesis counts, rates (s+0.5)/(n+1)",
        "loss_grid": round(sum(b["loss"] for b in best.values()), 4),
        "loss_confirm": round(sum(c["loss"] for c in conf.values()), 4),
        "wall_time_s": round(wall, 1),
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fit.json").write_text(json.dumps({"grid": res, "confirm": conf, "values": vals,
                                              "provenance": prov}, indent=1))
    _figure(res, conf, out / "fit.png")
    (out / "fit.md").write_text(table(json.loads((out / "fit.json").read_text())))
    if args.write:
        try:
            Path(args.write).parent.mkdir(parents=True, exist_ok=True)
            write_toml(vals, prov, args.write)
        except OSError as e:
            raise UserError(f"cannot write {args.write}: {e.strerror}; the fit is in {out}/fit.json") from None
        print(f"wrote {args.write}", file=sys.stderr)
    print(json.dumps({"values": vals, "confirm": conf, "provenance": prov}, indent=1))
    return 0


def _figure(res, conf, path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    for row in res["open-space"]["grid"]:
        v = row["values"]
        c = {0.5: "C0", 1.0: "C1", 2.0: "C2"}.get(v["chaser_commit_distance"], "C3")
        a.scatter(v["chaser_reaction"], row["successes"]["default"] / row["runs"], marker="o", color=c)
        a.scatter(v["chaser_reaction"], row["time_ratio"], marker="x", color=c)
    a.axhline(0.9, color="k", ls="--", label="thesis: 9/10 full flights (o)")
    a.axhline(0.975, color="r", ls=":", label="thesis: flight-time ratio 97.5 % (x)")
    a.set(xlabel="chaser reaction (s)", ylim=(-0.03, 1.03), ylabel="simulated share",
          title="open-space (lunge 0.5 / 1 / 2 m: blue / orange / green)")
    a.legend(fontsize=8)
    thesis = thesis_counts()
    radii = list(thesis["focus"])
    rs = [float(c[1:]) for c in radii]
    for row in res["focus"]["grid"]:
        v = row["values"]
        b.plot(rs, [row["successes"][c] / row["runs"] for c in radii], "o-", alpha=0.35, lw=0.8,
               label=f"a {v['circle_lateral_accel']:g}, rev {v['circle_reversal_interval']:g} s")
    c = conf["focus"]
    b.plot(rs, [c["successes"][x] / c["runs"] for x in radii], "k^-", lw=2, label=f"chosen, {c['runs']} runs")
    b.plot(rs, [thesis["focus"][x][0] / 5 for x in radii], "r*", ms=12, label="thesis (of 5)")
    b.set(xlabel="circle radius (m)", ylabel="kept focus", title="focus")
    b.legend(fontsize=5, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(fit: dict) -> str:
    """Markdown tables of a ``fit.json``: every grid point, then the confirmation."""
    lines = []
    for pid, part in fit["grid"].items():
        keys = list(part["grid"][0]["values"])
        cells = list(part["grid"][0]["successes"])
        lines += [f"### {pid}", "", "| " + " | ".join(keys + [f"{c} kept/full" for c in cells])
                  + " | flight-time ratio | loss |", "|" + "---|" * (len(keys) + len(cells) + 2)]
        for r in part["grid"]:
            mark = " **(chosen)**" if r["values"] == part["best"]["values"] else ""
            lines.append("| " + " | ".join(f"{r['values'][k]:g}" for k in keys) + " | "
                         + " | ".join(f"{r['successes'][c]}/{r['runs']}" for c in cells)
                         + f" | {r['time_ratio']:.3f} | {r['loss']:.2f}{mark} |")
        c = fit["confirm"][pid]
        lines += ["", f"Confirmation at the chosen point, {c['runs']} fresh runs per cell: "
                  + ", ".join(f"{k} {v}/{c['runs']}" for k, v in c["successes"].items())
                  + f"; flight-time ratio {c['time_ratio']:.3f}; loss {c['loss']:.2f}.", ""]
    return "\n".join(lines) + "\n"
