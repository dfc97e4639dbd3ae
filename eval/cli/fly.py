"""``catchme fly``: fly the onboard app from the ground and log what it did;
read such logs (and simulated episodes written in the same format) into one
table.

``catchme fly record --uri URI --out LOG.npz`` connects with cflib, checks
that the drone runs the catchme app, sets ``catchme.height`` and
``catchme.policy`` (0 with ``--dry-run``), logs the app's and the
estimator's variables (the blocks of :data:`LOG_BLOCKS`), arms the app
(``catchme.arm`` = 1) for ``--duration`` seconds, disarms it (the app lands)
and waits for the landing; Ctrl-C disarms at once, a second Ctrl-C sets
``catchme.stop`` (motors off). The log holds every logged variable on the
time stamps of its block, the parameters set and the firmware's answers.

``catchme fly convert SIM_DIR --out LOG.npz`` writes a simulated episode
(``catchme sim --out SIM_DIR``) in the same format: the simulator's pose and
velocity as the estimate, the policy's commands as the setpoints, its state
as the status bits, the nearest valid zone per sensor from its frames, the
person's position (which a real flight has only with motion capture).

``catchme fly report LOG...`` prints one row per log: airborne time, time
flying the step's command, detections, escapes (the avoiding bit's episodes)
with their peak and mean speed and their body-frame direction, the nearest
range the sensors saw and the time within 1.0 m and 0.5 m of it (the drone's
view of the separation the thesis's Vicon tables give), the true separation
when the log has the person, and the step's time.

The log's frames are summarised as the app logs them (per sensor the nearest
valid zone and its range, ``catchmeTof.near*``): the full 4 x 8 x 8 frame sets
at 15 Hz do not fit the firmware's log blocks over the radio.
"""
from __future__ import annotations

import argparse
import json
import math
import time

from catchme.eval.errors import UserError

FORMAT = "catchme-fly/1"

#: cflib log blocks (each at most 26 bytes of data, the firmware's limit):
#: name -> [(column, log variable, cflib type)]
LOG_BLOCKS = {
    "pose": [("x", "stateEstimate.x", "float"), ("y", "stateEstimate.y", "float"),
             ("z", "stateEstimate.z", "float"), ("yaw_deg", "stateEstimate.yaw", "float"),
             ("phase", "catchme.phase", "uint8_t"), ("live", "catchme.live", "uint8_t")],
    "motion": [("vx", "stateEstimate.vx", "float"), ("vy", "stateEstimate.vy", "float"),
               ("sp_vx", "catchme.vx", "float"), ("sp_vy", "catchme.vy", "float"),
               ("sp_yaw_rate_dps", "catchme.yawRate", "float"), ("sp_z", "catchme.z", "float")],
    "decision": [("status", "catchme.status", "uint32_t"), ("blocked", "catchme.blocked", "uint32_t"),
                 ("belief_vx", "catchme.beliefVx", "float"), ("belief_vy", "catchme.beliefVy", "float"),
                 ("frame_age_ms", "catchme.frameAge", "uint16_t"), ("step_us", "catchme.stepUs", "uint16_t")],
    "frames": [*[(f"near{s}", f"catchmeTof.near{s}", "uint8_t") for s in range(4)],
               *[(f"near_m{s}", f"catchmeTof.nearM{s}", "float") for s in range(4)]],
}
SIZES = {"float": 4, "uint8_t": 1, "uint16_t": 2, "uint32_t": 4}
PHASES = ("IDLE", "TAKEOFF", "RUN", "HOLD", "LAND", "DONE", "YIELDED", "STOPPED")
FLYING = (1, 2, 3, 4)
ST_FOCUS, ST_DETECTED, ST_AVOIDING = 1, 2, 4


# ---- the log file ------------------------------------------------------------

