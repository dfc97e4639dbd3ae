"""Check the sensor and flight models against the real recordings.

Sensor (the approach runs with Vicon ``Drone`` and ``Surface``; which
runs those are comes from the data folder, ``catchme.eval.data.recording_runs``): for every zone, the Vicon
poses of the drone and the panel (``Surface``) predict what the front sensor
should read; readings are compared zone by zone where the zone's centre ray
meets the panel's core (clear of its edges by half a zone footprint plus
``EDGE_MARGIN``) and the floor is farther than the panel. The panel is taken
as the vertical plane through the Surface centroid, facing the drone, with the
extent ``PANEL_Y`` x ``PANEL_Z`` measured from the data (docs/simulator.md).

Flight (all runs with onboard estimates): accelerations, tilts, the tilt
needed to hold a speed (drag), speed-step rise times.

Everything here is deterministic; ``catchme recordings validate-sensor``
(``catchme.eval.studies.sensor_validation_report``) prints it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from catchme.eval.sim.flight import G
from catchme.eval.sim.sensor import valid_probability, zone_directions
from catchme.eval.data.recordings import quat_to_matrix

PANEL_Y = (-0.30, 0.30)  # m, panel extent across, about the Surface centroid (data)
PANEL_Z = (0.05, 0.50)  # m, panel extent in height above the floor (data)
EDGE_MARGIN = 0.03  # m, extra clearance from the panel's edges; choice
SENSOR_OFFSET = 0.0225  # m, deck geometry (thesis-notes 1)
RATE_STEP = 0.1  # s, half-step of the predicted range rate; choice (see panel_zones)
DIST_BINS = (0.2, 0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.5, 4.0)


@dataclass
class PanelZones:
    """Zone readings on the panel's core, with their geometric predictions.

    Attributes
    ----------
    reading : numpy.ndarray
        Sensor reading (m), NaN invalid, shape (K,).
    depth, slant : numpy.ndarray
        Predicted perpendicular depth and slant range of the zone's centre ray (m).
    col : numpy.ndarray
        Zone column (0-7).
    run : numpy.ndarray
        Run name of each zone.
    rate : numpy.ndarray or None
        Predicted range rate of the zone (m/s, central difference of the
        predicted depth): what a timing error turns into a range error.
    """

    reading: np.ndarray
    depth: np.ndarray
    slant: np.ndarray
    col: np.ndarray
    run: np.ndarray
    rate: np.ndarray | None = None


def _frame_poses(rec, delay: float):
    """A run's frames (n, 64) at their delay-corrected times inside the Vicon
    track, with the drone's Vicon position (n, 3) interpolated there."""
    d = rec.vicon["Drone"]
    t = rec.t - delay
    ok = (t >= d.t[0]) & (t <= d.t[-1])
    t, f = t[ok], rec.frames[ok].reshape(-1, 64)
    pos = np.stack([np.interp(t, d.t, d.pos[:, k]) for k in range(3)], 1)
    return t, f, pos


def _panel_predict(rec, t):
    """Centre-ray depth, slant and panel-core mask, each (n, 64), for the
    drone's Vicon pose at times ``t`` (position interpolated, orientation of
    the nearest sample)."""
    d, s = rec.vicon["Drone"], rec.vicon["Surface"]
    u = zone_directions(1)[:, :, 0, :].reshape(64, 3)
    pos = np.stack([np.interp(t, d.t, d.pos[:, k]) for k in range(3)], 1)
    j = np.clip(np.searchsorted(d.t, t), 0, len(d.t) - 1)
    rot = quat_to_matrix(d.quat[j])
    face_x, face_y = np.median(s.pos[:, 0]), np.median(s.pos[:, 1])
    o = pos + rot[:, :, 0] * SENSOR_OFFSET
    dirs = np.einsum("nij,kj->nki", rot, u)
    with np.errstate(divide="ignore", invalid="ignore"):
        slant = (face_x - o[:, None, 0]) / dirs[:, :, 0]
        hy = o[:, None, 1] + slant * dirs[:, :, 1] - face_y
        hz = o[:, None, 2] + slant * dirs[:, :, 2]
        depth = slant * np.einsum("nki,ni->nk", dirs, rot[:, :, 0])
        floor = np.where(dirs[:, :, 2] < 0, -o[:, None, 2] / dirs[:, :, 2], np.inf)
    m = np.abs(depth) * math.tan(math.radians(2.8125)) + EDGE_MARGIN
    core = ((hy > PANEL_Y[0] + m) & (hy < PANEL_Y[1] - m) & (hz > PANEL_Z[0] + m)
            & (hz < PANEL_Z[1] - m) & (floor > 1.3 * slant) & (slant > 0.1))
    return depth, slant, core


