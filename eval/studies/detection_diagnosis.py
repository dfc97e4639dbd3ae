"""Why the simulated as-flown detector misses a walker that the real one
detected (issue 21, point 2, the diagnosis): measured, nothing changed.

Three parts (docs/simulator.md, "Why the simulated detector misses a walker"):

a. ``range_score`` of a smooth walker's queue against radial speed at 15 Hz,
   with the closed form of the C's rule (``c-app/queue_drone.c``
   mean_Speed_Between_Objects: pairs ``a[i]``, ``a[i+2]`` around the circular
   queue, a pair kept only when ``dist < 0.5f``; ``c-app/mapping.c``
   findMovingObject: score above ``MOVING_OBJECT_DISTANCE_THRESHOLD``).
b. The real recordings: the person's closest range (the as-flown cluster's
   ``min_distance``, the value the C queues) in the person run's person
   frames: its frame-to-frame jitter and lag-1 autocorrelation about a local
   line, its radial speed, how often the person's cluster is not an OBJECT
   (each such frame pads the queue, ``c-app/mapping.c`` mapObjectMovement,
   ``WALL_PUNISH``), the real frame intervals, the hover motion (Vicon), and
   the as-flown detector's statistics: false detections per minute in the
   Rotate runs, time to first detection per person episode, and the anatomy
   of every real detection (what the queue held when it fired).
c. Controlled single-factor changes to the simulator's sensor model for a
   person cylinder (``PERSON_RADIUS``) walking straight at the hovering
   drone's front sensor, and for a rotating drone with a still person (false
   detections). The scene is cast by the simulator's own
   :class:`catchme.eval.sim.sensor.ToFDeck` and noise
   (:func:`catchme.eval.sim.sensor.corrupt`), the frames go through the
   policy's own clustering and :class:`catchme.policy.detector.RangeQueueDetector`
   with ``HeuristicSettings.as_flown()``; the drone's pose is scripted (no
   flight loop), front sensor only, as on the recordings. Every factor is an
   addition in this module: no default of the simulator or the policy is
   touched.

Run ``python -m catchme.eval.studies.detection_diagnosis [--out DIR] [--seeds N]``.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

FRAME_PERIOD = 1.0 / 15.0  # s, the VL53L5CX at 8x8 (thesis-notes 1)
SPEEDS = (0.20, 0.25, 0.30, 0.35, 0.40, 0.42, 0.45, 0.50, 0.55, 0.60, 0.65, 0.80)
WALK_SPEEDS = (0.30, 0.40, 0.45, 0.50, 0.60)  # m/s radial, the logs' walking speeds
ROOM_HALF = 2.8  # m, the O16 background is at about 2.8 m (recordings_common.person_frames)
WALK_TO = 0.6  # m, the person's front surface where a walk ends
#: Where a walk starts (front surface, m): "in view" inside the range where the
#: simulated person is always an OBJECT (a smooth walker, the lead's case);
#: "enters" through the person's range-limit fall-off (2.5 m).
STARTS = {"in view": 1.9, "enters": 2.3}
HOVER_Z = 1.0  # m
ROTATE_RATE = math.radians(60.0)  # rad/s, the Rotate runs' 50 and 70 deg/s
STILL_PERSON = 1.3  # m, the still person's front surface from the drone (false-detection scene)
FALSE_SECONDS = 30.0  # s simulated per seed in the false-detection scene


def _settings():
    from catchme.policy import HeuristicSettings

    return HeuristicSettings.as_flown()


def check_series(x, what: str = "series", min_len: int = 1) -> np.ndarray:
    """``x`` as a 1-d float array; a one-line ValueError when it is empty,
    too short or not finite."""
    a = np.asarray(x, dtype=float).ravel()
    if a.size < min_len:
        raise ValueError(f"{what}: needs at least {min_len} values, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: {int((~np.isfinite(a)).sum())} of {a.size} values are NaN or infinite")
    return a


# ---------------------------------------------------------------- part a


def walker_queue(speed: float, n: int = 20, period: float = FRAME_PERIOD, start: float = 2.0) -> np.ndarray:
    """The queue (oldest first) of a smooth walker approaching at ``speed`` m/s
    seen every ``period`` s: ``start - speed * period * k``, k = 0..n-1."""
    if n < 2 or not period > 0:
        raise ValueError(f"walker_queue: needs n >= 2 and period > 0, got n={n}, period={period}")
    return start - speed * period * np.arange(n)


def score_closed_form(speed: float, n: int = 20, gap: int = 2, pair_max: float = 0.5,
                      nominal: float = 0.05, period: float = FRAME_PERIOD) -> float:
    """``range_score`` of :func:`walker_queue` in closed form.

    The ``n - gap`` pairs inside the queue differ by ``gap * v * T`` each; the
    ``gap`` wrap-around pairs (the last entries against the first) by
    ``(n - gap) * v * T`` each and are dropped when that reaches ``pair_max``.
    Sum over ``(n - 1) * nominal``.
    """
    v = abs(speed)
    inner = (n - gap) * gap * v * period
    wrap_each = (n - gap) * v * period
    wrap = gap * wrap_each if wrap_each < pair_max else 0.0
    return (inner + wrap) / ((n - 1) * nominal)


def speed_table(speeds=SPEEDS, settings=None, period: float = FRAME_PERIOD) -> list[dict]:
    """Part a: score, closed form and firing of a smooth walker per speed."""
    from catchme.policy.detector import range_score

    s = settings or _settings()
    d = s.detector
    rows = []
    for v in speeds:
        q = walker_queue(v, d.queue_length, period)
        sc = range_score(q, d.range_pair_gap, d.range_pair_max, d.range_period, s.single_precision)
        wrap = abs(q[-d.range_pair_gap] - q[0])
        rows.append({"speed": v, "score": sc, "closed": score_closed_form(
            v, d.queue_length, d.range_pair_gap, d.range_pair_max, d.range_period, period),
            "wrap_pair": wrap, "wrap_kept": wrap < d.range_pair_max, "fires": sc > d.speed_threshold})
    return rows


def firing_band(settings=None, period: float = FRAME_PERIOD) -> tuple[float, float, float]:
    """Speeds (m/s) bounding where a smooth walker fires: ``(lo, drop, hi)``;
    it fires for lo < v < drop (wrap pairs kept) and for v > hi (dropped)."""
    s = settings or _settings()
    d = s.detector
    n, g, thr = d.queue_length, d.range_pair_gap, d.speed_threshold
    den = (n - 1) * d.range_period
    lo = thr * den / (2 * g * (n - g) * period)
    drop = d.range_pair_max / ((n - g) * period)
    hi = thr * den / (g * (n - g) * period)
    return lo, drop, hi


# ---------------------------------------------------------------- part b


def jitter_stats(x, window: int = 7) -> dict:
    """Jitter of a range series about a moving straight line.

    Residual of each value from the least-squares line through the
    ``window`` values centred on it (so a steady walk leaves no residual);
    ``sd`` its standard deviation, ``ac1`` its lag-1 autocorrelation,
    ``sd_diff`` the standard deviation of the frame-to-frame difference,
    ``speed`` the median absolute slope (per frame).
    """
    a = check_series(x, "jitter_stats", min_len=window + 2)
    h = window // 2
    k = np.arange(-h, h + 1, dtype=float)
    res, slope = [], []
    for i in range(h, a.size - h):
        w = a[i - h:i + h + 1]
        b = np.dot(k, w - w.mean()) / np.dot(k, k)
        res.append(w[h] - w.mean())
        slope.append(b)
    r = np.asarray(res)
    ac = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if r.size > 2 and r.std() > 1e-9 else 0.0
    return {"n": int(a.size), "sd": float(r.std()), "ac1": ac, "sd_diff": float(np.diff(a).std()),
            "speed": float(np.median(np.abs(slope)))}


def object_segments(values, min_len: int = 9) -> list[np.ndarray]:
    """Runs of consecutive finite values at least ``min_len`` long."""
    a = np.asarray(values, dtype=float)
    ok = np.isfinite(a)
    out, start = [], None
    for i, good in enumerate(np.append(ok, False)):
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start >= min_len:
                out.append(a[start:i])
            start = None
    return out


def pooled_jitter(segments, window: int = 7) -> dict:
    """:func:`jitter_stats` pooled over segments (residuals weighted by count)."""
    stats = [jitter_stats(s, window) for s in segments if len(s) >= window + 2]
    if not stats:
        raise ValueError("pooled_jitter: no segment long enough")
    w = np.array([s["n"] for s in stats], float)

    def avg(key, sq=False):
        v = np.array([s[key] for s in stats])
        return float(np.sqrt(np.average(v ** 2, weights=w)) if sq else np.average(v, weights=w))

    return {"segments": len(stats), "frames": int(w.sum()), "sd": avg("sd", True), "ac1": avg("ac1"),
            "sd_diff": avg("sd_diff", True), "speed": avg("speed")}


def run_lengths(mask) -> np.ndarray:
    """Lengths of the runs of True in a boolean sequence."""
    m = np.asarray(mask, bool).astype(int)
    d = np.diff(np.concatenate([[0], m, [0]]))
    return np.flatnonzero(d == -1) - np.flatnonzero(d == 1)


def person_series(rec, settings=None):
    """The person run's closest range and labels at the person frames.

    Returns
    -------
    dist : numpy.ndarray
        The as-flown cluster's ``min_distance`` where it is an OBJECT, NaN
        elsewhere, shape (N,).
    labels : numpy.ndarray of str
        Cluster label per frame (``none``: nothing valid).
    person : numpy.ndarray of bool
        :func:`catchme.eval.studies.recordings_common.person_frames`.
    """
    from catchme.eval.studies import recordings_perception as rp
    from catchme.eval.studies.recordings_common import person_frames

    s = settings or _settings()
    feats = rp.front_features(rec, s)
    dist = np.array([f.min_distance if f is not None and f.is_object else np.nan for f in feats])
    labels = np.array([f.label.value if f is not None else "none" for f in feats], dtype=object)
    return dist, labels, person_frames(rec)


def episodes(mask, merge: int = 3) -> list[tuple[int, int]]:
    """(first, last) frame of the runs of ``mask``, gaps of ``merge`` frames
    or fewer bridged."""
    idx = np.flatnonzero(np.asarray(mask, bool))
    if idx.size == 0:
        return []
    parts = np.split(idx, np.flatnonzero(np.diff(idx) > merge + 1) + 1)
    return [(int(p[0]), int(p[-1])) for p in parts]


def hit_anatomy(features, settings=None) -> list[dict]:
    """Feed front-sensor features to the as-flown detector (reset after each
    detection, as :func:`recordings_perception.detections`) and describe the
    queue at every detection.

    Per hit: ``frame``, ``score``, ``plateau`` (leading entries equal to the
    oldest: padding of non-object frames), ``net`` (newest minus oldest, m),
    ``wrap_share`` (share of the score from the wrap-around pairs),
    ``kind`` (``jump``: the change sits in the last 3 entries; else ``ramp``).
    """
    from catchme.policy.detector import RangeQueueDetector

    s = settings or _settings()
    d = s.detector
    det = RangeQueueDetector(s)
    out = []
    for k, f in enumerate(features):
        if det.update(None, 0.0, 0.0, features=[f, None, None, None]) == 0:
            q = det.queue(0)
            diff = np.abs(q - np.roll(q, -d.range_pair_gap))
            kept = np.where(diff < d.range_pair_max, diff, 0.0)
            flat = int(np.argmax(np.abs(q - q[0]) > 1e-6)) if np.any(np.abs(q - q[0]) > 1e-6) else len(q)
            out.append({"frame": k, "score": float(det.speeds[0]), "plateau": flat,
                        "net": float(q[-1] - q[0]), "wrap_share": float(kept[-d.range_pair_gap:].sum() / kept.sum()),
                        "kind": "jump" if flat >= len(q) - 3 else "ramp"})
            det.reset()
    return out


def hover_motion(rec, mask) -> dict:
    """The drone's hover motion at ``mask`` frames: Vicon horizontal speed
    along the heading (sd, m/s) and onboard roll/pitch about their mean (sd, deg)."""
    from catchme.eval.studies.recordings_common import pose_at

    d = rec.vicon["Drone"]
    pos, _ = pose_at(d, rec.t)
    vel = np.gradient(pos[:, :2], rec.t, axis=0)
    yaw = rec.yaw_at(rec.t)
    along = vel[:, 0] * np.cos(yaw) + vel[:, 1] * np.sin(yaw)
    a = rec.attitude
    roll = np.interp(rec.t, a.t, a.roll)
    pitch = np.interp(rec.t, a.t, a.pitch)
    m = np.asarray(mask, bool)
    return {"speed_sd": float(along[m].std()), "roll_sd": float(np.degrees(roll[m]).std()),
            "pitch_sd": float(np.degrees(pitch[m]).std())}


@dataclass
class RealFigures:
    """Part b's figures of the real recordings (see :func:`real_figures`)."""

    frame_dt: dict
    jitter: dict
    still_jitter: dict
    non_object_share: float
    non_object_run: float
    labels: dict
    radial_speed: dict
    hover: dict
    rotate_hits: int
    rotate_minutes: float
    episodes: list
    hits: list
    rotate_phase_hits: int = 0
    rotate_phase_minutes: float = 0.0
    rotate_hit_heights: tuple = ()


