"""``catchme flights probe``: why the replayed as-flown drone escapes where it does.

For every recorded avoid-stop / avoid-through run (:mod:`catchme.eval.studies.flight_replay`)
and a list of controlled changes of the replay world (:data:`CHANGES`), flies
the run with the as-flown heuristic and records, besides the replay metrics:

- the simulated drone's first escape command (the first frame with a nonzero
  velocity), its direction relative to the person's walk over the 0.5 s
  before it (0 = straight away, positive = to the walker's left, as the
  escape angle), the segment flown, the segment of the maximum PoC (the
  threat), whether the opposite rule fired, the segment remembered from the
  frame before (the regularisation's memory) and the smoothed 32-segment PoC;
- the recorded drone's direction when it is first 0.3 m from its hover point,
  on the same reference.

Then, per change, the escape-within-30-degree share and the outcome
agreement of :func:`catchme.eval.studies.flight_replay.summarise`, per seed. A change is one
knob of the world (noise, yaw offset, hover height, person radius, room,
a per-row range bias of the sensor); everything else stays the replay's.
"""
from __future__ import annotations

import math
import re
from pathlib import Path


#: Measured per-row range factor of the VL53L5CX (reading / perpendicular-depth
#: model, normalised to rows 3-4 of the same column and frame; row 0 top), on
#: the flat panel of the matrix-tof Approach runs (341 frames,
#: :func:`row_bias_measured`). Lower rows read short.
ROW_FACTOR = (1.0018, 0.9967, 1.0022, 1.0021, 0.9979, 0.9955, 0.9914, 0.9884)


def _set(text, key, value):
    """Replace ``key = ...`` in the scenario text (first occurrence)."""
    new, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
    if not n:
        raise ValueError(f"no {key} in the scenario")
    return new


def _yaw(delta):
    def f(text):
        y = float(re.search(r"^yaw_deg = (.*)$", text, re.M).group(1))
        return _set(text, "yaw_deg", f"{y + delta:.2f}")
    return f


def _sensor(keys):
    """Add ``keys`` to the scenario's ``[sensor]`` table (the replay always writes one)."""
    return lambda text: re.sub(r"^\[sensor\].*$", lambda m: m.group(0) + "\n" + keys, text, count=1, flags=re.M)


#: name -> (scenario text transform, frame transform or None, what it tests).
CHANGES = {
    "baseline": (lambda t: t, None, "the replay (deck tilted as the recorded drone hovered)"),
    "no-noise": (_sensor("noise_rel = 0.0\np_dropout = 0.0"), None,
                 "range noise and dropouts off: is the choice a noise tie?"),
    "yaw+10": (_yaw(10.0), None, "start yaw 10 deg CCW (the offset's spread is 9 deg)"),
    "yaw-10": (_yaw(-10.0), None, "start yaw 10 deg CW"),
    "height-0.72": (lambda t: _set(t, "height", "0.72"), None, "hover at the C app's 0.7 m (logs 0.72)"),
    "height-1.0": (lambda t: _set(t, "height", "1.0"), None, "hover at the scenarios' 1.0 m"),
    "radius-0.15": (lambda t: _set(t, "radius", "0.15"), None, "a narrower person"),
    "radius-0.28": (lambda t: _set(t, "radius", "0.28"), None, "a wider person"),
    "open-room": (lambda t: _set(t, "rectangle", "[-20.0, -20.0, 20.0, 20.0]"), None,
                  "no walls within the sensors' range: the quiet frames' memory"),
    "level-deck": (lambda t: _set(_set(t, "trim_front_deg", "0.0"), "trim_left_deg", "0.0"), None,
                   "the deck level (the replay before its hover tilt, commit 95aeff7)"),
    "roll-only": (lambda t: _set(t, "trim_front_deg", "0.0"), None,
                  "only the recorded tilt toward the left sensor"),
    "pitch-only": (lambda t: _set(t, "trim_left_deg", "0.0"), None,
                   "only the recorded tilt toward the front sensor"),
    "row-bias": (lambda t: t, "row_factor", "lower rows read short as on the matrix-tof panel (ROW_FACTOR)"),
    "row-bias-flipped": (lambda t: t, "row_factor_flipped", "the same bias on the upper rows"),
}