def panel_zones(recordings, delay: float, rate_step: float = RATE_STEP) -> PanelZones:
    """Collect the panel-core zones of Approach recordings.

    Parameters
    ----------
    recordings : sequence of catchme.eval.data.recordings.Recording
        Approach runs with Vicon ``Drone`` and ``Surface``.
    delay : float
        The frame's timestamp minus the time of the pose it saw (s); fitted
        by :func:`fit_delay`.
    rate_step : float
        Half-step (s) of the central difference giving each zone's predicted
        range rate (wide: the Vicon stamps come in bursts, see
        :func:`timing_fit`).

    Returns
    -------
    PanelZones
    """
    cols = np.tile(np.arange(8), 8)
    out = []
    for rec in recordings:
        t, f, _ = _frame_poses(rec, delay)
        depth, slant, core = _panel_predict(rec, t)
        ahead, _, _ = _panel_predict(rec, t + rate_step)
        behind, _, _ = _panel_predict(rec, t - rate_step)
        rate = (ahead - behind) / (2 * rate_step)
        out.append((f[core], depth[core], slant[core], np.broadcast_to(cols, f.shape)[core],
                    np.full(core.sum(), rec.name), rate[core]))
    return PanelZones(*(np.concatenate(x) for x in zip(*out)))


def _mad(e):
    return 1.4826 * float(np.median(np.abs(e - np.median(e)))) if len(e) else math.nan


def fit_delay(recordings, grid=np.arange(0.0, 0.2001, 0.005), max_depth=2.5):
    """The timestamp delay that makes the readings agree best with the poses.

    Returns
    -------
    delay : float
        Grid value minimising the robust spread (MAD) of reading - depth (s).
    spreads : numpy.ndarray
        The MAD at every grid value (m).
    """
    spreads = []
    for dl in grid:
        z = panel_zones(recordings, float(dl))
        e = (z.reading - z.depth)[np.isfinite(z.reading) & (z.depth < max_depth)]
        spreads.append(_mad(e))
    spreads = np.array(spreads)
    return float(grid[int(np.argmin(spreads))]), spreads


def distance_table(z: PanelZones, bins=DIST_BINS, mode="depth"):
    """Per distance bin: zones, valid fraction, bias, robust spread, outliers.

    Parameters
    ----------
    z : PanelZones
        The zones.
    bins : sequence of float
        Bin edges of the predicted distance (m).
    mode : str
        "depth" (perpendicular) or "slant": which prediction to compare with.

    Returns
    -------
    list of dict
        Keys lo, hi, mid, n, valid, bias, sigma, outliers (|e - median| > 0.2 m).
    """
    pred = z.depth if mode == "depth" else z.slant
    rows = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (pred >= lo) & (pred < hi)
        v = z.reading[sel]
        e = (v - pred[sel])[np.isfinite(v)]
        med = float(np.median(e)) if len(e) else math.nan
        rows.append({"lo": lo, "hi": hi, "mid": float(np.mean(pred[sel])) if sel.any() else (lo + hi) / 2,
                     "n": int(sel.sum()), "valid": float(np.isfinite(v).mean()) if sel.any() else math.nan,
                     "bias": med, "sigma": _mad(e),
                     "outliers": float((np.abs(e - med) > 0.2).mean()) if len(e) else math.nan})
    return rows


def fit_noise(rows, min_n=100, max_mid=3.0):
    """Weighted least squares of sigma = a + b d over the bins.

    Returns
    -------
    (a, b) : tuple of float
        ``noise_abs`` (m) and ``noise_rel`` (1).
    rms : float
        Weighted RMS residual of the fit (m).
    """
    r = [x for x in rows if x["n"] >= min_n and x["mid"] <= max_mid and np.isfinite(x["sigma"])]
    d = np.array([x["mid"] for x in r])
    s = np.array([x["sigma"] for x in r])
    w = np.sqrt([x["n"] for x in r])
    a = np.stack([np.ones_like(d), d], 1)
    coef, *_ = np.linalg.lstsq(a * w[:, None], s * w, rcond=None)
    res = s - a @ coef
    return (float(coef[0]), float(coef[1])), float(np.sqrt(np.average(res ** 2, weights=w ** 2)))