def real_figures(root=None, settings=None) -> RealFigures:
    """Part b on the recordings in ``root`` (default: the shared data)."""
    from catchme.eval.data.recording_runs import resolve
    from catchme.eval.studies import recordings_perception as rp
    from catchme.eval.studies.recordings_common import load_run
    from catchme.eval.data.recordings import data_root

    s = settings or _settings()
    root = root or data_root()
    if root is None:
        raise FileNotFoundError("no recordings: set CATCHME_SHARED to the folder holding data/matrix-tof-flights")
    runs = resolve(root, {})
    if not runs.person:
        raise FileNotFoundError(f"no person run in {root}")
    dts, segs, still, labs, speeds, hits, eps = [], [], [], [], [], [], []
    non_obj, lengths, hov = [], [], []
    for name in runs.person:
        rec = load_run(name, runs.root)
        dts.append(np.diff(rec.t))
        dist, labels, pf = person_series(rec, s)
        seg = object_segments(np.where(pf, dist, np.nan))
        segs += seg
        for x in seg:
            st = jitter_stats(x)
            speeds.append(st["speed"] / FRAME_PERIOD)
            if st["speed"] / FRAME_PERIOD < 0.15:
                still.append(x)
        labs += list(labels[pf])
        no = pf & (labels != "object")
        non_obj.append(no[pf])
        lengths += list(run_lengths(no))
        hov.append(hover_motion(rec, pf))
        feats = rp.front_features(rec, s)
        an = hit_anatomy(feats, s)
        hf = np.array([h["frame"] for h in an], int)
        for h in an:
            h["run"] = name
            h["in_view"] = bool(pf[max(0, h["frame"] - 15):h["frame"] + 16].any())
        hits += an
        for a, b in episodes(pf):
            first = hf[(hf >= a - 3) & (hf <= b + 3)]
            eps.append({"run": name, "start": float(rec.t[a] - rec.t[0]), "length": float(rec.t[b] - rec.t[a]),
                        "detect": float(rec.t[first[0]] - rec.t[a]) if first.size else None})
    rot_hits, rot_min, ph_hits, ph_min, heights = 0, 0.0, 0, 0.0, []
    for name in runs.rotate:
        rec = load_run(name, runs.root)
        found = rp.detections(rec, s)
        rot_hits += len(found)
        rot_min += rec.duration / 60.0
        phase, z = rotation_phase(rec)
        ph_hits += int(phase[found].sum())
        ph_min += float(np.sum(np.gradient(rec.t)[phase])) / 60.0
        heights += [float(z[k]) for k in found]
    dt = np.concatenate(dts)
    no = np.concatenate(non_obj)
    lab_vals, lab_counts = np.unique(np.array(labs, dtype=str), return_counts=True)
    sp = np.array(speeds)
    return RealFigures(
        frame_dt={"median": float(np.median(dt)), "sd": float(dt.std()),
                  "p99": float(np.percentile(dt, 99)), "over_100ms": int((dt > 0.1).sum()), "n": int(dt.size)},
        jitter=pooled_jitter(segs), still_jitter=pooled_jitter(still) if still else {},
        non_object_share=float(no.mean()), non_object_run=float(np.mean(lengths)) if lengths else 0.0,
        labels=dict(zip(lab_vals.tolist(), lab_counts.tolist())),
        radial_speed={"median": float(np.median(sp)), "p25": float(np.percentile(sp, 25)),
                      "p75": float(np.percentile(sp, 75)), "segments": int(sp.size)},
        hover={k: float(np.mean([h[k] for h in hov])) for k in hov[0]},
        rotate_hits=rot_hits, rotate_minutes=rot_min, episodes=eps, hits=hits,
        rotate_phase_hits=ph_hits, rotate_phase_minutes=ph_min, rotate_hit_heights=tuple(heights))