def write_log(path, columns: dict, meta: dict) -> None:
    """``columns``: name -> array on the common time base ``t`` (s)."""
    import numpy as np
    arrays = {k: np.asarray(v) for k, v in columns.items()}
    np.savez_compressed(path, meta=json.dumps({"format": FORMAT, **meta}), **arrays)


def read_log(path) -> tuple[dict, dict]:
    """(columns, meta) of a log; a file that is not one is a UserError."""
    import numpy as np
    try:
        with np.load(path, allow_pickle=False) as d:
            meta = json.loads(str(d["meta"]))
            cols = {k: d[k] for k in d.files if k != "meta"}
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except (OSError, ValueError, KeyError) as e:
        raise UserError(f"{path}: not a catchme fly log ({type(e).__name__})") from None
    if meta.get("format") != FORMAT or "t" not in cols:
        raise UserError(f"{path}: not a {FORMAT} log (format {meta.get('format')!r})")
    return cols, meta


def merge_blocks(blocks: dict) -> dict:
    """Per-block rows [(t_ms, {var: value})] onto the first block's times
    (each other block's latest row at or before each time; NaN before its first)."""
    import numpy as np
    base = blocks.get("pose") or next(iter(blocks.values()), [])
    t = np.array([r[0] for r in base], dtype=float)
    cols = {"t": (t - t[0]) / 1000.0 if len(t) else t}
    for name, spec in LOG_BLOCKS.items():
        rows = blocks.get(name, [])
        bt = np.array([r[0] for r in rows], dtype=float)
        idx = np.searchsorted(bt, t, side="right") - 1 if len(bt) else np.full(len(t), -1)
        for col, var, _ in spec:
            vals = np.array([r[1].get(var, np.nan) for r in rows], dtype=float)
            cols[col] = np.where(idx >= 0, vals[np.clip(idx, 0, None)] if len(vals) else np.nan, np.nan)
    return cols


# ---- flying (cflib) ----------------------------------------------------------

def _cflib():
    try:
        import cflib.crtp
        from cflib.crazyflie import Crazyflie
        from cflib.crazyflie.log import LogConfig
        from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
    except ImportError:
        raise UserError("cflib is not installed: pip install cflib (Bitcraze's Python library)") from None
    return cflib.crtp, Crazyflie, LogConfig, SyncCrazyflie


def record(uri: str, out, duration: float, height: float, dry_run: bool, period_ms: int = 100,
           land_timeout: float = 15.0, libs=None, clock=time.monotonic, sleep=time.sleep) -> dict:
    """Fly and log (see the module's docstring); ``libs`` replaces cflib's
    (crtp, Crazyflie, LogConfig, SyncCrazyflie) in tests."""
    crtp, Crazyflie, LogConfig, SyncCrazyflie = libs or _cflib()
    crtp.init_drivers()
    blocks = {name: [] for name in LOG_BLOCKS}
    with SyncCrazyflie(uri, cf=Crazyflie(rw_cache="./cache")) as scf:
        cf = scf.cf
        toc = cf.param.toc.toc
        if "catchme" not in toc or "arm" not in toc["catchme"]:
            raise UserError(f"{uri}: the drone does not run the catchme app (no parameter catchme.arm); "
                            "flash it first (docs/onboard.md)")
        configs = []
        for name, spec in LOG_BLOCKS.items():
            assert sum(SIZES[t] for _, _, t in spec) <= 26, name
            lc = LogConfig(name=f"catchme_{name}", period_in_ms=period_ms)
            for _, var, typ in spec:
                lc.add_variable(var, typ)
            lc.data_received_cb.add_callback(lambda ts, data, conf, name=name: blocks[name].append((ts, dict(data))))
            cf.log.add_config(lc)
            configs.append(lc)
        params = {"catchme.height": str(float(height)), "catchme.policy": "0" if dry_run else "1",
                  "catchme.stop": "0"}
        for k, v in params.items():
            cf.param.set_value(k, v)
        for lc in configs:
            lc.start()
        stops = 0
        t0 = clock()
        try:
            cf.param.set_value("catchme.arm", "1")
            while clock() - t0 < duration:
                sleep(0.1)
        except KeyboardInterrupt:
            stops = 1
        cf.param.set_value("catchme.arm", "0")  # the app lands
        t1 = clock()
        try:
            while clock() - t1 < land_timeout:
                last = blocks["pose"][-1][1].get("catchme.phase") if blocks["pose"] else None
                if last in (0, 5, 7) and clock() - t1 > 0.5:
                    break
                sleep(0.1)
        except KeyboardInterrupt:
            cf.param.set_value("catchme.stop", "1")  # motors off at once
            stops = 2
        for lc in configs:
            lc.stop()
    cols = merge_blocks(blocks)
    meta = {"source": "crazyflie", "uri": uri, "params": params, "duration": duration, "period_ms": period_ms,
            "interrupted": stops, "rows": {k: len(v) for k, v in blocks.items()}}
    write_log(out, cols, meta)
    return {"rows": len(cols["t"]), "interrupted": stops}