def _vicon_rates(track, t, window=0.25):
    """Velocity (3, m/s) and yaw rate (rad/s) of a Vicon body at times ``t``:
    a local linear fit over +-``window`` s (the stamps come in bursts of up
    to 8 samples, so a two-sample difference is meaningless). NaN where the
    window holds under 5 samples or spans under 0.2 s."""
    w, x, y, z = track.quat.T
    yaw = np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    vals = np.column_stack([track.pos, yaw])
    out = np.full((len(t), 4), np.nan)
    lo, hi = np.searchsorted(track.t, t - window), np.searchsorted(track.t, t + window, "right")
    for i, (a, b) in enumerate(zip(lo, hi)):
        if b - a < 5 or track.t[b - 1] - track.t[a] < 0.2:
            continue
        dt = track.t[a:b] - t[i]
        dt = dt - dt.mean()
        out[i] = dt @ (vals[a:b] - vals[a:b].mean(0)) / (dt @ dt)
    return out


STILL_BINS = (0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)


def still_noise(recordings, max_speed=0.02, max_yaw_rate=2.0, max_gap=0.08,
                min_height=0.15, bins=STILL_BINS):
    """Pure sensor noise: the same zone in consecutive frames, drone still.

    A pair of consecutive frames (under ``max_gap`` s apart) counts when at
    both the drone's Vicon speed (horizontal and vertical) is under
    ``max_speed`` m/s and its yaw rate under ``max_yaw_rate`` deg/s; every
    zone valid in both contributes its difference. Nothing moved, so the
    difference is the sensor's own noise (times sqrt 2), with no pose or
    timing error in it. Airborne (Vicon height above ``min_height``) and
    on the ground (propellers off) are kept apart.

    Returns
    -------
    list of dict
        lo, hi, where ("air" or "ground"), n (zone pairs), mid (mean
        reading), sigma
        (1.4826 MAD of the difference / sqrt 2, m), far (fraction of
        differences over 0.1 m: a zone switching targets).
    """
    diff, mean, air = [], [], []
    for rec in recordings:
        d = rec.vicon["Drone"]
        t = rec.t
        r = _vicon_rates(d, t)
        still = ((np.hypot(r[:, 0], r[:, 1]) < max_speed) & (np.abs(r[:, 2]) < max_speed)
                 & (np.degrees(np.abs(r[:, 3])) < max_yaw_rate))
        pair = still[:-1] & still[1:] & (np.diff(t) < max_gap)
        f = rec.frames.reshape(len(t), 64)
        a, b = f[:-1][pair], f[1:][pair]
        ok = np.isfinite(a) & np.isfinite(b)
        high = np.interp(t[:-1][pair], d.t, d.pos[:, 2]) > min_height
        diff.append((b - a)[ok])
        mean.append(((a + b) / 2)[ok])
        air.append(np.broadcast_to(high[:, None], a.shape)[ok])
    diff, mean, air = (np.concatenate(x) for x in (diff, mean, air))
    rows = []
    for where, sel in (("air", air), ("ground", ~air)):
        for lo, hi in zip(bins[:-1], bins[1:]):
            m = sel & (mean >= lo) & (mean < hi)
            e = diff[m]
            rows.append({"lo": lo, "hi": hi, "where": where, "n": int(len(e)),
                         "mid": float(mean[m].mean()) if len(e) else (lo + hi) / 2,
                         "sigma": _mad(e) / math.sqrt(2),
                         "far": float((np.abs(e) > 0.1).mean()) if len(e) else math.nan})
    return rows


def fit_still(rows, min_n=30, max_far=0.05):
    """The noise line fitted to :func:`still_noise` (both air and ground
    cells with ``min_n`` pairs and at most ``max_far`` target switches).

    Returns
    -------
    (a, b), rms
        As :func:`fit_noise`.
    """
    keep = [r for r in rows if r["n"] >= min_n and r["far"] <= max_far]
    return fit_noise(keep, min_n=min_n, max_mid=math.inf)