#: A Rotate run's rotation phase: within this of its median airborne height (m).
PHASE_BAND = 0.1
#: Airborne: Vicon height above this (m).
AIRBORNE = 0.15


def rotation_phase(rec) -> tuple[np.ndarray, np.ndarray]:
    """Frames of a Rotate run's rotation (the drone within :data:`PHASE_BAND`
    of its median airborne height: not the take-off or the landing, whose
    frames the C app's pipeline does not see at the START_TIME start) and the
    Vicon height at every frame, each (n,)."""
    from catchme.eval.studies.recordings_common import pose_at

    z = pose_at(rec.vicon["Drone"], rec.t)[0][:, 2]
    air = z > AIRBORNE
    if not air.any():
        return np.zeros(z.size, bool), z
    return np.abs(z - np.median(z[air])) < PHASE_BAND, z


# ---------------------------------------------------------------- part c


@dataclass(frozen=True)
class Factor:
    """One controlled change to the simulated scene or sensor (all off by default).

    Attributes
    ----------
    name : str
    noise_abs : float
        Replaces the sensor's ``noise_abs`` (m), independent per zone and frame.
    ar_sigma, ar_rho : float
        Time-correlated noise: an AR(1) offset per zone, sd ``ar_sigma`` (m),
        lag-1 correlation ``ar_rho``, added to every valid zone.
    frame_jitter : float
        Sd (s) of each frame's capture time about its nominal 1/15 s slot.
    drift_sd, drift_tau : float
        Hover drift: the drone's velocity along its heading is an
        Ornstein-Uhlenbeck process of sd ``drift_sd`` (m/s), time constant
        ``drift_tau`` (s).
    tilt_sd : float
        Attitude jitter: roll and pitch AR(1) (0.9 per frame), sd (rad).
    pace, weave : float
        Walker: radial speed times ``1 + pace * sin(2 pi 0.9 t + phase)``;
        lateral offset ``weave * sin(2 pi 0.3 t + phase)`` (m).
    body_sigma, body_rho : float
        A body whose closest range jitters: one AR(1) offset per frame on the
        person's zones (sd m, lag-1 correlation).
    flicker_share, flicker_run : float
        Frames where the person's cluster is not an OBJECT: a two-state
        Markov chain with stationary share ``flicker_share`` and mean run
        ``flicker_run`` frames; in such a frame only the 3 nearest person
        zones stay valid (a SMALL cluster, as the real person's limbs give).
    yaw_rate : float or None
        The drone yaws at this rate (rad/s) while the person walks; None: hover still.
    body : str
        ``cylinder`` (the default person) or ``walker``: torso, legs and arms
        with a gait (:mod:`catchme.eval.sim.body`), walking toward the drone.
    """

    name: str
    noise_abs: float = 0.0
    ar_sigma: float = 0.0
    ar_rho: float = 0.0
    frame_jitter: float = 0.0
    drift_sd: float = 0.0
    drift_tau: float = 1.0
    tilt_sd: float = 0.0
    pace: float = 0.0
    weave: float = 0.0
    body_sigma: float = 0.0
    body_rho: float = 0.0
    flicker_share: float = 0.0
    flicker_run: float = 1.0
    yaw_rate: float | None = None
    body: str = "cylinder"


