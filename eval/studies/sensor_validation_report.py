"""The sensor and flight validation on the real recordings, as Markdown: every
figure of the validation section of docs/simulator.md.

``catchme recordings validate-sensor [--data DIR] [--approach RUNS]
[--rotate RUNS] [--person RUNS]`` prints it (:func:`report`): the
frame-stamp delay, per-distance bias / spread / valid fraction on the recorded
panel, the pure sensor noise of a still drone, the panel spread against the
range rate (sensor noise vs timing error), the fitted noise and validity
parameters with residuals, the simulated
sensor on the same geometry, depth vs slant, the floor rows, a person in front,
and the flight-model comparison. Deterministic; about 10 s.
"""
from __future__ import annotations

import numpy as np


def _with(**kw):
    from dataclasses import replace

    from catchme.eval.sim.flight import FlightParams
    return replace(FlightParams(), **kw)


def report(runs, out=print) -> int:
    """Print the validation for ``runs`` (an ``catchme.eval.data.recording_runs.Runs``).

    Sections whose role has no run say so and are skipped. Returns 0.
    """
    from catchme.eval.studies import sensor_validation as v
    from catchme.eval.sim.sensor import SensorParams, corrupt
    from catchme.eval.data.recordings import list_runs, load_run

    root = runs.root
    out(f"data: {root}; approach runs {', '.join(runs.approach) or '-'}; rotate runs "
        f"{', '.join(runs.rotate) or '-'}; person runs {', '.join(runs.person) or '-'}")
    if runs.approach:
        recs = [load_run(n, root) for n in runs.approach]
        delay, spreads = v.fit_delay(recs)
        out(f"## Frame stamp delay\nbest delay {delay:.3f} s (grid 0-0.2 s, 5 ms); "
            f"MAD of reading - depth: {spreads[0]:.4f} m at 0 s, {spreads.min():.4f} m at best")
        z = v.panel_zones(recs, delay)
        rows = v.distance_table(z)
        (a, b), rms_n = v.fit_noise(rows)
        val, rms_v = v.fit_validity(rows)
        tf = v.timing_fit(v.rate_table(z))
        still_recs = recs + [load_run(n, root) for n in runs.rotate]
        still = v.still_noise(still_recs)
        (sa, sb), rms_s = v.fit_still(still)
        # The simulated sensor on the same predicted distances, with the model's
        # defaults; "+ timing": the same, seen through the fitted timing error of
        # the comparison (the Vicon pose a frame is compared with), which the
        # simulator itself does not have (it renders from the exact capture pose).
        sp = SensorParams()
        lim = np.full(z.depth.shape, val["limit"])
        rng = np.random.default_rng(0)
        sim = corrupt(z.depth, lim, sp, rng)
        seen = z.depth + z.rate * tf["timing_sd"] * rng.standard_normal(z.depth.shape)
        simt = corrupt(seen, lim, sp, rng)
        srows = v.distance_table(v.PanelZones(sim, z.depth, z.slant, z.col, z.run))
        trows = v.distance_table(v.PanelZones(simt, z.depth, z.slant, z.col, z.run))
        out(f"\n## Panel zones: {len(z.depth)} zones in {len(recs)} runs ({', '.join(runs.approach)})")
        out("| depth bin (m) | zones | valid | sim valid | bias (m) | sigma (m) | sim sigma (m) "
            "| sim + timing sigma (m) | outliers |")
        out("|---|---|---|---|---|---|---|---|---|")
        for r, s, q in zip(rows, srows, trows):
            out(f"| {r['lo']:.2f}-{r['hi']:.2f} | {r['n']} | {r['valid']:.3f} | {s['valid']:.3f} | "
                f"{r['bias']:+.4f} | {r['sigma']:.4f} | {s['sigma']:.4f} | {q['sigma']:.4f} | "
                f"{r['outliers']:.3f} |")
        out(f"\n## Pure sensor noise: the same zone in consecutive frames, drone still "
            f"({', '.join(n.name for n in still_recs)}; Vicon speed < 0.02 m/s, yaw rate < 2 deg/s)")
        out("| reading (m) | where | zone pairs | sigma (m) | model (m) | switches > 0.1 m |")
        out("|---|---|---|---|---|---|")
        for r in still:
            if r["n"] >= 30:
                out(f"| {r['lo']:.2f}-{r['hi']:.2f} | {r['where']} | {r['n']} | {r['sigma']:.4f} | "
                    f"{sp.noise_abs + sp.noise_rel * r['mid']:.4f} | {r['far']:.3f} |")
        out("\n## Panel spread against the predicted range rate (depth 0.2-2.5 m)")
        out("| abs range rate (m/s) | zones | sigma (m) | noise + timing fit (m) | still-noise line (m) |")
        out("|---|---|---|---|---|")
        for r in v.rate_table(z, dist_bins=(0.2, 2.5)):
            fit = np.hypot(tf["noise_abs"] + tf["noise_rel"] * r["mid"], tf["timing_sd"] * r["rate_rms"])
            out(f"| {r['rlo']:.2f}-{r['rhi']:.2f} | {r['n']} | {r['sigma']:.4f} | {fit:.4f} | "
                f"{sa + sb * r['mid']:.4f} |")
        out(f"\n## Fits\nnoise, panel spread (sensor + pose + timing): sigma = {a:.4f} m + {b:.4f} * d "
            f"(weighted RMS residual {rms_n:.4f} m)")
        out(f"noise, still drone (the sensor alone): sigma = {sa:.4f} m + {sb:.4f} * d "
            f"(weighted RMS residual {rms_s:.4f} m); the defaults: {sp.noise_abs:.4f} m + {sp.noise_rel:.4f} * d")
        out(f"panel spread split (per depth x range-rate cell, sigma^2 = (a + b d)^2 + (s_t rate)^2): "
            f"a {tf['noise_abs']:.4f} m, b {tf['noise_rel']:.4f}, timing error s_t {tf['timing_sd']:.3f} s "
            f"(weighted RMS residual {tf['rms']:.4f} m)")
        out("validity: " + ", ".join(f"{k} {x:.3f}" for k, x in val.items())
            + f" (weighted RMS residual of the valid fraction {rms_v:.3f})")
        valid = np.isfinite(z.reading)
        out(f"longest valid panel reading: {np.nanmax(z.reading):.2f} m; "
            f"valid fraction beyond 3.0 m depth: {valid[z.depth > 3.0].mean():.3f} "
            f"({(z.depth > 3.0).sum()} zones)")
        out(f"implied panel reflectance at range_white {sp.range_white} m: "
            f"{0.88 * (val['limit'] / sp.range_white) ** 2:.2f}")
        m = v.mode_comparison(z)
        out(f"\n## Depth vs slant (edge columns 0, 1, 6, 7; {m['n']} valid zones under 1.5 m)")
        for mode in ("depth", "slant"):
            out(f"{mode}: median offset {m[mode][0]:+.4f} m, MAD {m[mode][1]:.4f} m")
        out("\n## Floor in the low rows (drone 0.25-0.5 m high, panel > 2.5 m ahead; "
            "zones reading under 1.5 m)")
        out("| row | frames | fraction of zones under 1.5 m | measured median (m) | model median (m) |")
        out("|---|---|---|---|---|")
        for r in v.floor_rows(recs, delay):
            if r["near_fraction"] > 0.01:
                out(f"| {r['row']} | {r['frames']} | {r['near_fraction']:.3f} | {r['measured']:.3f} | "
                    f"{r['predicted']:.3f} |")
    else:
        out("## Sensor fit skipped: no approach runs")
    for n in runs.person:
        pc = v.person_counts(load_run(n, root))
        out(f"\n## A person in front ({n}; drone hovering at {pc[0]['height']:.2f} m): "
            "zones of rows 1-5 under 2.7 m")
        out("| person distance (m) | frames | recorded mean | model mean |")
        out("|---|---|---|---|")
        for r in pc:
            out(f"| {r['lo']:.2f}-{r['hi']:.2f} | {r['frames']} | {r['measured']:.1f} | {r['model']:.1f} |")
    f_all = v.flight_facts([load_run(n, root) for n in list_runs(root)])
    ms = v.model_step(0.75)
    out("\n## Flight (all runs, onboard estimates, airborne)")
    for k, x in f_all.items():
        out(f"- {k}: {np.round(x, 3).tolist() if isinstance(x, tuple) else round(x, 3)}")
    if runs.rotate:
        ys = v.yaw_steps([load_run(n, root) for n in runs.rotate])
        out(f"yaw-rate steps from rest ({', '.join(runs.rotate)}): {ys['steps']}, plateau median "
            f"{ys['plateau_median']:.1f} deg/s, 10-90 rise median {ys['rise_10_90_median']:.3f} s; "
            f"model {ys['model_rise_10_90']:.3f} s")
    else:
        out("yaw-rate steps skipped: no rotate runs")
    _loss_of_control(out)
    out("model 0.75 m/s step (defaults): " + ", ".join(f"{k} {x:.3f}" for k, x in ms.items()))
    lo = v.model_step(0.75, _with(tau_att=0.11))
    hi = v.model_step(0.75, _with(tau_att=0.21))
    out(f"model rise 10-90 over the tau_att range 0.11-0.21 s: {lo['rise_10_90']:.3f}-{hi['rise_10_90']:.3f} s")
    return 0


def _loss_of_control(out):
    """The loss-of-control events of the thesis flights (catchme.eval.studies.sensor_validation.loss_of_control),
    with each avoidance run's closest pass; skipped without the thesis flights."""
    import catchme.eval.data.flights as fl
    from catchme.eval.studies import sensor_validation as v

    if fl.data_root() is None:
        out("loss of control: skipped, thesis flights absent")
        return
    out("\n## Loss of control in the thesis flights (tilt > 25 deg, then z falls > 0.25 m within 1 s)")
    out("| run | t (s) | tilt (deg) | fall (m) | to the floor | drone speed (m/s) | separation (m) "
        "| closest in the second before (m) |")
    out("|---|---|---|---|---|---|---|---|")
    for n in fl.list_runs():
        for e in v.loss_of_control(fl.load_run(n)):
            out(f"| {n} | {e['t']:.2f} | {e['tilt']:.1f} | {e['fall']:.2f} | {'yes' if e['floor'] else 'no'} | "
                f"{e['speed']:.2f} | {e['sep']:.2f} | {e['sep_min']:.2f} |")