RATE_BINS = (0.0, 0.05, 0.15, 0.3, 0.45, 0.6, 0.75, 1.0, 1.5)


def rate_table(z: PanelZones, rate_bins=RATE_BINS, dist_bins=DIST_BINS, max_depth=2.5, min_n=30):
    """Robust spread of reading - depth per (depth bin, |range rate| bin).

    Returns
    -------
    list of dict
        lo, hi (depth), rlo, rhi (|rate|, m/s), n, mid (mean depth), rate_rms
        (m/s), sigma (1.4826 MAD of the valid zones' error, m); cells with
        under ``min_n`` valid zones are left out.
    """
    ok = np.isfinite(z.reading) & (z.depth < max_depth)
    e, dep, rate = (z.reading - z.depth)[ok], z.depth[ok], np.abs(z.rate[ok])
    rows = []
    for lo, hi in zip(dist_bins[:-1], dist_bins[1:]):
        for rlo, rhi in zip(rate_bins[:-1], rate_bins[1:]):
            m = (dep >= lo) & (dep < hi) & (rate >= rlo) & (rate < rhi)
            if m.sum() >= min_n:
                rows.append({"lo": lo, "hi": hi, "rlo": rlo, "rhi": rhi, "n": int(m.sum()),
                             "mid": float(dep[m].mean()), "rate_rms": float(np.sqrt(np.mean(rate[m] ** 2))),
                             "sigma": _mad(e[m])})
    return rows


def timing_fit(rows):
    """Split the spread into sensor noise and timing error.

    Model per cell: sigma^2 = (a + b d)^2 + (s_t * rate)^2, the range rate
    times a random timing error of standard deviation ``s_t`` between a
    frame and the Vicon pose it is compared with (the burst stamps of the
    Vicon log, the frame stamps' jitter). Weighted (sqrt n) least squares.

    Returns
    -------
    dict
        noise_abs (m), noise_rel (1), timing_sd (s), rms (weighted RMS
        residual of sigma, m).
    """
    d = np.array([r["mid"] for r in rows])
    q = np.array([r["rate_rms"] for r in rows])
    s = np.array([r["sigma"] for r in rows])
    w = np.sqrt([r["n"] for r in rows])

    def model(p):
        return np.sqrt((p[0] + p[1] * d) ** 2 + (p[2] * q) ** 2)

    sol = least_squares(lambda p: (model(p) - s) * w, [0.005, 0.005, 0.02],
                        bounds=([0, 0, 0], [0.05, 0.05, 0.2]))
    res = model(sol.x) - s
    return {"noise_abs": float(sol.x[0]), "noise_rel": float(sol.x[1]), "timing_sd": float(sol.x[2]),
            "rms": float(np.sqrt(np.average(res ** 2, weights=w ** 2)))}


def validity_model(d, p_dropout, limit, width, near_drop, near_range):
    """Valid probability at distance ``d`` (m): the simulator's own
    :func:`catchme.eval.sim.sensor.valid_probability`, one target of range limit ``limit``."""
    return valid_probability(d, limit, p_dropout, width, near_drop, near_range)


def fit_validity(rows, min_n=50):
    """Fit :func:`validity_model` to the binned valid fractions (binomial weights).

    Returns
    -------
    params : dict
        p_dropout, limit, width, near_drop, near_range.
    rms : float
        Weighted RMS residual of the valid fraction.
    """
    r = [x for x in rows if x["n"] >= min_n]
    d = np.array([x["mid"] for x in r])
    v = np.array([x["valid"] for x in r])
    w = np.sqrt([x["n"] for x in r])

    def resid(p):
        return (validity_model(d, *p) - v) * w

    x0 = [0.05, 3.2, 0.6, 0.5, 0.8]
    lo, hi = [0.0, 1.0, 0.05, 0.0, 0.05], [0.5, 5.0, 2.5, 1.0, 2.0]
    sol = least_squares(resid, x0, bounds=(lo, hi))
    names = ("p_dropout", "limit", "width", "near_drop", "near_range")
    res = validity_model(d, *sol.x) - v
    return dict(zip(names, map(float, sol.x))), float(np.sqrt(np.average(res ** 2, weights=w ** 2)))