class _FramePolicy:
    """A policy that sees frames multiplied by a per-row factor (a controlled sensor change)."""

    def __init__(self, inner, factor):
        import numpy as np

        self.inner = inner
        self.factor = np.asarray(factor, float)[None, :, None]

    def reset(self):
        self.inner.reset()

    def step(self, frames, yaw, t):
        return self.inner.step(self.factor * frames, yaw, t)  # frames: the runner's ndarray

    def diagnostics(self):
        return self.inner.diagnostics()


def _rel(angle, walk):
    return float((math.degrees(angle - walk) + 180.0) % 360.0 - 180.0)


def _walk(helmet, t):
    import numpy as np

    hx = np.interp([t - 0.5, t], helmet[:, 0], helmet[:, 1])
    hy = np.interp([t - 0.5, t], helmet[:, 0], helmet[:, 2])
    return math.atan2(hy[1] - hy[0], hx[1] - hx[0])


def recorded_first(run, move=0.3):
    """The recorded drone's direction (deg, relative to the walk) when first
    ``move`` m from its hover point after the reaction - 0.5 s; None if never."""
    import numpy as np

    from catchme.eval.studies import flight_replay as fr
    rec = fr.recorded_metrics(run)
    if rec["reaction_time"] is None:
        return None
    d, ref = run.drone, np.asarray(run.hover[:2])
    far = np.flatnonzero((d[:, 0] > rec["reaction_time"] - 0.5)
                         & (np.hypot(d[:, 1] - ref[0], d[:, 2] - ref[1]) > move))
    if not far.size:
        return None
    k = far[0]
    return _rel(math.atan2(d[k, 2] - ref[1], d[k, 1] - ref[0]), _walk(run.helmet, rec["reaction_time"]))


def first_escape(traj, run) -> dict | None:
    """The simulated drone's first escape command and the decision behind it."""
    import numpy as np

    moving = [i for i, c in enumerate(traj.commands) if np.isfinite(c[0]) and math.hypot(c[0], c[1]) > 0]
    if not moving:
        return None
    k = moving[0]
    t = float(traj.frame_t[k])
    i = min(int(np.searchsorted(traj.t, t)), len(traj.t) - 1)
    yaw = traj.pose[i, 3]
    c = traj.commands[k]
    d = traj.diagnostics[k]
    prev = traj.diagnostics[k - 1] if k > 0 else {}
    px, py = traj.people[i, 0]
    return {"t": t, "direction_deg": _rel(math.atan2(c[1], c[0]) + yaw, _walk(run.helmet, t)),
            "segment": d.get("segment"), "min_segment": d.get("min_segment"), "threat": d.get("threat"), "opposite": d.get("opposite"),
            "remembered": prev.get("segment_memory"), "max_poc": d.get("max_poc"),
            "person_bearing_deg": _rel(math.atan2(py - traj.pose[i, 1], px - traj.pose[i, 0]), yaw),
            "smoothed": None if d.get("smoothed") is None else [round(float(x), 3) for x in d["smoothed"]]}


class _DiagPolicy:
    """The heuristic, with the decision's threat, opposite flag and memory in its diagnostics."""

    def __init__(self, inner):
        self.inner = inner

    def reset(self):
        self.inner.reset()

    def step(self, frames, yaw, t):
        return self.inner.step(frames, yaw, t)

    def diagnostics(self):
        out = self.inner.diagnostics()
        d = self.inner.decision
        out["threat"] = None if d is None else d.threat
        out["opposite"] = None if d is None else bool(d.opposite)
        state = getattr(self.inner.decider, "state", None)
        out["segment_memory"] = getattr(state, "previous", None)
        return out