def room():
    """A square room of half-side :data:`ROOM_HALF` around the origin."""
    from catchme.eval.sim.world import World

    h = ROOM_HALF
    seg = np.array([[[h, -h], [h, h]], [[h, h], [-h, h]], [[-h, h], [-h, -h]], [[-h, -h], [h, -h]]], float)
    return World(seg=seg, zlo=np.zeros(4), zhi=np.full(4, 3.0), reflectance=np.full(4, 0.5), bounds=(-h, -h, h, h))


class _Scene:
    """Frame source: the simulator's deck and noise plus one :class:`Factor`."""

    def __init__(self, factor: Factor, rng: np.random.Generator, settings):
        from catchme.eval.sim.sensor import SensorParams, ToFDeck

        self.f, self.rng, self.s = factor, rng, settings
        p = SensorParams()
        if factor.noise_abs:
            p = replace(p, noise_abs=factor.noise_abs)
        self.p = p
        self.deck = ToFDeck(p)
        self.world = room()
        self.ar = np.zeros((4, 8, 8))
        self.body = 0.0
        self.tilt = np.zeros(2)
        self.vx, self.x = 0.0, 0.0
        self.off = False
        self.phase = rng.uniform(0, 2 * math.pi, 2)
        # the walker's gait phase; drawn for it only, so the other factors' noise streams stay as they were
        self.gait = rng.uniform(0, 2 * math.pi) if factor.body == "walker" else 0.0
        self.last_xy = None

    def advance(self, dt: float) -> None:
        """Drift the drone by ``dt`` s."""
        f = self.f
        if f.drift_sd:
            a = math.exp(-dt / f.drift_tau)
            self.vx = a * self.vx + math.sqrt(1 - a * a) * f.drift_sd * self.rng.standard_normal()
            self.x += self.vx * dt

    def frame(self, yaw: float, person_xy) -> object:
        """One front-sensor cluster feature (None: nothing valid)."""
        from catchme.eval.sim.people import PERSON_RADIUS
        from catchme.eval.sim.sensor import corrupt
        from catchme.policy.clustering import cluster_features_all
        from catchme.policy.frames import sanitize

        f, rng = self.f, self.rng
        if f.tilt_sd:
            self.tilt = 0.9 * self.tilt + math.sqrt(1 - 0.81) * f.tilt_sd * rng.standard_normal(2)
        pose = (self.x * math.cos(yaw), self.x * math.sin(yaw), HOVER_Z, yaw, self.tilt[0], self.tilt[1])
        if f.body == "walker":
            from catchme.eval.sim.body import BodyKind, BodyParams, gait_phase, parts
            b = BodyParams(kind=BodyKind.WALKER)
            if self.last_xy is not None:
                self.gait = gait_phase(self.gait, math.dist(person_xy, self.last_xy), b.step_length)
            self.last_xy = tuple(person_xy)
            heading = math.atan2(pose[1] - person_xy[1], pose[0] - person_xy[0])  # walking at the drone
            people = parts(person_xy[0], person_xy[1], heading, self.gait, PERSON_RADIUS, 1.75, b)
        else:
            people = np.array([[person_xy[0], person_xy[1], PERSON_RADIUS, 0.0, 1.75]])
        d, lim, person = self.deck.ideal_full(self.world, pose, people)
        if f.body_sigma:
            self.body = f.body_rho * self.body + math.sqrt(1 - f.body_rho ** 2) * f.body_sigma * rng.standard_normal()
            d = np.where(person, d + self.body, d)
        out = corrupt(d, lim, self.p, rng, person)
        if f.ar_sigma:
            self.ar = f.ar_rho * self.ar + math.sqrt(1 - f.ar_rho ** 2) * f.ar_sigma * rng.standard_normal(self.ar.shape)
            out = out + self.ar
        if f.flicker_share:
            # Two-state chain: leave "off" with 1/run, enter it so the share holds.
            p_leave = 1.0 / max(f.flicker_run, 1.0)
            p_enter = p_leave * f.flicker_share / max(1 - f.flicker_share, 1e-9)
            self.off = (rng.random() > p_leave) if self.off else (rng.random() < p_enter)
            if self.off and person[0].any():
                z = np.where(person[0], out[0], np.inf)
                z = np.where(np.isfinite(z), z, np.inf)
                keep = np.argsort(z, axis=None)[:3]
                m = np.zeros(64, bool)
                m[keep] = True
                out[0] = np.where(person[0] & ~m.reshape(8, 8), np.nan, out[0])
        frames = np.full((4, 8, 8), np.nan)
        frames[0] = out[0]
        frames = sanitize(frames, self.s.inputs.max_range, self.s.inputs.zero_is_valid)
        return cluster_features_all(frames, self.s)[0]