def mode_comparison(z: PanelZones, max_depth=1.5):
    """Robust spread of reading - prediction for depth vs slant, edge columns only.

    Returns
    -------
    dict
        mode -> (offset, MAD) in m, on columns 0, 1, 6, 7 where the two differ most.
    """
    edge = np.isin(z.col, (0, 1, 6, 7)) & np.isfinite(z.reading) & (z.depth < max_depth)
    out = {}
    for mode, pred in (("depth", z.depth), ("slant", z.slant)):
        e = z.reading[edge] - pred[edge]
        out[mode] = (float(np.median(e)), _mad(e))
    out["n"] = int(edge.sum())
    return out


def _cross(t, v, level, i, step):
    """Time where v crosses ``level`` walking from index i by ``step`` (linear)."""
    j = i
    while 0 < j < len(v) - 1 and (v[j] - level) * (v[i] - level) > 0:
        j += step
    a, b = (j - step, j) if step > 0 else (j, j - step)
    if v[b] == v[a]:
        return float(t[j])
    return float(t[a] + (level - v[a]) * (t[b] - t[a]) / (v[b] - v[a]))


def speed_steps(t, v, low=0.15, cross=0.4, min_plateau=0.5):
    """Speed steps from rest in a speed trace: (t10, t90, plateau) each.

    A step: |v| crosses ``cross`` upward, was below ``low`` 0.5 s before, and
    its plateau (median |v| 0.6-1.2 s after the crossing) exceeds ``min_plateau``.
    """
    v = np.abs(np.asarray(v, float))
    out = []
    for i in np.nonzero((v[:-1] < cross) & (v[1:] >= cross))[0] + 1:
        before = v[(t > t[i] - 0.7) & (t < t[i] - 0.5)]
        after = v[(t > t[i] + 0.6) & (t < t[i] + 1.2)]
        if not len(before) or not len(after) or before.max() >= low:
            continue
        pl = float(np.median(after))
        if pl < min_plateau:
            continue
        out.append((_cross(t, v, 0.1 * pl, i, -1), _cross(t, v, 0.9 * pl, i, +1), pl))
    return out


def flight_facts(recordings, min_height=0.2):
    """What the onboard estimates say about the flight response.

    Airborne samples (onboard height above ``min_height``; the log runs at
    about 14 Hz): acceleration by central differences of the onboard
    velocity, tilt from roll and pitch (the per-run hover pitch removed), the
    slope of forward acceleration against g tan(pitch) (the model has -1: the
    log's pitch is positive nose up), the drag implied by the pitch held at
    steady speed, and the 10-90 % rise times of speed steps from rest.

    Returns
    -------
    dict
    """
    acc, tilt, ax, gtp, vss, tss, steps = [], [], [], [], [], [], []
    for rec in recordings:
        s, a = rec.state, rec.attitude
        if len(s.t) < 20:
            continue
        dt = np.gradient(s.t)
        good = dt > 1e-3
        axx = np.gradient(s.vx) / np.where(good, dt, np.nan)
        ayy = np.gradient(s.vy) / np.where(good, dt, np.nan)
        air = (s.z > min_height) & good
        air[:2] = air[-2:] = False
        pitch = np.interp(s.t, a.t, a.pitch)
        roll = np.interp(s.t, a.t, a.roll)
        yaw = np.interp(s.t, a.t, np.unwrap(a.yaw))
        fwd_a = np.cos(yaw) * axx + np.sin(yaw) * ayy
        fwd_v = np.cos(yaw) * s.vx + np.sin(yaw) * s.vy
        rest = air & (np.hypot(s.vx, s.vy) < 0.05)
        if rest.sum() > 5:
            pitch = pitch - np.median(pitch[rest])
            roll = roll - np.median(roll[rest])
        upright = air & (np.abs(pitch) < math.radians(45)) & (np.abs(roll) < math.radians(45))
        acc.append(np.hypot(axx, ayy)[upright])
        tilt.append(np.degrees(np.arccos(np.cos(pitch) * np.cos(roll)))[upright])
        ax.append(fwd_a[upright])
        gtp.append(G * np.tan(pitch[upright]))
        steady = upright & (np.abs(fwd_a) < 0.15) & (np.abs(fwd_v) > 0.4)
        vss.append(fwd_v[steady])
        tss.append(G * np.tan(pitch[steady]))
        sp = np.where(air, np.hypot(s.vx, s.vy), 0.0)
        steps += speed_steps(s.t, sp)
    acc, tilt, ax, gtp = (np.concatenate(x) for x in (acc, tilt, ax, gtp))
    vss, tss = np.concatenate(vss), np.concatenate(tss)
    ok = np.isfinite(ax) & np.isfinite(gtp)
    slope = float(np.polyfit(gtp[ok], ax[ok], 1)[0])
    corr = float(np.corrcoef(gtp[ok], ax[ok])[0, 1])
    okd = np.isfinite(vss) & np.isfinite(tss)
    # Steady flight: -g tan(pitch) = drag * v (nose-up pitch positive in the log).
    drag = float(np.sum(-tss[okd] * vss[okd]) / np.sum(vss[okd] ** 2)) if okd.sum() > 10 else math.nan
    rise = np.array([b - a for a, b, _ in steps])
    return {
        "samples": int(len(acc)),
        "acc_p50": float(np.nanpercentile(acc, 50)), "acc_p99": float(np.nanpercentile(acc, 99)),
        "acc_max": float(np.nanmax(acc)),
        "tilt_p99": float(np.nanpercentile(tilt, 99)), "tilt_max": float(np.nanmax(tilt)),
        "acc_vs_gtanpitch_slope": slope, "acc_vs_gtanpitch_corr": corr,
        "steady_samples": int(okd.sum()), "drag_from_steady_tilt": drag,
        "steps": len(steps), "step_plateau_median": float(np.median([p for *_, p in steps])) if steps else math.nan,
        "rise_10_90_median": float(np.median(rise)) if len(rise) else math.nan,
        "rise_10_90_iqr": tuple(map(float, np.percentile(rise, [25, 75]))) if len(rise) else (math.nan,) * 2,
    }