# ---- simulated episodes in the same format ----------------------------------

def nearest_zones(frames):
    """Per frame set and sensor: the nearest valid zone (row * 8 + col; 255 none) and its range."""
    import numpy as np
    f = np.asarray(frames, dtype=float).reshape(len(frames), 4, 64)
    ok = np.isfinite(f) & (f > 0)
    d = np.where(ok, f, np.inf)
    idx = d.argmin(axis=2)
    rng = d.min(axis=2)
    none = ~ok.any(axis=2)
    return np.where(none, 255, idx), np.where(none, np.nan, rng)


def from_sim(sim_dir) -> tuple[dict, dict]:
    """(columns, meta) of a simulated episode (``catchme sim --out SIM_DIR``), at its frame times."""
    import numpy as np
    from pathlib import Path
    d = Path(sim_dir)
    try:
        tr = np.load(d / "trajectory.npz", allow_pickle=False)
    except FileNotFoundError:
        raise UserError(f"{d}: no trajectory.npz (write one with catchme sim --out {d})") from None
    except (OSError, ValueError) as e:
        raise UserError(f"{d}/trajectory.npz: unreadable ({type(e).__name__})") from None
    ft, t = tr["frame_t"], tr["t"]
    i = np.clip(np.searchsorted(t, ft), 0, len(t) - 1)
    pose, vel, cmd = tr["pose"][i], tr["velocity"][i], tr["commands"]
    state = tr["diag_state"] if "diag_state" in tr.files else np.array(["SEARCH"] * len(ft))
    just = tr["diag_just_detected"].astype(bool) if "diag_just_detected" in tr.files else np.zeros(len(ft), bool)
    focus = np.array([str(s).upper() == "FOCUS" for s in state])
    avoiding = np.hypot(cmd[:, 0], cmd[:, 1]) > 0.05
    status = focus * ST_FOCUS + just * ST_DETECTED + avoiding * ST_AVOIDING
    near, near_m = nearest_zones(tr["frames"])
    yaw = pose[:, 3]
    c, s = np.cos(yaw), np.sin(yaw)
    cols = {"t": ft - ft[0], "x": pose[:, 0], "y": pose[:, 1], "z": pose[:, 2], "yaw_deg": np.degrees(yaw),
            "phase": np.full(len(ft), 2), "live": np.full(len(ft), 15),
            "vx": vel[:, 0], "vy": vel[:, 1], "sp_vx": cmd[:, 0], "sp_vy": cmd[:, 1],
            "sp_yaw_rate_dps": np.degrees(cmd[:, 2]), "sp_z": pose[:, 2], "status": status.astype(np.uint32),
            "blocked": np.zeros(len(ft), np.uint32), "belief_vx": c * vel[:, 0] + s * vel[:, 1],
            "belief_vy": -s * vel[:, 0] + c * vel[:, 1], "frame_age_ms": np.zeros(len(ft)),
            "step_us": np.full(len(ft), np.nan)}
    for k in range(4):
        cols[f"near{k}"], cols[f"near_m{k}"] = near[:, k], near_m[:, k]
    if "people" in tr.files and tr["people"].size:
        cols["person_x"], cols["person_y"] = tr["people"][i, 0, 0], tr["people"][i, 0, 1]
    summary = {}
    try:
        summary = json.loads((d / "summary.json").read_text())
    except (OSError, ValueError):
        pass
    meta = {"source": "simulator", "sim_dir": str(d), "outcome": summary.get("outcome"),
            "produced_by": summary.get("produced_by")}
    return cols, meta