def sim_approach(speed: float, factor: Factor, seed: int, settings=None, start: float = STARTS["in view"]) -> dict:
    """One walker approaching the front sensor from ``start`` to
    :data:`WALK_TO` (front surface, m) at radial ``speed`` (m/s) under ``factor``.

    Returns ``detected`` (bool), ``t_detect`` (s from the walk's start or
    None), ``series`` (closest range of OBJECT frames, NaN elsewhere) and
    ``non_object`` (share of frames with the person in view not an OBJECT).
    """
    from catchme.eval.sim.people import PERSON_RADIUS
    from catchme.policy.detector import RangeQueueDetector

    if not speed > 0:
        raise ValueError(f"sim_approach: speed must be > 0, got {speed}")
    s = settings or _settings()
    rng = np.random.default_rng(seed)
    sc = _Scene(factor, rng, s)
    det = RangeQueueDetector(s)
    if not start > WALK_TO:
        raise ValueError(f"sim_approach: start must be beyond {WALK_TO} m, got {start}")
    r0 = start + PERSON_RADIUS
    t_end = (start - WALK_TO) / speed
    yaw0 = rng.uniform(-math.radians(60), -math.radians(30)) if factor.yaw_rate else 0.0
    t_prev, series, seen, first = 0.0, [], [], None
    k = 0
    while True:
        t = k * FRAME_PERIOD + (factor.frame_jitter * rng.standard_normal() if factor.frame_jitter else 0.0)
        if t > t_end:
            break
        sc.advance(max(t - t_prev, 0.0))
        t_prev = t
        travelled = speed * t
        if factor.pace:
            w = 2 * math.pi * 0.9
            travelled += speed * factor.pace / w * (math.cos(sc.phase[0]) - math.cos(w * t + sc.phase[0]))
        lat = factor.weave * math.sin(2 * math.pi * 0.3 * t + sc.phase[1]) if factor.weave else 0.0
        yaw = yaw0 + (factor.yaw_rate or 0.0) * t
        feat = sc.frame(yaw, (r0 - travelled, lat))
        obj = feat is not None and feat.is_object
        series.append(feat.min_distance if obj else np.nan)
        seen.append(not obj)
        if det.update(None, yaw, t, features=[feat, None, None, None]) == 0 and first is None:
            first = t
        k += 1
    return {"detected": first is not None, "t_detect": first, "series": np.array(series),
            "non_object": float(np.mean(seen)) if seen else math.nan}