def model_step(v=0.75, params=None, sample_dt=None):
    """The flight model's answer to a body-frame speed step from hover.

    Returns
    -------
    dict
        rise_10_90 (s), peak tilt (deg), peak acceleration (m/s^2), overshoot (fraction).
    """
    from catchme.eval.sim.flight import FlightParams, initial_state, step

    p = params or FlightParams()
    s = initial_state(0, 0, 1)
    vs, tilts, t = [], [], []
    for k in range(int(3.0 / p.dt)):
        s = step(s, p, (v, 0.0, 0.0), True)
        vs.append(s.vx), tilts.append(s.tx), t.append((k + 1) * p.dt)
    vs, t = np.array(vs), np.array(t)
    t10 = float(np.interp(0.1 * v, vs[:np.argmax(vs)], t[:np.argmax(vs)]))
    t90 = float(np.interp(0.9 * v, vs[:np.argmax(vs)], t[:np.argmax(vs)]))
    acc = np.diff(np.concatenate([[0.0], vs])) / p.dt
    return {"rise_10_90": t90 - t10, "peak_tilt": math.degrees(max(tilts)),
            "peak_acc": float(acc.max()), "overshoot": float(vs.max() / v - 1)}


# The fit stated in docs/simulator.md (catchme recordings validate-sensor); the
# sensor defaults in catchme.eval.sim.sensor.SensorParams are these values, and
# tests/test_sim_validate.py fails when either the data or the model drifts.
FITTED = {
    "delay": 0.085,
    "noise_abs": 0.0000, "noise_rel": 0.0061, "rms_still": 0.0013,  # still drone: the sensor alone
    "panel_abs": 0.0051, "panel_rel": 0.0083,  # panel spread: sensor + pose + timing
    "split_abs": 0.0051, "split_rel": 0.0011, "timing_sd": 0.027,  # timing_fit of the panel spread
    "p_dropout": 0.015, "limit": 3.276, "width": 0.550, "near_drop": 0.700, "near_range": 0.947,
    "rms_noise": 0.0014, "rms_valid": 0.031,
    "depth_mad": 0.0106, "slant_mad": 0.0198,
    "drag": 0.131, "rise_10_90_median": 0.345,
}


