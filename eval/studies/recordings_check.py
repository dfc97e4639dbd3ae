"""The zone order, the range model and the moving-object detector on the real
VL53L5CX recordings: every figure of docs/recordings.md, sections 1-3.

``catchme recordings check [--data DIR] [--approach RUNS] [--rotate RUNS]
[--object RUNS] [--person RUNS]`` prints them (:func:`report`); which runs
play which role comes from the data folder (:mod:`catchme.eval.data.recording_runs`).
Deterministic: no randomness anywhere.
"""
from __future__ import annotations


import numpy as np

from catchme.policy.frames import COLUMN_ANGLES, ROW_ANGLES
from catchme.eval.data.recordings import VALID_STATUS, _run_dir, list_runs, read_tof
from catchme.eval.studies.recordings_common import (SENSOR_OFFSET, load_run, near_in_time, person_frames,
                                                    poisson_interval, pose_at, quat_yaw)
from catchme.eval.studies.recordings_perception import airborne, detections


# ---------------------------------------------------------------- geometry


def zone_rays() -> np.ndarray:
    """Unit body-frame ray of each canonical zone, shape (8, 8, 3) (x fwd, y left, z up)."""
    el, az = np.meshgrid(ROW_ANGLES, COLUMN_ANGLES, indexing="ij")
    d = np.stack([np.ones_like(az), np.tan(az), np.tan(el)], -1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def driver_ranges(name: str, root=None) -> tuple[np.ndarray, np.ndarray]:
    """Frame times and ranges (N, 8, 8) in RAW driver order (index k at k//8, k%8)."""
    t, dist, status = read_tof(_run_dir(name, root) / "state_ToF.csv")
    r = np.where(np.isin(status, VALID_STATUS), dist / 1000.0, np.nan)
    return t, r.reshape(-1, 8, 8)


# ------------------------------------------------------------ file facts
def file_facts(root=None, first=None):
    """Facts about the files the loader relies on (printed in section 0):
    over every run of the folder, and the stamp gaps of run ``first``."""
    rep, frames, lines, zero = 0, 0, 0, 0
    a0 = None
    runs = list_runs(root)
    for n in runs:
        raw = np.loadtxt(_run_dir(n, root) / "state_ToF.csv", delimiter=",", dtype=np.int64)
        blocks = raw[: len(raw) // 65 * 65].reshape(-1, 65, 3)
        gaps = np.diff(blocks[:, 0, 0])
        rep += int((gaps == 0).sum())
        frames += len(blocks)
        lines += len(raw)
        zero += int(((blocks[:, 1:, 1] == 0) & (blocks[:, 1:, 2] == 0)).sum())
        if n == first:
            a0 = (int((gaps == 0).sum()), int(((gaps >= 130) & (gaps <= 136)).sum()))
    vbat = 0
    for n in runs:
        with open(_run_dir(n, root) / "state_Crazyflie_group01.csv") as fh:
            vbat += "pm.vbatMV" in fh.readline()
    with_vicon = [n for n in runs if load_run(n, root).vicon is not None]
    return dict(rep=rep, frames=frames, lines=lines, zero=zero, a0=a0, first=first, vbat=vbat,
                with_vicon=with_vicon, nruns=len(runs))


def yaw_agreement(names, root=None, turning_deg_s=10.0):
    """Per Rotate run: median Vicon-minus-onboard yaw (deg) at frame times and
    the median onboard yaw rate while turning (deg/s)."""
    out = {}
    for n in names:
        rec = load_run(n, root)
        d = rec.vicon["Drone"]
        idx = np.clip(np.searchsorted(d.t, rec.t), 0, len(d.t) - 1)
        diff = np.angle(np.exp(1j * (quat_yaw(d.quat[idx]) - rec.yaw_at(rec.t))))
        rate = np.rad2deg(np.gradient(np.unwrap(rec.attitude.yaw), rec.attitude.t))
        out[n] = (np.rad2deg(np.median(diff)), np.median(rate[np.abs(rate) > turning_deg_s]))
    return out


def bottom_row_floor(names, root=None, h_lo=0.3, h_hi=0.45):
    """Median canonical bottom-row reading in low hover far from the panel
    (frames of all ``names`` pooled), the median height, the nominal floor
    depth and slant range of row 7 at that height, and the frame count."""
    rows, heights = [], []
    for n in names:
        rec = load_run(n, root)
        pos, _ = pose_at(rec.vicon["Drone"], rec.t)
        far = rec.vicon["Surface"].pos[:, 0].mean() - pos[:, 0] > 2.5
        m = (pos[:, 2] > h_lo) & (pos[:, 2] < h_hi) & far
        rows.append(rec.frames[m, 7])
        heights.append(pos[m, 2])
    h = np.median(np.concatenate(heights))
    el = -ROW_ANGLES[7]
    bottom = np.concatenate(rows)
    return np.nanmedian(bottom), h, h / np.tan(el), h / np.sin(el), len(bottom)


# ------------------------------------------------------------ orientation
def floor_rows(names, root=None, h_lo=0.25, h_hi=0.5, min_panel=2.5, short=1.5):
    """Per driver row, the fraction of valid zones closer than ``short`` metres
    in frames where the drone hovers at ``h_lo..h_hi`` m and the panel is more
    than ``min_panel`` m away (so any short range is the floor)."""
    hits, valid, nframes = np.zeros(8), np.zeros(8), 0
    for n in names:
        rec = load_run(n, root)
        t, r = driver_ranges(n, root)
        pos, _ = pose_at(rec.vicon["Drone"], t)
        face_x = rec.vicon["Surface"].pos[:, 0].mean()
        m = (pos[:, 2] > h_lo) & (pos[:, 2] < h_hi) & (face_x - pos[:, 0] > min_panel)
        v = np.isfinite(r[m])
        hits += (v & (np.nan_to_num(r[m], nan=9.0) < short)).sum(axis=(0, 2))
        valid += v.sum(axis=(0, 2))
        nframes += int(m.sum())
    return hits / np.maximum(valid, 1), nframes


def panel_bearing(rec, t):
    """Bearing (rad, CCW, relative to the drone's heading) of the panel centre,
    the drone's height and Vicon yaw at frame times ``t``."""
    pos, _ = pose_at(rec.vicon["Drone"], t)
    d = rec.vicon["Drone"]
    idx = np.clip(np.searchsorted(d.t, t), 0, len(d.t) - 1)
    yaw = quat_yaw(d.quat[idx])
    c = rec.vicon["Surface"].pos.mean(axis=0)
    beta = np.angle(np.exp(1j * (np.arctan2(c[1] - pos[:, 1], c[0] - pos[:, 0]) - yaw)))
    return beta, pos[:, 2], yaw


def panel_columns(names, root=None, near=1.3, edge_deg=10.0):
    """Rotate runs: where in the driver columns the (near) panel appears as a
    function of its Vicon bearing.

    Returns per run: the mean near-zone fraction in driver columns 0-3 and
    4-7 when the panel centre is left (beta > +edge) and right (beta < -edge)
    of the heading, the regression slope of the near-zone centroid column on
    beta (columns per degree), and the correlation of the centroid's change
    with the onboard yaw change (sweep direction).
    """
    out = {}
    for n in names:
        rec = load_run(n, root)
        t, r = driver_ranges(n, root)
        beta, z, _ = panel_bearing(rec, t)
        mid = np.nan_to_num(r[:, 2:6, :], nan=9.0) < near  # rows clear of the floor
        frac = mid.mean(axis=1)  # (N, 8) near fraction per column
        fly = z > 0.25
        b = np.rad2deg(beta)
        left, right = fly & (b > edge_deg), fly & (b < -edge_deg)
        cnt = frac.sum(axis=1)
        part = fly & (cnt > 0.5) & (np.abs(b) < 45)
        cen = (frac * np.arange(8)).sum(axis=1) / np.maximum(cnt, 1e-9)
        # too few frames (a short run): NaN, not a fit through nothing
        slope = np.polyfit(b[part], cen[part], 1)[0] if part.sum() >= 3 else np.nan
        # sweep: consecutive partial frames, centroid change vs yaw change
        yaw = rec.yaw_at(t)
        k = np.flatnonzero(part[:-1] & part[1:])
        if len(k) < 3:
            k = k[:0]
        dc, dy = cen[k + 1] - cen[k], np.rad2deg(yaw[k + 1] - yaw[k])
        out[n] = dict(
            left_n=int(left.sum()), right_n=int(right.sum()),
            left_lo=frac[left, :4].mean(), left_hi=frac[left, 4:].mean(),
            right_lo=frac[right, :4].mean(), right_hi=frac[right, 4:].mean(),
            slope=slope, n_partial=int(part.sum()),
            sweep_corr=np.corrcoef(dc, dy)[0, 1] if len(k) else np.nan,
            sweep_gain=np.sum(dc * dy) / np.sum(dy * dy) if len(k) else np.nan,
        )
    return out


# ------------------------------------------------ slant range vs depth
def range_models(names, root=None, d_lo=0.35, d_hi=0.8, max_rel_yaw_deg=10.0,
                 rows=(1, 2, 3, 4, 5, 6), gate=0.15):
    """Predict every zone that looks at the panel as a SLANT range and as a
    PERPENDICULAR depth from Vicon, and compare both with the readings.

    The panel face is the plane x = const (the Surface body's quaternion is
    the identity to 0.1 deg and the drone approaches along +x). Frames: the
    sensor 0.35-0.8 m from the face (closer than 0.8 m the panel fills the
    field of view) and within 10 deg of head-on. Rows 1-6 (rows 0 and 7 see
    past the panel or the floor).

    Two comparisons, both symmetric in the two models:

    - *ratio*: in each frame and row, a zone's reading over the mean of
      columns 3-4 of that row, against the same ratio of each model. The
      unknown offset of the face from the Surface markers and any range
      bias cancel. A zone enters when its ratio is within ``gate`` of
      either model's.
    - *absolute*: readings of the edge columns 0, 1, 6, 7 (where the models
      differ by 3-6 %) against each model plus its own best constant offset
      (median residual), gated like the ratios.

    Returns
    -------
    dict
        ``frames``; ``ratio``: per column the zone count, the median measured
        ratio, each model's median ratio and RMS ratio residual, plus pooled
        RMS over the edge columns; ``absolute``: per model offset, RMS and
        median absolute residual (m) and the zone count.
    """
    rays = zone_rays()
    rows = list(rows)
    m_all, s_all, d_all, col, nfr = [], [], [], [], 0
    for n in names:
        rec = load_run(n, root)
        pos, rot = pose_at(rec.vicon["Drone"], rec.t)
        face_x = rec.vicon["Surface"].pos[:, 0].mean()
        sensor = pos + rot[:, :, 0] * SENSOR_OFFSET
        dist = face_x - sensor[:, 0]
        rel_yaw = np.rad2deg(np.arctan2(rot[:, 1, 0], rot[:, 0, 0]))  # panel normal is world x
        ok = (dist > d_lo) & (dist < d_hi) & (np.abs(rel_yaw) < max_rel_yaw_deg) & (pos[:, 2] > 0.25)
        for k in np.flatnonzero(ok):
            w = rays @ rot[k].T  # world rays (8, 8, 3)
            s = dist[k] / w[..., 0]  # distance along the ray to the face
            m_all.append(rec.frames[k][rows])
            s_all.append(s[rows])
            d_all.append((s * (w @ rot[k][:, 0]))[rows])  # component along the optical axis
            col.append(np.broadcast_to(np.arange(8), (len(rows), 8)))
            nfr += 1
    m, s, d, col = (np.concatenate(x) for x in (m_all, s_all, d_all, col))  # (Z, 8) row-wise
    col = col.ravel()
    out = {"frames": nfr}

    def ratio(a):
        return (a / a[:, 3:5].mean(axis=1, keepdims=True)).ravel()

    rm, rs, rd = ratio(m), ratio(s), ratio(d)
    sel = np.isfinite(rm) & ((np.abs(rm - rs) < gate) | (np.abs(rm - rd) < gate))
    per = []
    for j in range(8):
        q = sel & (col == j)
        per.append(dict(n=int(q.sum()), measured=np.median(rm[q]), slant=np.median(rs[q]),
                        depth=np.median(rd[q]),
                        rms_slant=np.sqrt(np.mean((rm[q] - rs[q]) ** 2)),
                        rms_depth=np.sqrt(np.mean((rm[q] - rd[q]) ** 2))))
    edge = sel & np.isin(col, (0, 1, 6, 7))
    out["ratio"] = dict(per_col=per, n_edge=int(edge.sum()),
                        rms_slant=np.sqrt(np.mean((rm[edge] - rs[edge]) ** 2)),
                        rms_depth=np.sqrt(np.mean((rm[edge] - rd[edge]) ** 2)))

    mv, sv, dv = m.ravel(), s.ravel(), d.ravel()
    ec = np.isfinite(mv) & np.isin(col, (0, 1, 6, 7))
    off = {}
    for key, p in (("slant", sv), ("depth", dv)):
        loose = ec & (np.abs(mv - p) < 0.3 * p)
        off[key] = float(np.median(mv[loose] - p[loose]))
    ps, pd = sv + off["slant"], dv + off["depth"]
    sel = ec & ((np.abs(mv - ps) < gate * ps) | (np.abs(mv - pd) < gate * pd))
    out["absolute"] = {"n": int(sel.sum())}
    for key, p in (("slant", ps), ("depth", pd)):
        e = mv[sel] - p[sel]
        out["absolute"][key] = dict(offset=off[key], rms=float(np.sqrt(np.mean(e ** 2))),
                                    mae=float(np.median(np.abs(e))))
    return out


# ------------------------------------------------------ moving objects
def detection_table(names, root=None, settings=None):
    """Per run: minutes recorded, detections, detections per minute (whole
    recording and airborne frames only), with the detection frames ``hits``
    and the recording ``rec`` (:func:`catchme.eval.studies.recordings_perception.detections`;
    default settings ``HeuristicSettings.as_written()``)."""
    from catchme.policy import HeuristicSettings


    settings = settings or HeuristicSettings.as_written()
    rows = {}
    for n in names:
        rec = load_run(n, root)
        hits = detections(rec, settings)
        air = airborne(rec)
        minutes = rec.duration / 60.0
        air_min = air.sum() * np.median(np.diff(rec.t)) / 60.0
        n_air = int(air[hits].sum()) if len(hits) else 0
        rows[n] = dict(minutes=minutes, count=len(hits), per_min=len(hits) / minutes,
                       air_minutes=air_min, air_count=n_air,
                       air_per_min=n_air / air_min if air_min > 0 else float("nan"),
                       hits=hits, rec=rec)
    return rows


def pooled(rows, names):
    """Detections, minutes and detections per minute of ``names`` together."""
    c = sum(rows[n]["count"] for n in names)
    m = sum(rows[n]["minutes"] for n in names)
    return c, m, (c / m if m > 0 else float("nan"))


# ----------------------------------------------------------------- report
def report(runs, out=print) -> int:
    """Print every figure of docs/recordings.md sections 1-3 for ``runs``.

    Parameters
    ----------
    runs : catchme.eval.data.recording_runs.Runs
        The folder and the runs per role; a section whose role has no run
        says so and is skipped.
    out : callable
        Line printer.

    Returns
    -------
    int
        0.
    """
    import hashlib
    from pathlib import Path

    from catchme.eval.data.recordings import DRIVER_FLIP_COLS, DRIVER_FLIP_ROWS

    root = runs.root
    np.set_printoptions(precision=3, suppress=True, linewidth=120)
    out(f"data: {root}")
    out(f"runs: approach {','.join(runs.approach) or '-'}; rotate {','.join(runs.rotate) or '-'}; "
        f"object {','.join(runs.object) or '-'}; person {','.join(runs.person) or '-'}")
    out(f"mapping in eval/data/recordings.py: flip_rows={DRIVER_FLIP_ROWS} flip_cols={DRIVER_FLIP_COLS}")

    out("\n== 0. File facts")
    first = runs.approach[0] if runs.approach else None
    ff = file_facts(root, first)
    gaps = (f"; {first}: {ff['a0'][0]} repeats, {ff['a0'][1]} gaps of 130-136 ms" if ff["a0"] else "")
    out(f"  {ff['nruns']} runs, {ff['frames']} frames, {ff['lines']} ToF lines; "
        f"repeated frame stamps: {ff['rep']} ({ff['rep'] / max(ff['frames'], 1):.1%}){gaps}")
    out(f"  zone lines with 0 targets and status 0: {ff['zero']}")
    out(f"  attitude files with a pm.vbatMV column: {ff['vbat']}")
    out(f"  runs with Vicon data: {ff['with_vicon']}")
    for n, (off, rate) in yaw_agreement(runs.rotate, root).items():
        out(f"  {n}: median Vicon - onboard yaw {off:+.1f} deg; median yaw rate while turning {rate:.0f} deg/s")

    if runs.approach:
        out("\n== 1. Rows: floor in low hover (approach runs, 0.25-0.5 m high, panel > 2.5 m)")
        frac, nf = floor_rows(runs.approach, root)
        out(f"frames: {nf}")
        for i, f in enumerate(frac):
            out(f"  driver row {i}: fraction of valid zones < 1.5 m = {f:.3f}")
        med, h, dep, sl, nb = bottom_row_floor(runs.approach, root)
        out(f"  low hover 0.3-0.45 m, approach runs pooled ({nb} frames, median height {h:.2f} m): "
            f"bottom row median {med:.2f} m; nominal row-7 floor depth {dep:.2f} m, slant {sl:.2f} m")
    else:
        out("\n== 1. skipped: no approach runs")

    if runs.rotate:
        out("\n== 2. Columns: panel bearing from Vicon (rotate runs), near zones (< 1.3 m) in driver rows 2-5")
        for n, d in panel_columns(runs.rotate, root).items():
            out(f"  {n}: panel LEFT of heading (beta > +10 deg, {d['left_n']} frames): "
                f"near fraction cols 0-3 = {d['left_lo']:.3f}, cols 4-7 = {d['left_hi']:.3f}")
            out(f"  {n}: panel RIGHT of heading (beta < -10 deg, {d['right_n']} frames): "
                f"near fraction cols 0-3 = {d['right_lo']:.3f}, cols 4-7 = {d['right_hi']:.3f}")
            out(f"  {n}: centroid column vs beta slope = {d['slope']:+.4f} col/deg "
                f"({d['n_partial']} frames; canonical expects {-1 / 5.625:+.4f})")
            out(f"  {n}: sweep: corr(d centroid, d yaw) = {d['sweep_corr']:+.3f}, "
                f"gain = {d['sweep_gain']:+.4f} col per deg of CCW yaw")
    else:
        out("\n== 2. skipped: no rotate runs")

    if runs.approach:
        out("\n== 3. Slant range vs perpendicular depth (approach runs, panel 0.35-0.8 m, |yaw| < 10 deg, rows 1-6)")
        rm = range_models(runs.approach, root)
        r = rm["ratio"]
        out(f"frames: {rm['frames']}")
        out("  ratio to columns 3-4 of the same row and frame, medians:")
        out("  col    n  measured  slant  depth   RMS(slant)  RMS(depth)")
        for j, c in enumerate(r["per_col"]):
            out(f"  {j:3d} {c['n']:5d}   {c['measured']:.3f}   {c['slant']:.3f}  {c['depth']:.3f}"
                f"    {c['rms_slant']:.4f}      {c['rms_depth']:.4f}")
        out(f"  edge columns 0,1,6,7 pooled ({r['n_edge']} zones): RMS ratio residual "
            f"slant {r['rms_slant']:.4f}, depth {r['rms_depth']:.4f}")
        a = rm["absolute"]
        out(f"  absolute, edge columns ({a['n']} zones):")
        for key in ("slant", "depth"):
            out(f"    {key:5s}: fitted offset {a[key]['offset']:+.3f} m, RMS residual "
                f"{a[key]['rms']:.4f} m, median |residual| {a[key]['mae']:.4f} m")
    else:
        out("\n== 3. skipped: no approach runs")

    out("\n== 4. Moving-object detector (front sensor, HeuristicSettings.as_written(), reset after each hit)")
    pol = Path(__file__).resolve().parents[2] / "policy"
    for f in ("moving.py", "clustering.py", "settings.py"):
        if (pol / f).is_file():
            out(f"  policy/{f} sha1 {hashlib.sha1((pol / f).read_bytes()).hexdigest()[:10]}")
    names = list(runs.rotate) + list(runs.person) + list(runs.object)
    if not names:
        out("  skipped: no rotate, person or object runs")
        return 0
    rows = detection_table(names, root)
    out(f"  {'run':4s} {'min':>5s} {'det':>4s} {'det/min':>8s} {'air min':>7s} {'air det':>7s} {'air/min':>7s}")
    for n, r in rows.items():
        out(f"  {n:4s} {r['minutes']:5.2f} {r['count']:4d} {r['per_min']:8.2f} "
            f"{r['air_minutes']:7.2f} {r['air_count']:7d} {r['air_per_min']:7.2f}")
    if runs.rotate:
        c, m, pm = pooled(rows, runs.rotate)
        lo, hi = poisson_interval(c, m)
        out(f"  Rotate pooled: {c} false detections in {m:.2f} min = {pm:.2f} per min "
            f"(95 % Poisson interval {lo:.1f}-{hi:.1f} per min)")
    if runs.object:
        c, m, pm = pooled(rows, runs.object)
        out(f"  Object runs without people pooled: {c} in {m:.2f} min = {pm:.2f} per min")
    for n in runs.person:
        o = rows[n]
        rec = o["rec"]
        out(f"  {n} (person): {o['count']} detections in {o['minutes']:.2f} min = {o['per_min']:.2f} per min; "
            f"Vicon bodies: {sorted(rec.vicon)}")
        ts = rec.t[o["hits"]] - rec.t[0]
        out(f"  {n} detection times (s from start): {np.round(ts, 1)}")
        pf = person_frames(rec)
        tp = rec.t[pf]
        edges = np.flatnonzero(np.diff(tp) > 1.0)
        starts = np.r_[tp[:1], tp[edges + 1]] - rec.t[0]
        ends = np.r_[tp[edges], tp[-1:]] - rec.t[0]
        out(f"  {n} person-in-view frames (drone still, object < 2.5 m): {int(pf.sum())}, "
            f"episodes (s): {[f'{a:.1f}-{b:.1f}' for a, b in zip(starts, ends)]}")
        inside = near_in_time(rec.t[o['hits']], tp)
        out(f"  {n} detections within 1 s of a person-in-view frame: {int(inside.sum())} of {o['count']} "
            f"(these windows cover {near_in_time(rec.t, tp).mean():.0%} of the recording); others at "
            f"{np.round(ts[~inside], 1)}")
    return 0