def sim_false(factor: Factor, seed: int, settings=None, seconds: float = FALSE_SECONDS) -> dict:
    """False detections of the drone rotating at :data:`ROTATE_RATE` in the
    room with a still person (front surface :data:`STILL_PERSON` m away);
    the detector is reset after each, as on the recordings.

    Returns ``hits`` and ``minutes``.
    """
    from catchme.eval.sim.people import PERSON_RADIUS
    from catchme.policy.detector import RangeQueueDetector

    s = settings or _settings()
    rng = np.random.default_rng(10_000 + seed)
    sc = _Scene(replace(factor, pace=0.0, weave=0.0), rng, s)
    det = RangeQueueDetector(s)
    person = (0.0, STILL_PERSON + PERSON_RADIUS)
    hits, t_prev, yaw0 = 0, 0.0, rng.uniform(0, 2 * math.pi)
    for k in range(int(seconds / FRAME_PERIOD)):
        t = k * FRAME_PERIOD + (factor.frame_jitter * rng.standard_normal() if factor.frame_jitter else 0.0)
        sc.advance(max(t - t_prev, 0.0))
        t_prev = t
        yaw = yaw0 + ROTATE_RATE * t
        if det.update(None, yaw, t, features=[sc.frame(yaw, person), None, None, None]) == 0:
            hits += 1
            det.reset()
    return {"hits": hits, "minutes": seconds / 60.0}


