"""The thesis drone's frame latency, fitted on one group of its avoidance
runs and checked on the other.

The simulator delivers each frame ``latency`` after the scene it saw
(``Scenario.latency_range``, drawn per run; the shipped 0.07-0.10 s is the
stamp delay fitted on the matrix-tof recordings, a different drone whose
frames were stamped on the recording clock). The thesis's C app reads its
four sensors on board and runs the pipeline when all four have a new
frame, so its delay need not be the recorder's. This study flies the
avoidance replays (:mod:`catchme.eval.studies.flight_replay`: the recorded
helmet, the drone where and how it hovered, the heuristic as flown) at
fixed latencies and measures, per group, the median signed reaction error
(simulated minus recorded reaction distance, m: negative = the simulated
drone reacts with the person nearer). Each group's fit is the latency at
which that median crosses zero (linear between grid points); the other
group is the check.

``python -m catchme.eval.studies.latency_fit --seeds 0,1,2`` (about 3 min).
"""
from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

#: Latencies flown (s).
GRID = (0.02, 0.035, 0.05, 0.065, 0.085, 0.10)


def with_latency(text: str, latency: float) -> str:
    """A replay scenario's text with its frame latency fixed at ``latency`` s."""
    if "[randomise]" in text:
        raise ValueError("the scenario already has a [randomise] table")
    return text.rstrip("\n") + f"\n\n[randomise]\nlatency = {latency:g}\n"


def signed_errors(latencies, seeds, root=None) -> tuple[dict, dict, dict]:
    """``({group: {latency: [signed reaction errors over runs and seeds]}},
    {group: {latency: (simulated crashes, flights)}}, {group: (recorded
    crashes, runs)})``."""
    from catchme.eval.data import flights
    from catchme.eval.sim import load, run_episode
    from catchme.eval.studies import flight_replay as fr
    from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant

    names = [n for n in flights.list_runs(root) if flights.group_of(n) in fr.GROUPS]
    prepared = {n: fr.prepare(flights.load_run(n, root), math.radians(flights.YAW_OFFSET_DEG)) for n in names}
    rect = fr.room(prepared.values())
    folder = Path(tempfile.mkdtemp(prefix="catchme-latency-"))
    base = {n: fr.write_run(prepared[n], rect, folder).read_text() for n in names}
    recorded = {n: fr.recorded_metrics(prepared[n]) for n in names}
    out: dict = {g: {float(L): [] for L in latencies} for g in fr.GROUPS}
    crashes: dict = {g: {float(L): [0, 0] for L in latencies} for g in fr.GROUPS}
    rec_crashes = {g: (sum(bool(recorded[n]["crashed"]) for n in names if prepared[n].group == g),
                       sum(prepared[n].group == g for n in names)) for g in fr.GROUPS}
    for L in latencies:
        for n in names:
            path = folder / f"{n}-lat.toml"
            path.write_text(with_latency(base[n], L))
            sc = load(path)
            rec = recorded[n]["reaction_distance"]
            for seed in seeds:
                pol = HeuristicPolicy(HeuristicSettings.as_flown(), Variant("avoid"))
                sim = fr.simulated_metrics(run_episode(sc, pol, seed, log_frames=False), prepared[n])
                g = prepared[n].group
                if rec is not None and sim["reaction_distance"] is not None:
                    out[g][float(L)].append(sim["reaction_distance"] - rec)
                crashes[g][float(L)][0] += bool(sim["crashed"])
                crashes[g][float(L)][1] += 1
    return out, crashes, rec_crashes


def zero_crossing(latencies, medians) -> float | None:
    """The latency at which the median signed error crosses zero (linear
    between grid points, the first crossing from the shortest); None when it
    does not cross on the grid."""
    L, m = np.asarray(latencies, float), np.asarray(medians, float)
    for i in range(len(L) - 1):
        if m[i] == 0.0:
            return float(L[i])
        if m[i] * m[i + 1] < 0.0:
            return float(L[i] + (L[i + 1] - L[i]) * m[i] / (m[i] - m[i + 1]))
    return float(L[-1]) if m[-1] == 0.0 else None


def fit_table(errs, crashes=None, recorded=None) -> tuple[list[str], dict]:
    """Markdown: the median signed error (and, given ``crashes``, the
    simulated crashes) per group and latency, each group's fit, and the other
    group's error at it."""
    groups = list(errs)
    lat = sorted(next(iter(errs.values())))
    med = {g: [float(np.median(errs[g][L])) if errs[g][L] else math.nan for L in lat] for g in groups}
    head = [f"{g}: median signed error (m)" for g in groups]
    if crashes:
        head += [f"{g}: simulated crashes" + (f" (recorded {recorded[g][0]} of {recorded[g][1]})" if recorded else "")
                 for g in groups]
    lines = ["| latency (s) | " + " | ".join(head) + " |", "|---|" + "---|" * len(head)]
    for i, L in enumerate(lat):
        cells = [f"{med[g][i]:+.3f}" for g in groups]
        if crashes:
            cells += [f"{crashes[g][L][0]} of {crashes[g][L][1]}" for g in groups]
        lines.append(f"| {L:g} | " + " | ".join(cells) + " |")
    fits = {g: zero_crossing(lat, med[g]) for g in groups}
    lines += ["", "| fitted on | latency (s) | in sample: median signed error (m) | held out | "
                  "held out: median signed error (m) |", "|---|---|---|---|---|"]
    for g in groups:
        f = fits[g]
        for h in groups:
            if h == g:
                continue
            if f is None:
                lines.append(f"| {g} | no zero crossing on the grid | - | {h} | not measured |")
                continue
            at = lambda grp: float(np.interp(f, lat, med[grp]))  # noqa: E731
            lines.append(f"| {g} | {f:.3f} | {at(g):+.3f} | {h} | {at(h):+.3f} |")
    return lines, fits


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated seeds per run")
    ap.add_argument("--latencies", default=",".join(f"{x:g}" for x in GRID), help="comma-separated latencies (s)")
    a = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",")]
        lat = sorted(float(x) for x in a.latencies.split(","))
    except ValueError:
        ap.error("--seeds takes comma-separated integers, --latencies comma-separated numbers")
    if len(lat) < 2 or lat[0] < 0:
        ap.error("--latencies needs at least two values, none negative")
    from catchme.eval.data import flights

    if flights.data_root() is None:
        ap.error("the thesis's Vicon logs are absent (shared/data/thesis-flights or CATCHME_SHARED)")
    lines, _ = fit_table(*signed_errors(lat, seeds))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