def floor_rows(recordings, delay: float, heights=(0.25, 0.5), panel_beyond=2.5, subrays=3):
    """The floor in the low rows: measured vs the sensor model's geometry.

    Frames with the drone airborne between ``heights`` (Vicon) and the panel
    more than ``panel_beyond`` ahead, so that short readings are the floor.
    The prediction casts the model's sub-rays (``subrays`` x ``subrays`` per
    zone, closest hit, perpendicular depth) from the Vicon pose at the floor
    plane z = 0, without range limits.

    Returns
    -------
    list of dict
        Per row 0-7: frames, valid fraction of zones reading under 1.5 m,
        median measured and median predicted reading of those zones (m).
    """
    u = zone_directions(subrays).reshape(64, -1, 3)
    out_meas, out_pred = [], []
    for rec in recordings:
        d, s = rec.vicon["Drone"], rec.vicon["Surface"]
        t, f, pos = _frame_poses(rec, delay)
        keep = (pos[:, 2] > heights[0]) & (pos[:, 2] < heights[1])
        keep &= (np.median(s.pos[:, 0]) - pos[:, 0]) > panel_beyond
        if not keep.any():
            continue
        j = np.clip(np.searchsorted(d.t, t[keep]), 0, len(d.t) - 1)
        rot = quat_to_matrix(d.quat[j])
        o = pos[keep] + rot[:, :, 0] * SENSOR_OFFSET
        dirs = np.einsum("nij,zsj->nzsi", rot, u)
        with np.errstate(divide="ignore", invalid="ignore"):
            slant = np.where(dirs[..., 2] < 0, -o[:, None, None, 2] / dirs[..., 2], np.inf)
        depth = (slant * u[None, :, :, 0]).min(axis=2)  # u[..., 0]: cos to the axis
        out_meas.append(f[keep])
        out_pred.append(depth)
    meas = np.concatenate(out_meas).reshape(-1, 8, 8)
    pred = np.concatenate(out_pred).reshape(-1, 8, 8)
    rows = []
    for r in range(8):
        m, p = meas[:, r], pred[:, r]
        near = np.isfinite(m) & (m < 1.5)
        both = near & np.isfinite(p)
        rows.append({"row": r, "frames": int(len(meas)), "near_fraction": float(near.mean()),
                     "measured": float(np.median(m[both])) if both.any() else math.nan,
                     "predicted": float(np.median(p[both])) if both.any() else math.nan})
    return rows


PERSON_BINS = (0.3, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75)


def person_counts(rec, bins=PERSON_BINS, draws=40, seed=0):
    """A person in front of a hovering drone (recording O16) vs the model.

    Frames where the drone hovers still (Vicon speed < 0.1 m/s) above 0.6 m
    and something is nearer than 2.65 m (the static background reads about
    2.8 m): the nearest reading of rows 1-5 is taken as the person's distance
    and the zones of rows 1-5 under 2.7 m are counted. The model: the
    simulator's sensor (defaults, noise included, ``draws`` draws) with a
    person cylinder (``PersonParams``: 0.21 m, 1.75 m) straight ahead at the bin's middle
    distance, the drone at the frames' median height. The person is not
    tracked, so partial views make the recorded counts the smaller ones.

    Returns
    -------
    list of dict
        lo, hi, frames, measured (mean count), model (mean count).
    """
    from catchme.eval.sim.people import PersonParams
    from catchme.eval.sim.sensor import SensorParams, ToFDeck
    from catchme.eval.sim.world import World

    d = rec.vicon["Drone"]
    t = rec.t
    z = np.interp(t, d.t, d.pos[:, 2])
    vel = [np.gradient(np.interp(t, d.t, d.pos[:, k]), t) for k in (0, 1)]
    spd = np.hypot(*vel)
    f = rec.frames[:, 1:6, :].reshape(len(t), -1)
    near = np.where(np.isfinite(f), f, np.inf).min(axis=1)
    cnt = (np.isfinite(f) & (f < 2.7)).sum(axis=1)
    sel = (z > 0.6) & (spd < 0.1) & (near < 2.65)
    h = float(np.median(z[sel]))
    deck = ToFDeck(SensorParams())
    empty = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0),
                  reflectance=np.zeros(0), ceiling=None, floor=-100.0)
    rng = np.random.default_rng(seed)
    out = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        s = sel & (near >= lo) & (near < hi)
        mid = (lo + hi) / 2
        person = PersonParams()
        cyl = np.array([[mid + SENSOR_OFFSET + person.radius, 0.0, person.radius, person.height]])
        model = [np.isfinite(deck.measure(empty, (0, 0, h, 0, 0, 0), cyl, rng)[0, 1:6]).sum()
                 for _ in range(draws)]
        out.append({"lo": lo, "hi": hi, "frames": int(s.sum()),
                    "measured": float(cnt[s].mean()) if s.any() else math.nan,
                    "model": float(np.mean(model)), "height": h})
    return out