def factors(real: RealFigures | None = None) -> list[Factor]:
    """The single-factor changes of part c; those sized from ``real`` (part b)
    are in-sample, the rest are set by hand (out-of-sample)."""
    # The pooled person segments, not the still ones: those are 1 segment of 10 frames.
    body_sd = real.jitter["sd"] if real else 0.024
    body_ac = real.jitter["ac1"] if real else 0.3
    share = real.non_object_share if real else 0.35
    run = real.non_object_run if real else 4.0
    fdt = real.frame_dt["sd"] if real else 0.0035
    hsd = real.hover["speed_sd"] if real else 0.05
    tsd = math.radians(max(real.hover["roll_sd"], real.hover["pitch_sd"])) if real else math.radians(2.0)
    return [
        Factor("baseline (sim defaults)"),
        Factor("noise 3 cm independent", noise_abs=0.03),
        Factor("noise 3 cm, AR(1) 0.9", ar_sigma=0.03, ar_rho=0.9),
        Factor("frame-time jitter (real sd)", frame_jitter=fdt),
        Factor("frame-time jitter 15 ms", frame_jitter=0.015),
        Factor("hover drift (real sd)", drift_sd=hsd),
        Factor("attitude jitter (real sd)", tilt_sd=tsd),
        Factor("walker pace +-30 %, weave 0.15 m", pace=0.3, weave=0.15),
        Factor("body range jitter (real sd, ac1)", body_sigma=body_sd, body_rho=max(body_ac, 0.0)),
        Factor("label flicker (real share, run)", flicker_share=share, flicker_run=run),
        Factor("SEARCH yaw 25 deg/s", yaw_rate=math.radians(25.0)),
        Factor("walker body (limbs, gait)", body="walker"),
    ]


def factor_table(facs, speeds=WALK_SPEEDS, seeds: int = 4, settings=None, false_seeds: int = 2) -> list[dict]:
    """Part c: per factor, share of approaches detected per speed (both
    :data:`STARTS`), median time to detect (in view), the sim person's
    non-object share and jitter (in view), and the false detections per
    minute of the rotating scene."""
    s = settings or _settings()
    rows = []
    for fac in facs:
        row = {"factor": fac.name, "detected": {}, "t_detect": [], "non_object": [], "segments": [],
               "entering": {}}
        for v in speeds:
            res = [sim_approach(v, fac, seed, s, STARTS["in view"]) for seed in range(seeds)]
            row["detected"][v] = sum(r["detected"] for r in res) / len(res)
            row["t_detect"] += [r["t_detect"] for r in res if r["detected"]]
            row["non_object"] += [r["non_object"] for r in res]
            for r in res:
                row["segments"] += object_segments(r["series"])
            ent = [sim_approach(v, fac, seed, s, STARTS["enters"]) for seed in range(seeds)]
            row["entering"][v] = sum(r["detected"] for r in ent) / len(ent)
        fr = [sim_false(fac, seed, s) for seed in range(false_seeds)]
        row["false_per_min"] = sum(r["hits"] for r in fr) / sum(r["minutes"] for r in fr)
        row["false_hits"] = sum(r["hits"] for r in fr)
        row["jitter"] = pooled_jitter(row["segments"]) if row["segments"] else {}
        rows.append(row)
    return rows


# ---------------------------------------------------------------- report


