"""Leave one group out: each people fit made on one group of the thesis's
flights and checked on the other (issue 21, point 5).

The people fits of :mod:`catchme.eval.studies.people_fit` are made per group
(the approach walker on avoid-stop and on avoid-through, the focus walker on
yaw1 and yaw2 pooled). Here each is made on one group only and its simulated
walker's statistics are set beside the real ones of the group it did not see:

- approach walker: fitted on avoid-stop, checked on avoid-through, and back
  (the check flies the fitted walker at each checked run's peak speed, in the
  checked group's geometry: a through walker walks on to the wall);
- focus walker: fitted on yaw1, checked on yaw2, and back.

Each row gives the real value of the checked group, the simulated one, and
the same for the group the fit was made on (in-sample), so a fit that holds
only in-sample shows as such. The chaser is not here: its fit flies the
policy in the loop (minutes per candidate) and has one open-space and one
maze log to fit on.

Run ``python -m catchme.eval.studies.group_holdout``.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

APPROACH_KEYS = ("s_peak", "brake_time")  # ramp_time: the simulated walker is seen at speed from 3 m
FOCUS_KEYS = ("speed_median", "dist_sd_frac", "dist_tau", "reversal_interval", "start_offset")
GROUPS = {"stop": "avoid-stop", "through": "avoid-through"}


def approach_options(runs: list[dict], group: str) -> dict:
    """The approach walker's options from one group's run statistics, by the
    rule of :func:`catchme.eval.studies.people_fit.fit_approach` (medians)."""
    from catchme.eval.studies.people_fit import _median

    o = {"ramp_time": round(_median(runs, "ramp_time"), 2),
         "peak_margin": round(-_median(runs, "s_peak"), 2),
         "brake_time": round(_median(runs, "brake_time"), 2)}
    if group == "stop":
        o["stop_offset"] = round(_median(runs, "stop_offset"), 2)
    return o


def approach_rows(stats: dict) -> list[dict]:
    """Rows for both directions; ``stats``: run name -> (group, approach_stats)."""
    from catchme.eval.studies.people_fit import _median, simulate_approach

    by = {g: [s for gg, s in stats.values() if gg == g] for g in GROUPS}
    rows = []
    for fit_g, check_g in (("stop", "through"), ("through", "stop")):
        opts = approach_options(by[fit_g], fit_g)
        for label, g in (("in-sample", fit_g), ("out-of-sample", check_g)):
            sims = [simulate_approach(opts, s["peak"], g == "through") for s in by[g]]
            for k in APPROACH_KEYS:
                rows.append({"fit": GROUPS[fit_g], "checked": GROUPS[g], "sample": label, "statistic": k,
                             "real": _median(by[g], k), "simulated": _median(sims, k)})
    return rows


def focus_rows(flights) -> list[dict]:
    """Rows for yaw1 -> yaw2 and back (each fit on one log)."""
    from catchme.eval.studies.people_fit import FOCUS_SEEDS, circle_stats, fit_focus, simulate_circle, track_of

    by = {f.name: f for f in flights}
    if len(by) != 2:
        raise ValueError(f"group_holdout: the focus check needs two logs, got {sorted(by)}")
    rows = []
    for fit_n in sorted(by):
        (check_n,) = [n for n in by if n != fit_n]
        res = fit_focus([by[fit_n]])
        real_check = circle_stats([track_of(by[check_n])])
        # The walker at the checked log's own mean radius: the radius is the cell's variable.
        sim_check = circle_stats(simulate_circle({**res["options"], "circle_radius": round(real_check["dist_mean"], 2),
                                                  "angle_deg": (0.0, 360.0)}, FOCUS_SEEDS))
        for label, n, real, sim in (("in-sample", fit_n, res["pooled"], res["fit"]),
                                    ("out-of-sample", check_n, real_check, sim_check)):
            for k in FOCUS_KEYS:
                rows.append({"fit": fit_n, "checked": n, "sample": label, "statistic": k,
                             "real": real[k], "simulated": sim[k]})
    return rows


def rel_error(real: float, sim: float) -> float:
    """|sim - real| / |real| (NaN when either is missing or real is 0)."""
    if not (math.isfinite(real) and math.isfinite(sim)) or real == 0:
        return math.nan
    return abs(sim - real) / abs(real)


def markdown(rows) -> str:
    out = ["| fit on | checked on | sample | statistic | real | simulated | relative error |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        e = rel_error(r["real"], r["simulated"])
        out.append(f"| {r['fit']} | {r['checked']} | {r['sample']} | {r['statistic']} | {r['real']:.2f} | "
                   f"{r['simulated']:.2f} | {'-' if math.isnan(e) else f'{e:.0%}'} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.group_holdout",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=None, help="the thesis-flights folder (default: the shared data)")
    ap.add_argument("--no-focus", action="store_true", help="skip the focus walker (its grid fit takes minutes)")
    args = ap.parse_args(argv)
    from catchme.eval.data import flights as F
    from catchme.eval.studies import people_fit as pf

    try:
        stats = {}
        for n in pf.STOP_RUNS + pf.THROUGH_RUNS:
            f = F.load_run(n, args.data)
            stats[n] = ("through" if n.startswith("approachThrough") else "stop", pf.flight_approach_stats(f))
        rows = approach_rows(stats)
        if not args.no_focus:
            rows += focus_rows([F.load_run(n, args.data) for n in ("yaw1", "yaw2")])
    except (OSError, ValueError) as e:
        print(f"group_holdout: {e}", file=sys.stderr)
        return 2
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
