"""Validate the simulator's sensor and flight models on the real recordings.

Prints, as Markdown, every figure of the validation section of
docs/simulator.md: the frame-stamp delay, per-distance bias / spread /
valid fraction on the recorded panel, the fitted noise and validity
parameters with residuals, the simulated sensor on the same geometry,
depth vs slant, and the flight-model comparison. Deterministic; about 10 s.

Usage: python scripts/validate_sensor.py
"""
from __future__ import annotations

import sys

import numpy as np


def main() -> int:
    from policy.recordings import data_root, list_runs, load_run

    from eval.sim import validate as v
    from eval.sim.sensor import SensorParams, corrupt

    if data_root() is None:
        print("recordings not found (../shared/data/matrix-tof-flights or $CATCHME_DATA)")
        return 1
    recs = [load_run(n) for n in v.APPROACH_RUNS]
    delay, spreads = v.fit_delay(recs)
    print(f"## Frame stamp delay\nbest delay {delay:.3f} s (grid 0-0.2 s, 5 ms); "
          f"MAD of reading - depth: {spreads[0]:.4f} m at 0 s, {spreads.min():.4f} m at best")
    z = v.panel_zones(recs, delay)
    rows = v.distance_table(z)
    (a, b), rms_n = v.fit_noise(rows)
    val, rms_v = v.fit_validity(rows)
    # The simulated sensor on the same predicted distances, with the model's defaults.
    sp = SensorParams()
    lim = np.full(z.depth.shape, val["limit"])
    sim = corrupt(z.depth, lim, sp, np.random.default_rng(0))
    simz = v.PanelZones(sim, z.depth, z.slant, z.col, z.run)
    srows = v.distance_table(simz)
    print(f"\n## Panel zones: {len(z.depth)} zones in {len(recs)} runs ({', '.join(v.APPROACH_RUNS)})")
    print("| depth bin (m) | zones | valid | sim valid | bias (m) | sigma (m) | sim sigma (m) | outliers |")
    print("|---|---|---|---|---|---|---|---|")
    for r, s in zip(rows, srows):
        print(f"| {r['lo']:.2f}-{r['hi']:.2f} | {r['n']} | {r['valid']:.3f} | {s['valid']:.3f} | "
              f"{r['bias']:+.4f} | {r['sigma']:.4f} | {s['sigma']:.4f} | {r['outliers']:.3f} |")
    print(f"\n## Fits\nnoise: sigma = {a:.4f} m + {b:.4f} * d (weighted RMS residual {rms_n:.4f} m)")
    print("validity: " + ", ".join(f"{k} {x:.3f}" for k, x in val.items())
          + f" (weighted RMS residual of the valid fraction {rms_v:.3f})")
    valid = np.isfinite(z.reading)
    print(f"longest valid panel reading: {np.nanmax(z.reading):.2f} m; "
          f"valid fraction beyond 3.0 m depth: {valid[z.depth > 3.0].mean():.3f} "
          f"({(z.depth > 3.0).sum()} zones)")
    print(f"implied panel reflectance at range_white {sp.range_white} m: "
          f"{0.88 * (val['limit'] / sp.range_white) ** 2:.2f}")
    m = v.mode_comparison(z)
    print(f"\n## Depth vs slant (edge columns 0, 1, 6, 7; {m['n']} valid zones under 1.5 m)")
    for mode in ("depth", "slant"):
        print(f"{mode}: median offset {m[mode][0]:+.4f} m, MAD {m[mode][1]:.4f} m")
    print(f"\n## Floor in the low rows (drone 0.25-0.5 m high, panel > 2.5 m ahead; "
          f"zones reading under 1.5 m)")
    print("| row | frames | fraction of zones under 1.5 m | measured median (m) | model median (m) |")
    print("|---|---|---|---|---|")
    for r in v.floor_rows(recs, delay):
        if r["near_fraction"] > 0.01:
            print(f"| {r['row']} | {r['frames']} | {r['near_fraction']:.3f} | {r['measured']:.3f} | "
                  f"{r['predicted']:.3f} |")
    pc = v.person_counts(load_run("O16"))
    print(f"\n## A person in front (O16; drone hovering at {pc[0]['height']:.2f} m): "
          "zones of rows 1-5 under 2.7 m")
    print("| person distance (m) | frames | recorded mean | model mean |")
    print("|---|---|---|---|")
    for r in pc:
        print(f"| {r['lo']:.2f}-{r['hi']:.2f} | {r['frames']} | {r['measured']:.1f} | {r['model']:.1f} |")
    f_all = v.flight_facts([load_run(n) for n in list_runs()])
    ms = v.model_step(0.75)
    print("\n## Flight (all runs, onboard estimates, airborne)")
    for k, x in f_all.items():
        print(f"- {k}: {np.round(x, 3).tolist() if isinstance(x, tuple) else round(x, 3)}")
    ys = v.yaw_steps([load_run("R0"), load_run("R1")])
    print(f"yaw-rate steps from rest (R0, R1): {ys['steps']}, plateau median {ys['plateau_median']:.1f} deg/s, "
          f"10-90 rise median {ys['rise_10_90_median']:.3f} s; model {ys['model_rise_10_90']:.3f} s")
    print("model 0.75 m/s step (defaults): " + ", ".join(f"{k} {x:.3f}" for k, x in ms.items()))
    lo = v.model_step(0.75, _with(tau_att=0.11))
    hi = v.model_step(0.75, _with(tau_att=0.21))
    print(f"model rise 10-90 over the tau_att range 0.11-0.21 s: {lo['rise_10_90']:.3f}-{hi['rise_10_90']:.3f} s")
    return 0


def _with(**kw):
    from dataclasses import replace

    from eval.sim.flight import FlightParams
    return replace(FlightParams(), **kw)


if __name__ == "__main__":
    sys.exit(main())