def probe(changes, seeds, root=None, folder=None, runs=None) -> dict:
    """Fly every avoidance run (or ``runs``) under each change and seed; see the module docstring."""

    import tempfile

    from catchme.eval.studies import flight_replay as fr
    from catchme.eval.data import flights
    from catchme.eval.sim import load, run_episode
    from catchme.policy import HeuristicPolicy, HeuristicSettings, Variant

    every = [n for n in flights.list_runs(root) if flights.group_of(n) in fr.GROUPS]
    prepared = {n: fr.prepare(flights.load_run(n, root), math.radians(flights.YAW_OFFSET_DEG)) for n in every}
    rect = fr.room(prepared.values())  # measured on every avoidance log, as the replay
    names = every if runs is None else list(runs)
    folder = Path(folder or tempfile.mkdtemp(prefix="catchme-probe-"))
    out = {"seeds": list(seeds), "changes": {}}
    base = {n: fr.write_run(prepared[n], rect, folder) for n in names}

    recorded = {n: fr.recorded_metrics(prepared[n]) for n in names}
    first_rec = {n: recorded_first(prepared[n]) for n in names}
    for ch in changes:
        text_fn, frame_fn, what = CHANGES[ch]
        per_seed, runs = [], {}
        for seed in seeds:
            rows = []
            for n in names:
                path = folder / f"{n}-{ch}.toml"
                path.write_text(text_fn(base[n].read_text()))
                sc = load(path)
                pol = _DiagPolicy(HeuristicPolicy(HeuristicSettings.as_flown(), Variant("avoid")))
                if frame_fn == "row_factor":
                    pol = _FramePolicy(pol, ROW_FACTOR)
                elif frame_fn == "row_factor_flipped":
                    pol = _FramePolicy(pol, ROW_FACTOR[::-1])
                traj = run_episode(sc, pol, seed, log_frames=False)
                sim = fr.simulated_metrics(traj, prepared[n])
                rows.append({"run": n, "recorded": recorded[n], "simulated": sim,
                             **fr.compare(recorded[n], sim)})
                runs.setdefault(n, []).append({"seed": seed, "first": first_escape(traj, prepared[n]),
                                               "escape_deg": sim["escape_angle_deg"],
                                               "outcome": sim["sim_outcome"]})
            s = fr.summarise(rows)
            per_seed.append({"seed": seed, "escape_within_30_share": s["escape_within_30_share"],
                             "outcome_agreement": s["outcome_agreement"],
                             "median_reaction_error": s["median_reaction_error"]})
        out["changes"][ch] = {"what": what, "per_seed": per_seed, "runs": runs}
    out["recorded"] = {n: {"first_0.3m_deg": first_rec[n], "escape_deg": recorded[n]["escape_angle_deg"],
                           "crashed": recorded[n]["crashed"], "hover_tilt_front_deg": prepared[n].tilt[0],
                           "hover_tilt_left_deg": prepared[n].tilt[1]} for n in names}
    return out


def row_bias_measured(root=None) -> dict:
    """The per-row range factor of :data:`ROW_FACTOR`, measured again on the
    matrix-tof Approach recordings (flat panel, sensor 0.35-0.8 m from it,
    within 10 deg of head-on): per row the median of reading / depth model,
    each normalised to rows 3-4 of the same column and frame."""
    import numpy as np

    from catchme.eval.studies import recordings_check as rc
    from catchme.eval.data.recording_runs import default_roles
    from catchme.eval.data.recordings import data_root

    root = root or data_root()
    rays = rc.zone_rays()
    ms, ds = [], []
    for n in default_roles(root)["approach"]:
        rec = rc.load_run(n, root)
        if rec.vicon is None or "Surface" not in rec.vicon or "Drone" not in rec.vicon:
            continue
        pos, rot = rc.pose_at(rec.vicon["Drone"], rec.t)
        face_x = rec.vicon["Surface"].pos[:, 0].mean()
        dist = face_x - (pos + rot[:, :, 0] * rc.SENSOR_OFFSET)[:, 0]
        rel_yaw = np.rad2deg(np.arctan2(rot[:, 1, 0], rot[:, 0, 0]))
        for k in np.flatnonzero((dist > 0.35) & (dist < 0.8) & (np.abs(rel_yaw) < 10) & (pos[:, 2] > 0.25)):
            w = rays @ rot[k].T
            s = dist[k] / w[..., 0]
            ms.append(rec.frames[k])
            ds.append(s * (w @ rot[k][:, 0]))
    m, d = np.array(ms), np.array(ds)

    def norm(a):
        return a / a[:, 3:5, :].mean(axis=1, keepdims=True)

    rm, rd = norm(m), norm(d)
    rows = []
    for i in range(8):
        q = np.isfinite(rm[:, i]) & (np.abs(rm[:, i] - rd[:, i]) < 0.15)
        rows.append({"row": i, "zones": int(q.sum()), "factor": float(np.median((rm[:, i] / rd[:, i])[q]))})
    return {"frames": len(m), "rows": rows}