# ---- the table -----------------------------------------------------------------

def _episodes(mask, t):
    """(start, end) times of the runs of True in mask."""
    out, start = [], None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if not m and start is not None:
            out.append((start, k - 1))
            start = None
    if start is not None:
        out.append((start, len(mask) - 1))
    return [(t[a], t[b] + (t[1] - t[0] if len(t) > 1 else 0.0), a, b) for a, b in out]


def flight_row(cols: dict, meta: dict) -> dict:
    """The numbers of one log."""
    import numpy as np
    t = np.asarray(cols["t"], float)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    phase = np.nan_to_num(np.asarray(cols["phase"], float), nan=-1).astype(int)
    status = np.nan_to_num(np.asarray(cols["status"], float)).astype(np.int64)
    flying = np.isin(phase, FLYING)
    run = phase == 2
    flown = run & (np.hypot(cols["sp_vx"], cols["sp_vy"]) > 0)
    speed = np.hypot(cols["vx"], cols["vy"])
    avoid = (status & ST_AVOIDING) != 0
    escapes = [(a, b) for _, _, a, b in _episodes(avoid & run, t)]
    peaks = [float(np.nanmax(speed[a:b + 1])) for a, b in escapes]
    means = [float(np.nanmean(speed[a:b + 1])) for a, b in escapes]
    angles = [float(np.degrees(np.arctan2(np.nanmean(cols["sp_vy"][a:b + 1]), np.nanmean(cols["sp_vx"][a:b + 1]))))
              for a, b in escapes]
    near = np.nanmin(np.stack([np.asarray(cols[f"near_m{k}"], float) for k in range(4)]), axis=0) \
        if all(f"near_m{k}" in cols for k in range(4)) else np.full(len(t), np.nan)
    near = np.where(flying, near, np.nan)
    row = {"log": meta.get("uri") or meta.get("sim_dir") or "?", "source": meta.get("source", "?"),
           "airborne_s": float(dt[flying].sum()), "flown_s": float(dt[flown].sum()),
           "detections": int(((status & ST_DETECTED) != 0).sum()),
           "focus_s": float(dt[((status & ST_FOCUS) != 0) & run].sum()),
           "escapes": len(escapes), "escape_peak": max(peaks) if peaks else math.nan,
           "escape_mean": float(np.mean(means)) if means else math.nan,
           "escape_angle": float(np.median(angles)) if angles else math.nan,
           "near_min": float(np.nanmin(near)) if np.isfinite(near).any() else math.nan,
           "within_1m_s": float(dt[near < 1.0].sum()), "within_1m_n": len(_episodes(near < 1.0, t)),
           "within_05m_s": float(dt[near < 0.5].sum()), "within_05m_n": len(_episodes(near < 0.5, t)),
           "step_us_max": float(np.nanmax(cols["step_us"])) if np.isfinite(cols["step_us"]).any() else math.nan,
           "last_phase": PHASES[phase[-1]] if 0 <= phase[-1] < len(PHASES) else "?"}
    if "person_x" in cols:
        sep = np.hypot(cols["person_x"] - cols["x"], cols["person_y"] - cols["y"])
        row["separation_min"] = float(np.nanmin(np.where(flying, sep, np.nan)))
    else:
        row["separation_min"] = math.nan
    return row