def report_lines(seeds: int = 4, false_seeds: int = 4, root=None) -> list[str]:
    """Every table of the study as markdown lines."""
    from catchme.eval.studies.recordings_common import poisson_interval

    s = _settings()
    lo, drop, hi = firing_band(s)
    L = ["## a. A smooth walker's range_score (as flown, 15 Hz)", "",
         "| radial speed (m/s) | range_score | closed form | wrap pair (m) | wrap kept | fires (> 1.5) |",
         "|---|---|---|---|---|---|"]
    for r in speed_table(settings=s):
        L.append(f"| {r['speed']:.2f} | {r['score']:.3f} | {r['closed']:.3f} | {r['wrap_pair']:.3f} | "
                 f"{'yes' if r['wrap_kept'] else 'no'} | {'yes' if r['fires'] else 'no'} |")
    L += ["", f"Fires for {lo:.3f} < v < {drop:.3f} m/s (wrap pairs kept) and v > {hi:.3f} m/s "
          "(wrap pairs dropped); nothing between.", ""]
    real = real_figures(root, s)
    fd, j, sj = real.frame_dt, real.jitter, real.still_jitter
    L += ["## b. The real person run (as flown; front sensor)", "",
          "| figure | real |", "|---|---|",
          f"| frame interval median / sd / p99 (ms) | {fd['median'] * 1e3:.1f} / {fd['sd'] * 1e3:.1f} / "
          f"{fd['p99'] * 1e3:.1f} ({fd['over_100ms']} of {fd['n']} over 100 ms) |",
          f"| closest-range residual sd, all segments (mm) | {j['sd'] * 1e3:.1f} ({j['segments']} segments, "
          f"{j['frames']} frames) |",
          f"| residual lag-1 autocorrelation, all | {j['ac1']:.2f} |",
          f"| frame-to-frame difference sd (mm) | {j['sd_diff'] * 1e3:.1f} |"]
    if sj:
        L += [f"| slow/still person (< 0.15 m/s) residual sd (mm), ac1 | {sj['sd'] * 1e3:.1f}, {sj['ac1']:.2f} "
              f"({sj['segments']} segments, {sj['frames']} frames) |"]
    rs = real.radial_speed
    L += [f"| radial speed of OBJECT segments median (p25-p75) (m/s) | {rs['median']:.2f} "
          f"({rs['p25']:.2f}-{rs['p75']:.2f}), {rs['segments']} segments |",
          f"| person frames not OBJECT (pad the queue) | {real.non_object_share:.0%}, mean run "
          f"{real.non_object_run:.1f} frames |",
          "| labels at person frames | " + ", ".join(f"{k} {v}" for k, v in sorted(real.labels.items())) + " |",
          f"| hover: Vicon speed along heading sd (m/s); roll, pitch sd (deg) | {real.hover['speed_sd']:.3f}; "
          f"{real.hover['roll_sd']:.2f}, {real.hover['pitch_sd']:.2f} |"]
    a, b = poisson_interval(real.rotate_hits, real.rotate_minutes)
    L += [f"| Rotate runs: false detections per min | {real.rotate_hits} in {real.rotate_minutes:.2f} min = "
          f"{real.rotate_hits / real.rotate_minutes:.2f} (95 %: {a:.1f}-{b:.1f}) |"]
    if real.rotate_phase_minutes > 0:
        a, b = poisson_interval(real.rotate_phase_hits, real.rotate_phase_minutes)
        hz = ", ".join(f"{h:.2f}" for h in real.rotate_hit_heights) or "-"
        L += [f"| Rotate runs, rotation phase only (within {PHASE_BAND} m of the median airborne height): "
              f"false detections per min | {real.rotate_phase_hits} in {real.rotate_phase_minutes:.2f} min = "
              f"{real.rotate_phase_hits / real.rotate_phase_minutes:.2f} (95 %: {a:.1f}-{b:.1f}); "
              f"heights of all detections (m): {hz} |"]
    L += [""]
    L += ["Person episodes (person frames, gaps of 3 frames bridged) and the first detection in each:", "",
          "| run | start (s) | length (s) | time to first detection (s) |", "|---|---|---|---|"]
    for e in real.episodes:
        L.append(f"| {e['run']} | {e['start']:.1f} | {e['length']:.1f} | "
                 f"{'none' if e['detect'] is None else format(e['detect'], '.2f')} |")
    L += ["", "Every real detection and what its queue held:", "",
          "| run | frame | score | plateau (entries) | net change (m) | wrap-pair share | kind | person in view |",
          "|---|---|---|---|---|---|---|---|"]
    for h in real.hits:
        L.append(f"| {h['run']} | {h['frame']} | {h['score']:.2f} | {h['plateau']} | {h['net']:+.2f} | "
                 f"{h['wrap_share']:.0%} | {h['kind']} | {'yes' if h['in_view'] else 'no'} |")
    rows = factor_table(factors(real), seeds=seeds, settings=s, false_seeds=false_seeds)
    L += ["", f"## c. Single-factor changes in the simulator ({seeds} seeds per speed, "
          f"{false_seeds} x {FALSE_SECONDS:.0f} s rotating for false detections)", "",
          "Walks in view start at the front surface 1.9 m, entering walks at 2.3 m; both end at 0.6 m. "
          "Cells: share of walks detected.", "",
          "| factor | " + " | ".join(f"in view {v:.2f}" for v in WALK_SPEEDS)
          + " | in view all | entering all | median t det. in view (s) | non-OBJECT share | "
          "residual sd (mm), ac1 | false per min |",
          "|---|" + "---|" * (len(WALK_SPEEDS) + 6)]
    for r in rows:
        allv = np.mean(list(r["detected"].values()))
        ent = np.mean(list(r["entering"].values()))
        td = f"{np.median(r['t_detect']):.2f}" if r["t_detect"] else "-"
        jj = r["jitter"]
        js = f"{jj['sd'] * 1e3:.1f}, {jj['ac1']:.2f}" if jj else "-"
        L.append(f"| {r['factor']} | " + " | ".join(f"{r['detected'][v]:.2f}" for v in WALK_SPEEDS)
                 + f" | {allv:.2f} | {ent:.2f} | {td} | {np.mean(r['non_object']):.0%} | {js} | {r['false_per_min']:.1f} |")
    return L


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.detection_diagnosis",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, help="also write detection_diagnosis.md into this folder")
    ap.add_argument("--seeds", type=int, default=4, help="seeds per speed and factor (default 4)")
    ap.add_argument("--false-seeds", type=int, default=4, help="rotating-scene seeds per factor (default 4)")
    a = ap.parse_args(argv)
    if a.seeds < 1 or a.false_seeds < 1:
        print("detection_diagnosis: --seeds and --false-seeds must be at least 1", file=sys.stderr)
        return 2
    t0 = time.time()
    try:
        lines = report_lines(a.seeds, a.false_seeds)
    except FileNotFoundError as e:
        print(f"detection_diagnosis: {e}", file=sys.stderr)
        return 1
    lines += ["", f"({time.time() - t0:.0f} s)"]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "detection_diagnosis.md").write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