def stop_overshoot(root=None) -> list[dict]:
    """Per avoid-stop run: how far the person walked past the drone's hover point
    (along the approach, first helmet sample to hover point; m, positive past it),
    the speed of the run-in (:func:`catchme.eval.data.flights.thesis_speed`, corrected) and
    the recorded outcome."""
    import numpy as np

    from catchme.eval.studies import flight_replay as fr
    from catchme.eval.data import flights

    out = []
    for n in flights.list_runs(root):
        if flights.group_of(n) != "avoid-stop":
            continue
        f = flights.load_run(n, root)
        run = fr.prepare(f, math.radians(flights.YAW_OFFSET_DEG))
        h, hv = run.helmet[:, 1:3], np.asarray(run.hover[:2])
        u = (hv - h[0]) / np.linalg.norm(hv - h[0])
        sp = flights.thesis_speed(f)
        out.append({"run": n, "past_hover_m": float(((h - hv) @ u).max()),
                    "speed": None if sp is None else sp["corrected"], "crashed": bool(run.outcome["crashed"])})
    return out


def _m(x):
    return "-" if x is None else f"{x:.2f}"


def _p(x):
    return "-" if x is None else f"{x:.0%}"


def markdown(result, runs=True) -> str:
    """Summary per change; then, per run, the first decision of each change (first seed)."""
    seeds = result["seeds"]
    lines = [f"| change | what | escape within 30 deg, seeds {', '.join(map(str, seeds))} "
             "| outcome agreement | median reaction error (m) |", "|---|---|---|---|---|"]
    for ch, v in result["changes"].items():
        ps = v["per_seed"]
        lines.append(f"| {ch} | {v['what']} | {' / '.join(_p(s['escape_within_30_share']) for s in ps)} "
                     f"| {' / '.join(_p(s['outcome_agreement']) for s in ps)} "
                     f"| {' / '.join(_m(s['median_reaction_error']) for s in ps)} |")
    if "row_bias" in result:
        rb = result["row_bias"]
        lines += ["", f"Row factor on the matrix-tof panel ({rb['frames']} frames): "
                  + ", ".join(f"row {r['row']} {r['factor']:.4f} ({r['zones']})" for r in rb["rows"])]
    if "overshoot" in result:
        parts = [f"{r['run']} {r['past_hover_m']:+.2f} ({_m(r['speed'])}{', crashed' if r['crashed'] else ''})"
                 for r in result["overshoot"]]
        lines += ["", "avoid-stop: the person's farthest point past the drone's hover point (m), corrected "
                  "run-in speed (m/s), recorded crash: " + ", ".join(parts)]
    if not runs:
        return "\n".join(lines) + "\n"
    lines += ["", "Per run, first seed: recorded direction at 0.3 m / escape at 1.5 s (deg); per change the "
              "simulated first escape command's direction, segment flown (threat segment, o = opposite rule, "
              "m = memory kept), escape at 1.5 s", ""]
    chs = list(result["changes"])
    lines += ["| run | recorded | " + " | ".join(chs) + " |", "|---|---|" + "---|" * len(chs)]
    for n, rec in result["recorded"].items():
        cells = []
        for ch in chs:
            r = result["changes"][ch]["runs"][n][0]
            f = r["first"]
            if f is None:
                cells.append("none")
                continue
            tag = "o" if f["opposite"] else ""
            tag += "m" if f["segment"] != f["min_segment"] else ""
            esc = "-" if r["escape_deg"] is None else f"{r['escape_deg']:.0f}"
            cells.append(f"{f['direction_deg']:.0f} s{f['segment']} (t{f['threat']}{tag}) {esc}")
        a = "-" if rec["first_0.3m_deg"] is None else f"{rec['first_0.3m_deg']:.0f}"
        e = "-" if rec["escape_deg"] is None else f"{rec['escape_deg']:.0f}"
        lines.append(f"| {n} | {a} / {e} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