def yaw_steps(recordings, min_height=0.2):
    """Yaw-rate steps from rest in the onboard attitude (Rotate runs).

    Returns
    -------
    dict
        steps, plateau median (deg/s), 10-90 % rise median (s), and the
        model's rise for a commanded step of that plateau (defaults).
    """
    from catchme.eval.sim.flight import FlightParams, initial_state, step

    steps = []
    for rec in recordings:
        a = rec.attitude
        rate = np.degrees(np.gradient(np.unwrap(a.yaw), a.t))
        z = np.interp(a.t, rec.state.t, rec.state.z)
        rate = np.where(z > min_height, np.abs(rate), 0.0)
        steps += speed_steps(a.t, rate, low=5.0, cross=15.0, min_plateau=30.0)
    rise = [b - a for a, b, _ in steps]
    plateau = float(np.median([p for *_, p in steps])) if steps else math.nan
    p = FlightParams()
    s = initial_state(0, 0, 1)
    r, t = [], []
    for k in range(int(2.0 / p.dt)):
        s = step(s, p, (0.0, 0.0, math.radians(plateau)), True)
        r.append(math.degrees(s.yaw_rate)), t.append((k + 1) * p.dt)
    r, t = np.array(r), np.array(t)
    model = float(np.interp(0.9 * plateau, r, t) - np.interp(0.1 * plateau, r, t))
    return {"steps": len(steps), "plateau_median": plateau,
            "rise_10_90_median": float(np.median(rise)) if rise else math.nan,
            "model_rise_10_90": model}


def loss_of_control(flight, tilt_limit=25.0, drop=0.25, within=1.0, min_height=0.3):
    """Loss-of-control events in a thesis flight (``catchme.eval.data.flights.Flight``).

    An event: the drone airborne (Vicon z above ``min_height``) tilts beyond
    ``tilt_limit`` deg (the firmware holds 20 deg; normal flight stays under
    about 18, docs/simulator.md) and its height then falls by more than
    ``drop`` m within ``within`` s. One event per fall (the next is looked
    for after it). The helmet is the person's head, so "separation" is
    horizontal, helmet centre to drone centre.

    Returns
    -------
    list of dict
        t (s from the log's start), tilt (deg), z, fall (m), floor (reached
        z < 0.1 within 3 s), speed (drone horizontal, m/s), sep (at the
        onset, m), sep_min (smallest in the second before, m).
    """
    d, h = flight.drone, flight.helmet
    w, x, y, _ = d.quat.T
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (x * x + y * y), -1, 1)))
    z = d.pos[:, 2]
    speed = np.hypot(*np.gradient(d.pos[:, :2], d.t, axis=0).T)
    if h is not None and len(h.t):
        inside = (d.t >= h.t[0]) & (d.t <= h.t[-1])
        sep = np.where(inside, np.hypot(np.interp(d.t, h.t, h.pos[:, 0]) - d.pos[:, 0],
                                        np.interp(d.t, h.t, h.pos[:, 1]) - d.pos[:, 1]), np.nan)
    else:
        sep = np.full(len(d.t), np.nan)
    out, k = [], 0
    while k < len(d.t):
        if tilt[k] > tilt_limit and z[k] > min_height:
            later = (d.t > d.t[k]) & (d.t <= d.t[k] + within)
            fall = z[k] - z[later].min() if later.any() else 0.0
            if fall > drop:
                before = (d.t >= d.t[k] - 1.0) & (d.t <= d.t[k])
                after = (d.t > d.t[k]) & (d.t <= d.t[k] + 3.0)
                out.append({"t": float(d.t[k] - d.t[0]), "tilt": float(tilt[k]), "z": float(z[k]),
                            "fall": float(fall), "floor": bool((z[after] < 0.1).any()),
                            "speed": float(speed[k]), "sep": float(sep[k]),
                            "sep_min": float(np.nanmin(sep[before])) if np.isfinite(sep[before]).any()
                            else math.nan})
                k = int(np.searchsorted(d.t, d.t[k] + 3.0))
                continue
        k += 1
    return out