COLUMNS = [("log", "log", "{}"), ("source", "source", "{}"), ("airborne (s)", "airborne_s", "{:.1f}"),
           ("flying the step (s)", "flown_s", "{:.1f}"), ("detections", "detections", "{}"),
           ("FOCUS (s)", "focus_s", "{:.1f}"), ("escapes", "escapes", "{}"),
           ("escape peak / mean (m/s)", ("escape_peak", "escape_mean"), "{:.2f} / {:.2f}"),
           ("escape direction (deg, body)", "escape_angle", "{:.0f}"),
           ("nearest range min (m)", "near_min", "{:.2f}"),
           ("within 1.0 m (s, episodes)", ("within_1m_s", "within_1m_n"), "{:.1f} ({})"),
           ("within 0.5 m (s, episodes)", ("within_05m_s", "within_05m_n"), "{:.1f} ({})"),
           ("true separation min (m)", "separation_min", "{:.2f}"), ("step max (us)", "step_us_max", "{:.0f}"),
           ("last phase", "last_phase", "{}")]


def table(rows: list) -> str:
    """The Markdown table of :func:`flight_row` rows."""
    def cell(r, key, fmt):
        vals = [r[k] for k in key] if isinstance(key, tuple) else [r[key]]
        if any(isinstance(v, float) and not math.isfinite(v) for v in vals):
            return "-"
        return fmt.format(*vals)
    head = "| " + " | ".join(c for c, _, _ in COLUMNS) + " |"
    lines = [head, "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell(r, k, f) for _, k, f in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)


# ---- the command ---------------------------------------------------------------

def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def _run(args) -> int:
    from pathlib import Path
    if args.action == "record":
        if not args.uri or not args.out:
            raise UserError("record needs --uri URI and --out LOG.npz")
        if not 0.2 <= args.height <= 1.5:
            raise UserError(f"--height {args.height}: the app flies between 0.2 and 1.5 m")
        r = record(args.uri, args.out, args.duration, args.height, args.dry_run)
        print(f"logged {r['rows']} rows to {args.out}" + (" (interrupted)" if r["interrupted"] else ""))
        return 0
    if args.action == "convert":
        if len(args.paths) != 1 or not args.out:
            raise UserError("convert needs one SIM_DIR and --out LOG.npz")
        cols, meta = from_sim(args.paths[0])
        write_log(args.out, cols, meta)
        print(f"wrote {args.out}: {len(cols['t'])} frames of {args.paths[0]} in the {FORMAT} format")
        return 0
    if not args.paths:
        raise UserError("report needs one or more LOG.npz")
    rows = []
    for p in args.paths:
        cols, meta = read_log(Path(p))
        r = flight_row(cols, meta)
        r["log"] = Path(p).name
        rows.append(r)
    print(table(rows))
    return 0


def register(subparsers) -> None:
    """Add the ``fly`` command."""
    p = subparsers.add_parser("fly", help="fly the onboard app with cflib and log it; read flight logs into a table",
                              description="record: connect, set parameters, arm the app, log, disarm (cflib); "
                              "convert: a simulated episode into the same log format; report: the table of "
                              "one or more logs (docs/onboard.md).")
    p.add_argument("action", choices=("record", "convert", "report"))
    p.add_argument("paths", nargs="*", help="convert: SIM_DIR (catchme sim --out); report: LOG.npz files")
    p.add_argument("--uri", help="record: the radio address, e.g. radio://0/80/2M/E7E7E7E7E7")
    p.add_argument("--out", help="record, convert: the log file to write")
    p.add_argument("--duration", type=_positive, default=30.0, help="record: seconds armed (default 30)")
    p.add_argument("--height", type=_positive, default=0.7, help="record: catchme.height, m (default 0.7)")
    p.add_argument("--dry-run", action="store_true", help="record: catchme.policy = 0 (hover, the step only logged)")
    p.set_defaults(func=_run)
