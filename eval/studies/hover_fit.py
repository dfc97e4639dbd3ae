"""The hover's wander before a person comes, fitted to the thesis's Vicon logs.

A Crazyflie told to hold still does not: its velocity estimate has a slowly
changing bias and the velocity loop jitters, so its position wanders. The
thesis's logs show it on every run before the person comes within
:data:`NEAR` m (:func:`check` gives each run's displacement).

Model, per world axis, independent: the drone's velocity is the flight
model's plus a drift ``b``, an Ornstein-Uhlenbeck process of sd ``drift_sd``
and time constant ``drift_tau`` (the velocity estimate's slowly changing
bias: the velocity loop holds the estimate, not the true velocity, at zero);
the Vicon position carries white noise of sd ``vicon_sd``. The fit is the
exact Gaussian likelihood of the position increments on a :data:`DT` grid
(the increment covariance of an integrated OU process is closed-form,
:func:`increment_cov`), summed over the fit group's runs and both axes,
maximised over the three parameters' logs.

Out of sample: for each run of the other groups, the model's distribution of
the hover's displacement over that run's own window (start to the person at
:data:`NEAR` m) gives the recorded displacement a probability integral
transform (PIT); the PITs of a faithful model are uniform (a KS test), and
the median predicted displacement is set beside the recorded one. A leave-
one-group-out table fits each group in turn and checks the rest.

``python -m catchme.eval.studies.hover_fit --out docs/hover-fit`` writes
``hover.json`` and ``hover.png``; the flight model's defaults
(:class:`catchme.eval.sim.flight.FlightParams`) are the avoid-stop fit.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy import optimize, stats

#: Resampling interval (s): Vicon's samples are interpolated onto this grid, never across a gap.
DT = 0.05
#: The person is near (m, horizontal): the hover window ends here (catchme.eval.data.flights.NEAR).
NEAR = 2.0
#: Skipped at the start of each log (s): the first samples may still carry the take-off.
SKIP = 0.3
#: Shortest stretch used (s).
MIN_SPAN = 1.0
#: The group the shipped defaults are fitted on.
FIT_GROUP = "avoid-stop"
#: Groups whose pre-person stretch is a hover (zero velocity setpoint; yawing in focus and chase).
GROUPS = ("avoid-stop", "avoid-through", "focus", "chase", "maze")
PARAMS = ("drift_sd", "drift_tau", "vicon_sd")


def hover_stretches(flight, dt: float = DT) -> list[np.ndarray]:
    """The drone's horizontal positions (m, ``(n, 2)`` each) on a ``dt`` grid from
    the log's start (+ :data:`SKIP`, airborne) to the person first within
    :data:`NEAR` m, split at tracking gaps; stretches shorter than :data:`MIN_SPAN`
    are dropped. Empty when the helmet never comes near."""
    d, h = flight.drone, flight.helmet
    if h is None or d.t.size < 2:
        return []
    g = np.arange(d.t[0] + SKIP, d.t[-1], dt)
    dp, hp = d.at(g), flight.helmet_at(g)
    dist = np.hypot(dp[:, 0] - hp[:, 0], dp[:, 1] - hp[:, 1])
    near = np.flatnonzero(dist < NEAR)
    if not near.size:
        return []
    air = np.flatnonzero(dp[:, 2] > 0.5)
    if not air.size or air[0] >= near[0]:
        return []
    p = dp[air[0]:near[0]]
    ok = np.isfinite(p).all(axis=1)
    out, k = [], 0
    while k < ok.size:
        if not ok[k]:
            k += 1
            continue
        e = k
        while e < ok.size and ok[e]:
            e += 1
        if (e - k - 1) * dt >= MIN_SPAN:
            out.append(p[k:e, :2])
        k = e
    return out


def _ou_increment_cov(n: int, sd: float, tau: float, dt: float) -> np.ndarray:
    """Covariance (n x n) of the increments over ``dt`` of the integral of an OU
    velocity of sd ``sd`` and time constant ``tau``."""
    a = dt / tau
    c0 = 2 * sd * sd * tau * tau * (a - 1 + math.exp(-a))
    c1 = sd * sd * tau * tau * (1 - math.exp(-a)) ** 2
    lags = np.abs(np.subtract.outer(np.arange(n), np.arange(n)))
    cov = c1 * np.exp(-(np.maximum(lags, 1) - 1) * a)
    cov[lags == 0] = c0
    return cov


def increment_cov(n: int, p: dict, dt: float = DT) -> np.ndarray:
    """Covariance of ``n`` position increments of one axis under parameters ``p``
    (the module docstring's model, Vicon noise included)."""
    cov = _ou_increment_cov(n, p["drift_sd"], p["drift_tau"], dt)
    v = p["vicon_sd"] ** 2
    cov += np.diag(np.full(n, 2 * v)) - v * (np.eye(n, k=1) + np.eye(n, k=-1))
    return cov


def displacement_var(T: float, p: dict) -> float:
    """Variance (m^2) of one axis's displacement over ``T`` s (Vicon noise at both ends)."""
    var = 2 * p["vicon_sd"] ** 2
    sd, tau = p["drift_sd"], p["drift_tau"]
    return var + 2 * sd * sd * tau * tau * (T / tau - 1 + math.exp(-T / tau))


def _unpack(x) -> dict:
    return dict(zip(PARAMS, map(float, np.exp(x))))


def neg_loglik(p: dict, stretches, dt: float = DT) -> float:
    """Minus the log-likelihood of all stretches' increments (both axes)."""
    total, cache = 0.0, {}
    for s in stretches:
        z = np.diff(s, axis=0)
        n = z.shape[0]
        if n not in cache:
            cov = increment_cov(n, p, dt)
            c = np.linalg.cholesky(cov)
            cache[n] = (c, 2 * np.log(np.diag(c)).sum())
        c, logdet = cache[n]
        w = np.linalg.solve(c, z)
        total += 0.5 * (float((w * w).sum()) + 2 * logdet + 2 * n * math.log(2 * math.pi))
    return total


def fit(stretches, dt: float = DT) -> dict:
    """Maximum-likelihood parameters (:data:`PARAMS`) on ``stretches``."""
    x0 = np.log([0.02, 3.0, 0.0005])

    def f(x):
        try:
            return neg_loglik(_unpack(x), stretches, dt)
        except np.linalg.LinAlgError:
            return 1e12

    best = optimize.minimize(f, x0, method="Nelder-Mead",
                             options={"maxiter": 4000, "xatol": 1e-4, "fatol": 1e-4})
    p = _unpack(best.x)
    return {k: float(v) for k, v in p.items()}


def window(stretches, dt: float = DT) -> tuple[float, float]:
    """The recorded hover's displacement (m) and span (s) of the longest stretch."""
    s = max(stretches, key=len)
    return float(np.hypot(*(s[-1] - s[0]))), (len(s) - 1) * dt


def check(p: dict, runs: dict) -> dict:
    """Out-of-sample check of ``p`` on ``runs`` (name -> stretches): per run the
    recorded displacement, the model's median and the PIT; a KS test of the PITs."""
    rows = []
    for name, st in sorted(runs.items()):
        disp, span = window(st)
        sig = math.sqrt(displacement_var(span, p))
        # 2-D displacement of two independent equal Gaussians: Rayleigh
        pit = 1 - math.exp(-disp * disp / (2 * sig * sig))
        rows.append({"run": name, "span": span, "recorded": disp,
                     "predicted_median": sig * math.sqrt(2 * math.log(2)), "pit": pit})
    pits = [r["pit"] for r in rows]
    ks = stats.kstest(pits, "uniform") if pits else None
    return {"runs": rows, "ks_p": None if ks is None else float(ks.pvalue),
            "recorded_median": float(np.median([r["recorded"] for r in rows])) if rows else None,
            "predicted_median": float(np.median([r["predicted_median"] for r in rows])) if rows else None,
            "pit_mean": float(np.mean(pits)) if pits else None}


def load(root=None) -> dict:
    """Group -> run -> hover stretches, from the thesis's Vicon logs."""
    from catchme.eval.data import flights as F
    out = {g: {} for g in GROUPS}
    for name in F.list_runs(root):
        g = F.group_of(name)
        if g not in out:
            continue
        st = hover_stretches(F.load_run(name, root))
        if st:
            out[g][name] = st
    return out


def study(root=None) -> dict:
    """The fit on :data:`FIT_GROUP`, its checks on the other groups, and the
    leave-one-group-out table (each group fitted, the rest checked)."""
    groups = load(root)
    result = {"fit_group": FIT_GROUP, "dt": DT, "near": NEAR, "groups": {g: sorted(r) for g, r in groups.items()}}
    logo = []
    for g in GROUPS:
        if len(groups[g]) < 2:
            continue
        p = fit([s for st in groups[g].values() for s in st])
        others = {n: st for h, runs in groups.items() if h != g for n, st in runs.items()}
        held = {h: check(p, runs) for h, runs in groups.items() if h != g and runs}
        logo.append({"fit_on": g, "params": p, "in_sample": check(p, groups[g]),
                     "out_of_sample": check(p, others), "per_group": held})
        if g == FIT_GROUP:
            result["params"] = p
    result["leave_one_group_out"] = logo
    return result


def table(result: dict) -> str:
    """The leave-one-group-out table (Markdown)."""
    lines = ["| fitted on | drift sd (m/s), tau (s) | Vicon noise (mm) | in sample: recorded / predicted median (m), KS p "
             "| out of sample: recorded / predicted median (m), KS p |", "|---|---|---|---|---|"]
    for r in result["leave_one_group_out"]:
        p, i, o = r["params"], r["in_sample"], r["out_of_sample"]
        lines.append(f"| {r['fit_on']} ({len(i['runs'])} runs) | {p['drift_sd']:.4f}, {p['drift_tau']:.1f} | "
                     f"{1000 * p['vicon_sd']:.2f} | {i['recorded_median']:.3f} / "
                     f"{i['predicted_median']:.3f}, {i['ks_p']:.2f} | {o['recorded_median']:.3f} / "
                     f"{o['predicted_median']:.3f}, {o['ks_p']:.2f} ({len(o['runs'])} runs) |")
    return "\n".join(lines)


def plot(result: dict, path: Path) -> None:
    """Recorded against predicted median displacement, per run, for the shipped fit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = next(x for x in result["leave_one_group_out"] if x["fit_on"] == FIT_GROUP)
    fig, ax = plt.subplots(figsize=(5, 4))
    for label, rows, m in (("fitted on (" + FIT_GROUP + ")", r["in_sample"]["runs"], "o"),
                           ("held out", r["out_of_sample"]["runs"], "s")):
        ax.scatter([x["span"] for x in rows], [x["recorded"] for x in rows], marker=m, label=label)
    span = np.linspace(1, max(x["span"] for x in r["out_of_sample"]["runs"]) + 1, 100)
    med = [math.sqrt(displacement_var(T, r["params"])) * math.sqrt(2 * math.log(2)) for T in span]
    p90 = [math.sqrt(displacement_var(T, r["params"])) * math.sqrt(-2 * math.log(0.1)) for T in span]
    ax.plot(span, med, "k-", label="model median")
    ax.plot(span, p90, "k--", label="model 90 %")
    ax.set_xlabel("hover before the person (s)")
    ax.set_ylabel("hover displacement (m)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write hover.json and hover.png here")
    a = ap.parse_args(argv)
    res = study()
    print(table(res))
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "hover.json").write_text(json.dumps(res, indent=1) + "\n")
        plot(res, a.out / "hover.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
