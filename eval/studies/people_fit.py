"""People fitted to the thesis's Vicon logs (issue 12, point 3), not to outcome counts.

Each fit measures statistics of the helmet track in a documented subset of the
runs (the *held-in* runs), chooses behaviour options whose simulated tracks
give the same statistics, and reports the statistics of the fit, of every
held-in run and of the remaining (held-out) runs side by side. No outcome of
any protocol (the thesis's counts) enters a fit, so every protocol's outcome
is out-of-sample.

Tracks come from :mod:`catchme.eval.data.flights` (cleaned logs; gaps never bridged). All
statistics are taken on a regular grid of :data:`DT` seconds, interpolated
between logged samples (never across a gap), so the irregular sampling does
not weight them.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

#: Resampling interval of every statistic (s).
DT = 0.05
#: Focus runs (both held in: they are the only two, see :func:`fit_focus`).
FOCUS_RUNS = ("yaw1", "yaw2")
#: Smallest |angular rate| (rad/s) that counts as moving one way round; a sign
#: change between two such stretches is a reversal (hysteresis against jitter).
REVERSAL_RATE = 0.15
#: Smoothing window of the angular rate before reversals are counted (s).
REVERSAL_SMOOTH = 0.5
#: Longest lag of the radius's autocorrelation used for its timescale (s).
ACF_MAX_LAG = 3.0


@dataclass(frozen=True)
class Track:
    """A person's horizontal track relative to the drone, on a regular grid.

    Attributes
    ----------
    t : ndarray (n,)
        Times (s), spaced :data:`DT`.
    rel : ndarray (n, 2)
        Person minus drone (m); NaN rows where either is untracked (gaps).
    person : ndarray (n, 2)
        Person position (m); NaN rows in gaps.
    """

    t: np.ndarray
    rel: np.ndarray
    person: np.ndarray

    @property
    def dist(self) -> np.ndarray:
        return np.hypot(*self.rel.T)

    def segments(self, min_len: int = 3):
        """Index slices of the contiguous tracked stretches (at least ``min_len`` samples)."""
        ok = np.isfinite(self.rel).all(axis=1)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
        return [slice(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_len]


def track_of(flight) -> Track:
    """The helmet-minus-drone :class:`Track` of an :class:`catchme.eval.data.flights.Flight`
    over the helmet's tracked span."""
    h = flight.helmet
    if h is None or h.t.size < 2:
        raise ValueError(f"{flight.name}: no helmet track")
    t = np.arange(h.t[0], h.t[-1], DT)
    person = h.at(t)[:, :2]
    drone = flight.drone.at(t)[:, :2]
    return Track(t=t, rel=person - drone, person=person)


def track_from_arrays(t, person_xy, drone_xy) -> Track:
    """A :class:`Track` from simulated (or synthetic) samples at any regular step."""
    t = np.asarray(t, float)
    grid = np.arange(t[0], t[-1], DT)
    p = np.column_stack([np.interp(grid, t, np.asarray(person_xy)[:, k]) for k in range(2)])
    d = np.column_stack([np.interp(grid, t, np.asarray(drone_xy)[:, k]) for k in range(2)])
    return Track(t=grid, rel=p - d, person=p)


# ------------------------------------------------------------------ focus


def _speed(tr: Track) -> np.ndarray:
    """Horizontal speed (m/s) per grid step, NaN across gaps."""
    return np.hypot(*np.diff(tr.person, axis=0).T) / DT


def _run_in_end(r: np.ndarray) -> int:
    """Index where the walk-in from outside ends: the first sample at which the
    distance, smoothed over 1 s, stops falling (the rest of the run is the circling)."""
    from scipy.ndimage import uniform_filter1d

    ok = np.flatnonzero(np.isfinite(r))
    if ok.size < 3:
        return 0
    first = int(ok[0])
    stretch = r[first:]
    n = np.flatnonzero(~np.isfinite(stretch))
    stretch = stretch[: int(n[0]) if n.size else stretch.size]
    sm = uniform_filter1d(stretch, max(int(round(1.0 / DT)), 1), mode="nearest")
    rising = np.flatnonzero(np.diff(sm) >= 0)
    return first + (int(rising[0]) if rising.size else 0)


def _acf(x_segments, max_lag: int) -> np.ndarray:
    """Autocorrelation at lags 0..max_lag pooled over segments (each already centred)."""
    num, cnt = np.zeros(max_lag + 1), np.zeros(max_lag + 1)
    for x in x_segments:
        for k in range(min(max_lag, x.size - 1) + 1):
            num[k] += float(np.dot(x[: x.size - k], x[k:]))
            cnt[k] += x.size - k
    with np.errstate(invalid="ignore", divide="ignore"):
        acov = num / cnt
    return acov / acov[0]


def _timescale(acf: np.ndarray) -> float:
    """Correlation time (s): the least-squares exp(-lag/tau) through the ACF up to
    its first drop below 0.2 (the rest is noise around 0)."""
    from scipy.optimize import curve_fit

    lags = np.arange(acf.size) * DT
    stop = np.flatnonzero(~(acf > 0.2))
    n = max(int(stop[0]) if stop.size else acf.size, 3)
    (tau,), _ = curve_fit(lambda s, tau: np.exp(-s / tau), lags[:n], acf[:n], p0=(1.0,),
                          bounds=(1e-3, 1e3))
    return float(tau)


def _reversals(tr: Track, sl: slice) -> int:
    """Sign changes of the smoothed angular rate about the drone in one segment."""
    from scipy.ndimage import uniform_filter1d

    ang = np.unwrap(np.arctan2(tr.rel[sl, 1], tr.rel[sl, 0]))
    if ang.size < 3:
        return 0
    w = max(int(round(REVERSAL_SMOOTH / DT)), 1)
    om = uniform_filter1d(np.gradient(ang, DT), w, mode="nearest")
    signs = np.sign(om[np.abs(om) > REVERSAL_RATE])
    return int(np.count_nonzero(np.diff(signs)))


def circle_stats(tracks) -> dict:
    """Statistics of circling tracks, pooled: what :func:`fit_focus` matches.

    Parameters
    ----------
    tracks : list of Track

    Returns
    -------
    dict
        ``start_dist`` (m, mean first distance), ``start_offset`` (m, start minus
        the mean distance while circling), ``dist_mean``, ``dist_sd`` (m, while
        circling), ``dist_sd_frac`` (sd / mean), ``dist_tau`` (s, correlation
        time of the distance), ``speed_median``, ``speed_mean`` (m/s, horizontal),
        ``reversals``, ``tracked_s`` and ``reversal_interval`` (s, tracked time
        per reversal; tracked time if none), ``lateral_accel_median`` (m/s^2,
        the median of speed^2 / distance over the circling steps: the
        centripetal acceleration the walker held) and ``lateral_accel_p90``
        (its 90th percentile).
    """
    starts, means, segs, speeds, lateral = [], [], [], [], []
    revs, tracked = 0, 0.0
    for tr in tracks:
        r = tr.dist
        k0 = _run_in_end(r)
        starts.append(float(r[np.flatnonzero(np.isfinite(r))[0]]))
        circ = Track(t=tr.t[k0:], rel=tr.rel[k0:], person=tr.person[k0:])
        # Deviations about each run's own mean: the mean radius is the cell's variable.
        mu = float(np.nanmean(circ.dist))
        means.append(mu)
        for sl in circ.segments():
            segs.append(circ.dist[sl] - mu)
            revs += _reversals(circ, sl)
            tracked += (sl.stop - sl.start) * DT
        v = _speed(circ)
        speeds.append(v[np.isfinite(v)])
        d = circ.dist
        a = v ** 2 / (0.5 * (d[1:] + d[:-1]))  # per step, at the step's mean distance
        lateral.append(a[np.isfinite(a)])
    dev = np.concatenate(segs)
    spd = np.concatenate(speeds)
    acf = _acf(segs, int(ACF_MAX_LAG / DT))
    mean = float(np.mean(means))
    return {
        "start_dist": float(np.mean(starts)),
        "start_offset": float(np.mean(starts) - mean),
        "dist_mean": mean, "dist_sd": float(dev.std()), "dist_sd_frac": float(dev.std() / mean),
        "dist_tau": _timescale(acf), "acf": acf.tolist(),
        "speed_median": float(np.median(spd)), "speed_mean": float(spd.mean()),
        "lateral_accel_median": float(np.median(np.concatenate(lateral))),
        "lateral_accel_p90": float(np.percentile(np.concatenate(lateral), 90)),
        "reversals": revs, "tracked_s": tracked,
        "reversal_interval": tracked / max(revs, 1),
    }


def simulate_circle(options: dict, seeds, duration: float = 30.0, dt: float = 0.01) -> list[Track]:
    """Tracks of the ``circle`` behaviour alone around a fixed drone (no policy):
    ``options`` as in a scenario file (``circle_radius`` required)."""
    from catchme.eval.sim.people import Circle, PersonParams
    from catchme.eval.sim.world import World

    world = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0),
                  reflectance=np.zeros(0))  # open floor: the walker alone
    o = {**Circle.DEFAULTS, **options}
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        ang = math.radians(rng.uniform(*_pair(o["angle_deg"])))
        p = Circle((0.0, 0.0), o["circle_radius"], o["speed"], ang, o["reversal_interval"], rng,
                   PersonParams(), world, radius_sd_frac=o["radius_sd_frac"],
                   radius_tau=o["radius_tau"], start_offset=o["start_offset"])
        n = int(duration / dt)
        xy = np.empty((n, 2))
        for k in range(n):
            p.step(k * dt, dt, (0.0, 0.0))
            xy[k] = p.xy
        t = np.arange(n) * dt
        out.append(track_from_arrays(t, xy, np.zeros_like(xy)))
    return out


def _pair(v):
    return (float(v), float(v)) if np.isscalar(v) else (float(v[0]), float(v[1]))



#: Grids of the focus fit (the walker alone is cheap: the full grid takes seconds).
FOCUS_SD_GRID = tuple(np.round(np.arange(0.02, 0.161, 0.01), 3))
FOCUS_TAU_GRID = (0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)
FOCUS_REV_GRID = tuple(np.round(np.arange(3.0, 12.01, 0.5), 2))
FOCUS_SEEDS = range(20)


def fit_focus(flights) -> dict:
    """Fit the ``circle`` walker to the focus runs (all held in: there are two).

    Speed = the runs' median horizontal speed while circling; ``start_offset``
    = the mean first distance minus the mean circling distance; the reversal
    interval, then (``radius_sd_frac``, ``radius_tau``), are chosen on grids so
    that the simulated walker's statistics (:func:`circle_stats` of
    :func:`simulate_circle`, 20 seeds x 30 s) match the pooled runs': the
    smallest relative error. The distance in the logs is to the hovering drone,
    which itself wanders (sd 0.1-0.17 m), so the wander absorbs the drone's too.
    ``lateral_accel_cap`` is the largest run's ``lateral_accel_median``: the
    hardest turn a logged walker kept up, the calibration's
    ``circle_lateral_accel`` (a tighter circle is walked slower).

    Returns
    -------
    dict
        ``options`` (for a ``circle`` person), ``runs`` (stats per run),
        ``lateral_accel_cap`` (m/s^2),
        ``pooled`` (the held-in stats), ``fit`` (the simulated walker's stats),
        ``held_in``, ``held_out`` (run names).
    """
    tracks = {f.name: track_of(f) for f in flights}
    runs = {n: circle_stats([tr]) for n, tr in tracks.items()}
    pooled = circle_stats(list(tracks.values()))
    base = {"circle_radius": round(pooled["dist_mean"], 2), "speed": round(pooled["speed_median"], 2),
            "start_offset": round(pooled["start_offset"], 2), "angle_deg": (0.0, 360.0)}

    def sim(extra):
        return circle_stats(simulate_circle({**base, **extra}, FOCUS_SEEDS))

    rev = min(FOCUS_REV_GRID, key=lambda v: abs(sim({"reversal_interval": v})["reversal_interval"]
                                                  / pooled["reversal_interval"] - 1))

    def wander_err(sd, tau):
        s = sim({"reversal_interval": rev, "radius_sd_frac": sd, "radius_tau": tau})
        return (s["dist_sd_frac"] / pooled["dist_sd_frac"] - 1) ** 2 + (s["dist_tau"] / pooled["dist_tau"] - 1) ** 2

    sd, tau = min(((a, b) for a in FOCUS_SD_GRID for b in FOCUS_TAU_GRID), key=lambda ab: wander_err(*ab))
    opts = {"speed": base["speed"], "reversal_interval": float(rev), "radius_sd_frac": float(sd),
            "radius_tau": float(tau), "start_offset": base["start_offset"]}
    fit = circle_stats(simulate_circle({**base, **opts}, FOCUS_SEEDS))
    # No logged walker circled harder than this: the walker's speed on a
    # tighter circle is capped by it (calibration ``circle_lateral_accel``).
    cap = max(r["lateral_accel_median"] for r in runs.values())
    return {"options": opts, "circle_radius_simulated": base["circle_radius"], "runs": runs,
            "lateral_accel_cap": round(cap, 2),
            "pooled": pooled, "fit": fit, "held_in": sorted(tracks), "held_out": []}


def plot_focus(result: dict, log_tracks: dict, path) -> None:
    """Figure of the focus fit: distance to the drone over time (runs and two
    simulated walkers), its autocorrelation and the speed distribution, fit vs
    each held-in run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sim = simulate_circle({"circle_radius": result["circle_radius_simulated"], **result["options"]},
                          FOCUS_SEEDS)
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for name, tr in log_tracks.items():
        ax[0].plot(tr.t - tr.t[0], tr.dist, label=f"{name} (held in)")
    for k, tr in enumerate(sim[:2]):
        ax[0].plot(tr.t, tr.dist, "k", lw=0.8, alpha=0.6, label="fit (simulated)" if k == 0 else None)
    ax[0].set(xlabel="time from the helmet's first sample (s)", ylabel="distance to drone (m)")
    lags = np.arange(len(result["pooled"]["acf"])) * DT
    for name, st in result["runs"].items():
        ax[1].plot(lags, st["acf"], label=name)
    ax[1].plot(lags, result["pooled"]["acf"], lw=2, label="held in, pooled")
    ax[1].plot(lags, result["fit"]["acf"], "k--", label="fit")
    ax[1].set(xlabel="lag (s)", ylabel="ACF of the distance", ylim=(-0.5, 1.05))
    bins = np.linspace(0, 2.0, 41)
    for name, tr in log_tracks.items():
        v = _speed(tr)
        ax[2].hist(v[np.isfinite(v)], bins, density=True, histtype="step", label=name)
    v = np.concatenate([_speed(tr) for tr in sim])
    ax[2].hist(v[np.isfinite(v)], bins, density=True, histtype="step", color="k", label="fit")
    ax[2].set(xlabel="horizontal speed (m/s)", ylabel="density")
    for a in ax:
        a.legend(fontsize=7)
    fig.suptitle("Focus walker fitted to yaw1, yaw2 (both held in; no outcome used)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ approach

#: Avoidance runs; the fit uses the odd-numbered ones, the even ones are held out.
STOP_RUNS = tuple(f"approach{i}" for i in range(1, 12))
THROUGH_RUNS = tuple(f"approachThrough{i}" for i in range(1, 11))
#: A run-up that starts below this fraction of the peak shows the ramp from rest.
RAMP_VISIBLE = 0.6
#: Along-line grid of the normalised speed profile (m from the target, + past it).
PROFILE_S = np.round(np.arange(-3.0, 1.01, 0.25), 2)


def held_in(name: str) -> bool:
    """The documented subset: odd-numbered runs are held in (fitted on)."""
    return int(name.rstrip("0123456789") != name and name[len(name.rstrip("0123456789")):]) % 2 == 1


def approach_stats(t, person_xy, speed, target) -> dict:
    """Profile of the first pass of one approach along the line start -> target.

    Parameters
    ----------
    t, person_xy, speed : ndarray
        Sample times (s), positions (m) and horizontal speeds (m/s; NaN in gaps).
    target : sequence of float
        The point walked at (the drone's position when the track begins).

    Returns
    -------
    dict
        ``peak`` (m/s, the largest speed of the first pass), ``v_first``
        (first tracked speed), ``ramp_time`` (peak / mean acceleration from the
        first sample to the peak, s; NaN unless the track starts below
        :data:`RAMP_VISIBLE` of the peak), ``s_peak`` (where the peak is, m
        along the line from the target), ``brake_time`` (s: the time from 0.8 to
        0.2 of the peak after it, / 0.6), ``s_brake``, ``stop_offset`` (along-line
        position where the speed falls below 0.2 of the peak; NaN if it never
        does in the first pass) and ``profile`` (speed / peak on :data:`PROFILE_S`).
    """
    xy = np.asarray(person_xy, float)
    u = np.asarray(target, float) - xy[0]
    length = float(np.hypot(*u))
    s = (xy - xy[0]) @ (u / length) - length
    # The first pass ends once the person has turned back by 0.5 m.
    back = np.flatnonzero(np.maximum.accumulate(s) - s > 0.5)
    end = int(back[0]) if back.size else t.size
    v = np.where(np.isfinite(speed[:end]), speed[:end], np.nan)
    ok = np.flatnonzero(np.isfinite(v))
    kp = int(np.nanargmax(v))
    peak, k0 = float(v[kp]), int(ok[0])
    out = {"peak": peak, "v_first": float(v[k0]), "s_peak": float(s[kp]), "ramp_time": math.nan,
           "brake_time": math.nan, "s_brake": math.nan, "stop_offset": math.nan}
    if v[k0] < RAMP_VISIBLE * peak and t[kp] > t[k0]:
        out["ramp_time"] = float(peak / ((peak - v[k0]) / (t[kp] - t[k0])))
    after = np.arange(kp, end)
    below8 = after[np.nan_to_num(v[after], nan=np.inf) < 0.8 * peak]
    below2 = after[np.nan_to_num(v[after], nan=np.inf) < 0.2 * peak]
    if below8.size and below2.size:
        out.update(brake_time=float((t[below2[0]] - t[below8[0]]) / 0.6), s_brake=float(s[below8[0]]),
                   stop_offset=float(s[below2[0]]))
    first = ok[ok <= kp]
    prof = np.interp(PROFILE_S, s[: kp + 1][first], v[: kp + 1][first] / peak, left=np.nan, right=np.nan)
    stop = ok[(ok >= kp) & (ok < end)]
    if stop.size > 1 and np.all(np.diff(s[stop]) > -0.05):
        past = PROFILE_S > s[kp]
        prof[past] = np.interp(PROFILE_S[past], np.maximum.accumulate(s[stop]), v[stop] / peak,
                               left=np.nan, right=np.nan)
    out["profile"] = prof.tolist()
    return out


def flight_approach_stats(flight) -> dict:
    """:func:`approach_stats` of a run's helmet, target = the drone when the helmet appears."""
    h = flight.helmet
    target = flight.drone.at([h.t[0]])[0, :2]
    if not np.isfinite(target).all():
        target = flight.drone.pos[0, :2]
    return approach_stats(h.t, h.pos[:, :2], h.horizontal_speed(), target)


def _median(rows, key):
    vals = np.array([r[key] for r in rows], float)
    vals = vals[np.isfinite(vals)]
    return float(np.median(vals)) if vals.size else math.nan


def simulate_approach(options: dict, peak: float, through: bool = False, dt: float = 0.01) -> dict:
    """:func:`approach_stats` of the ``approach`` walker alone (5 m run-up, no
    policy, a wall 3 m past the target for ``through``) at peak ``peak``."""
    from catchme.eval.sim.people import Approach, PersonParams
    from catchme.eval.sim.world import World

    wall = np.array([[[3.0 + 0.26, -5.0], [3.0 + 0.26, 5.0]]]) if through else np.zeros((0, 2, 2))
    world = World(seg=wall, zlo=np.zeros(len(wall)), zhi=np.full(len(wall), 3.0),
                  reflectance=np.full(len(wall), 0.5))
    o = {k: options.get(k, 0.0) for k in ("ramp_time", "peak_margin", "brake_time", "stop_offset")}
    p = Approach((-5.0, 0.0), (0.0, 0.0), peak, 0.0, through, PersonParams(), world, **o)
    n = int(15.0 / dt)
    xy = np.empty((n, 2))
    for k in range(n):
        p.step(k * dt, dt, (0.0, 0.0))
        xy[k] = p.xy
    t = np.arange(n) * dt
    v = np.concatenate([[0.0], np.hypot(*np.diff(xy, axis=0).T) / dt])
    # Seen as the logs are: from 3 m out (where the helmet tracks begin).
    k0 = int(np.flatnonzero(xy[:, 0] >= -3.0)[0])
    return approach_stats(t[k0:], xy[k0:], v[k0:], (0.0, 0.0))


#: How long after the drone's reaction a run's first pass is read (s): the
#: replay window's tail (catchme.eval.studies.flight_replay.TAIL, 4 s) plus 0.5 s.
TAIL_S = 4.5


def run_in_stats(flight) -> dict:
    """The thesis's speed measure of one run and where it is taken:
    ``run_in_speed`` (m/s, :func:`catchme.eval.data.flights.thesis_speed`'s
    corrected speed), ``run_in_far`` (m, the helmet's distance from the hover
    point where that window starts), ``reaction_distance`` (m, where it ends:
    the drone's reaction) and ``past_hover`` (m, the person's farthest point
    along the approach past the hover point; negative: short of it). NaN
    where the run has no reaction."""
    from catchme.eval.data import flights as fl

    out = {"run_in_speed": math.nan, "run_in_far": math.nan, "reaction_distance": math.nan,
           "past_hover": math.nan}
    r, w, sp = fl.reaction(flight), fl.run_in(flight), fl.thesis_speed(flight)
    if r is None or w is None or sp is None:
        return out
    h, hv = flight.helmet.pos[:, :2], r.hover[:2]
    u = (hv - h[w[0]]) / np.linalg.norm(hv - h[w[0]])
    # The first pass only: up to the replay window's end (the reaction plus
    # flight_replay's TAIL and 0.5 s, as catchme.eval.studies.probe.stop_overshoot)
    # and before the person turns back by 0.5 m (a walk on to a fallen drone
    # is not the approach).
    s = (h[w[0]:] - hv) @ u
    s = s[flight.helmet.t[w[0]:] <= r.t + TAIL_S]
    back = np.flatnonzero(np.maximum.accumulate(s) - s > 0.5)
    s = s[: back[0]] if back.size else s
    return {"run_in_speed": sp["corrected"], "run_in_far": float(np.hypot(*(h[w[0]] - hv))),
            "reaction_distance": r.distance, "past_hover": float(s.max())}


def overshoot_fit(rows) -> dict:
    """The walker's stop point against its run-in speed, least squares over
    ``rows`` (:func:`run_in_stats`): ``stop_offset`` (m, the mean farthest
    point past the hover point at ``stop_ref``, the rows' median speed),
    ``stop_slope`` (m per m/s) and ``stop_sd`` (m, the residual sd, two
    parameters off)."""
    v = np.array([r["run_in_speed"] for r in rows], float)
    d = np.array([r["past_hover"] for r in rows], float)
    ok = np.isfinite(v) & np.isfinite(d)
    v, d = v[ok], d[ok]
    ref = float(np.median(v))
    slope, icpt = np.polyfit(v - ref, d, 1)
    res = d - (icpt + slope * (v - ref))
    sd = float(np.sqrt((res ** 2).sum() / max(v.size - 2, 1)))
    return {"stop_offset": round(float(icpt), 2), "stop_slope": round(float(slope), 2),
            "stop_sd": round(sd, 2), "stop_ref": round(ref, 2)}


def overshoot_check(options: dict, rows) -> dict:
    """How :func:`overshoot_fit`'s line predicts ``rows`` (other runs): per
    run the residual (m), their RMS and the share within one ``stop_sd``."""
    res = {}
    for n, r in rows.items():
        if np.isfinite(r["run_in_speed"]) and np.isfinite(r["past_hover"]):
            pred = options["stop_offset"] + options["stop_slope"] * (r["run_in_speed"] - options["stop_ref"])
            res[n] = float(r["past_hover"] - pred)
    e = np.array(list(res.values()))
    return {"residuals": res, "rms": float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan,
            "within_sd": float(np.mean(np.abs(e) <= options["stop_sd"])) if e.size else math.nan}


def speed_axis_check(options: dict, runs: dict) -> dict:
    """What a cell speed means, run by run: a walker with the fitted profile
    asked for each run's run-in speed (the thesis's measure), with the
    ``run_in`` window (the peak solved for) and without it (the speed taken
    as the peak), against the run's own peak. Returns per run ``speed``,
    ``peak`` (real), ``peak_run_in`` and ``peak_as_speed``, and per group and
    held in / out the median relative error of either reading."""
    from catchme.eval.sim.people import PersonParams, run_in_peak
    from catchme.eval.sim.world import World

    per = {}
    for n, r in runs.items():
        if not (np.isfinite(r["run_in_speed"]) and np.isfinite(r["peak"])):
            continue
        o = options[r["group"]]
        through = r["group"] == "through"
        wall = np.array([[[3.0 + 0.26, -5.0], [3.0 + 0.26, 5.0]]]) if through else np.zeros((0, 2, 2))
        world = World(seg=wall, zlo=np.zeros(len(wall)), zhi=np.full(len(wall), 3.0),
                      reflectance=np.full(len(wall), 0.5))
        stop = 0.0 if through else o["stop_offset"] + o["stop_slope"] * (r["run_in_speed"] - o["stop_ref"])
        pk = run_in_peak((-5.0, 0.0), (0.0, 0.0), r["run_in_speed"], o["run_in"], through, PersonParams(), world,
                         ramp_time=o["ramp_time"], peak_margin=o["peak_margin"], brake_time=o["brake_time"],
                         stop_offset=stop)
        per[n] = {"group": r["group"], "held_in": r["held_in"], "speed": r["run_in_speed"], "peak": r["peak"],
                  "peak_run_in": pk, "peak_as_speed": r["run_in_speed"]}
    summary = {}
    for g in ("stop", "through"):
        for label, hi in (("held in", True), ("held out", False)):
            rows = [v for v in per.values() if v["group"] == g and v["held_in"] == hi]
            if rows:
                summary[f"{g}, {label}"] = {
                    k: float(np.median([abs(v[k] / v["peak"] - 1.0) for v in rows]))
                    for k in ("peak_run_in", "peak_as_speed")}
    return {"runs": per, "median_abs_rel_error": summary}


def fit_approach(flights) -> dict:
    """Fit the ``approach`` profile on the odd-numbered avoidance runs.

    Per group (avoid-stop, avoid-through): ``ramp_time`` is the median over
    the held-in runs whose track starts below :data:`RAMP_VISIBLE` of the peak
    (the others start at speed: their ramp is not seen); ``peak_margin`` minus
    the median peak position (so a short run-up still reaches the cell's
    speed where the runs did); ``brake_time`` (and,
    for avoid-stop, ``stop_offset``) the median over the held-in runs.
    Simulated walkers at each run's peak give the fit's statistics; for
    avoid-through a wall 3 m past the target (the runs stop 2.3-2.5 m past it).

    Returns
    -------
    dict
        ``options``, ``runs`` (stats per run, with ``held_in``), ``held_in``,
        ``held_out``, ``medians`` (held in / held out / fit, per group).
    """
    runs = {}
    for f in flights:
        st = flight_approach_stats(f)
        st.update(run_in_stats(f))
        st.update(group="through" if f.name.startswith("approachThrough") else "stop",
                  held_in=held_in(f.name))
        runs[f.name] = st
    opts = {}
    for g in ("stop", "through"):
        inn = [r for r in runs.values() if r["held_in"] and r["group"] == g]
        opts[g] = {"ramp_time": round(_median(inn, "ramp_time"), 2),
                   "peak_margin": round(-_median(inn, "s_peak"), 2),
                   "brake_time": round(_median(inn, "brake_time"), 2),
                   "run_in": [round(_median(inn, "run_in_far"), 2), round(_median(inn, "reaction_distance"), 2)]}
        if g == "stop":  # a through walker stops at the wall, not at an offset
            opts[g].update(overshoot_fit(inn))
    sims = {n: simulate_approach(opts[r["group"]], r["peak"], r["group"] == "through")
            for n, r in runs.items()}
    keys = ("peak", "s_peak", "ramp_time", "brake_time", "stop_offset")
    med = {}
    for g in ("stop", "through"):
        for label, rows in (("held in", [r for r in runs.values() if r["group"] == g and r["held_in"]]),
                            ("held out", [r for r in runs.values() if r["group"] == g and not r["held_in"]]),
                            ("fit", [sims[n] for n, r in runs.items() if r["group"] == g])):
            med[f"{g}, {label}"] = {k: _median(rows, k) for k in keys}
    stop = {n: r for n, r in runs.items() if r["group"] == "stop"}
    checks = {"overshoot": {"held in": overshoot_check(opts["stop"], {n: r for n, r in stop.items() if r["held_in"]}),
                            "held out": overshoot_check(opts["stop"], {n: r for n, r in stop.items() if not r["held_in"]})},
              "speed_axis": speed_axis_check(opts, runs)}
    return {"options": opts, "runs": runs, "simulated": sims, "medians": med, "checks": checks,
            "held_in": sorted(n for n, r in runs.items() if r["held_in"]),
            "held_out": sorted(n for n, r in runs.items() if not r["held_in"])}


def plot_approach(result: dict, path) -> None:
    """Speed / peak along the line (m from the target) per run: held in, held
    out and the fitted walker, for avoid-stop and avoid-through."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for a, g in zip(ax, ("stop", "through")):
        for n, r in result["runs"].items():
            if r["group"] != g:
                continue
            a.plot(PROFILE_S, r["profile"], color="C0" if r["held_in"] else "C1", alpha=0.6, lw=1)
            a.plot(PROFILE_S, result["simulated"][n]["profile"], "k", alpha=0.3, lw=0.8)
        a.plot([], [], color="C0", label="held in (odd runs)")
        a.plot([], [], color="C1", label="held out (even runs)")
        a.plot([], [], "k", label="fit (each run's peak)")
        a.axvline(0, color="grey", ls=":")
        a.set(title=f"avoid-{g}", xlabel="along the line from the drone's start (m)")
        a.legend(fontsize=7)
    ax[0].set_ylabel("speed / peak")
    fig.suptitle("Approach profile fitted to the odd-numbered avoidance runs: "
                 + "; ".join(f"{g}: {o}" for g, o in result["options"].items()), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------ chasers (measured)

#: Chase runs: held in (the protocols' own runs) and held out (the unlabelled chases).
CHASE_HELD_IN = ("general1", "maze1")
CHASE_HELD_OUT = ("test1", "test2")
#: Distances below which the person counts as close (m).
CLOSE = (1.0, 0.5)
#: A person slower than this (m/s) stands (a choice).
STILL = 0.1


def chase_stats(tracks) -> dict:
    """Distributions of a chase, pooled over ``tracks`` (gaps excluded).

    Returns
    -------
    dict
        ``tracked_s``; percentiles 10/50/90/99 of the person's horizontal speed
        (``speed_p``), of the separation (``sep_p``) and of the closing speed
        (``closing_p``, m/s, minus the rate of change of the separation);
        ``frac_close`` (share of the time within each of :data:`CLOSE`),
        ``close_bout_s`` (median length of the stretches within 1 m, s), and
        the person within 1 m: ``close_speed_p50`` (median speed, m/s) and
        ``close_still`` (share of that time slower than :data:`STILL`).
    """
    v, d, c, bouts, vc = [], [], [], [], []
    for tr in tracks:
        dist = tr.dist
        v.append(np.hypot(*np.diff(tr.person, axis=0).T) / DT)
        c.append(-np.diff(dist) / DT)
        d.append(dist)
        vc.append(v[-1][np.nan_to_num(dist[1:], nan=np.inf) < CLOSE[0]])
        close = np.nan_to_num(dist, nan=np.inf) < CLOSE[0]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], close.astype(int), [0]])))
        bouts += list((edges[1::2] - edges[::2]) * DT)
    v, d, c, vc = (np.concatenate(x) for x in (v, d, c, vc))
    v, d, c, vc = v[np.isfinite(v)], d[np.isfinite(d)], c[np.isfinite(c)], vc[np.isfinite(vc)]
    q = (10, 50, 90, 99)
    return {"tracked_s": float(d.size * DT),
            "speed_p": np.percentile(v, q).tolist(), "sep_p": np.percentile(d, q).tolist(),
            "closing_p": np.percentile(c, q).tolist(),
            "frac_close": [float(np.mean(d < x)) for x in CLOSE],
            "close_bout_s": float(np.median(bouts)) if bouts else 0.0,
            "close_speed_p50": float(np.median(vc)) if vc.size else None,
            "close_still": float(np.mean(vc < STILL)) if vc.size else None}


def trajectory_track(tr, person: int = 0) -> Track:
    """The :class:`Track` of one simulated person in an :class:`catchme.eval.sim.runner.Trajectory`."""
    return track_from_arrays(tr.t, tr.people[:, person, :2], tr.pose[:, :2])


#: The drone counts as airborne above this height (m).
AIRBORNE_Z = 0.5
#: Seconds before the last airborne sample left out of the approaches: the
#: person takes the drone by hand to land it (test1, test2 end in contact).
LANDING_S = 3.0


def approach_minima(t, drone_xy, person_xy, within: float = CLOSE[0]) -> list[float]:
    """The closest separation (m) of each approach: each stretch of at least
    two samples with the person within ``within`` m of the drone (NaN samples
    end a stretch). Inputs on one clock, shapes (n,), (n, 2), (n, 2)."""
    sep = np.hypot(*(np.asarray(person_xy, float) - np.asarray(drone_xy, float)).T)
    inside = np.isfinite(sep) & (sep < within)
    edges = np.flatnonzero(np.diff(np.r_[0, inside.astype(int), 0]) != 0).reshape(-1, 2)
    return [float(sep[a:b].min()) for a, b in edges if b - a >= 2]


def flight_approach_minima(flight) -> list[float]:
    """:func:`approach_minima` of a chase log: airborne samples (z >
    :data:`AIRBORNE_Z`) on a :data:`DT` grid, the last :data:`LANDING_S` s of
    flight left out."""
    h, d = flight.helmet, flight.drone
    t = np.arange(max(h.t[0], d.t[0]), min(h.t[-1], d.t[-1]), DT)
    dp, hp = d.at(t), h.at(t)
    air = dp[:, 2] > AIRBORNE_Z
    if not air.any():
        return []
    keep = air & (t < t[np.flatnonzero(air)[-1]] - LANDING_S)
    dp[~keep] = np.nan
    return approach_minima(t, dp[:, :2], hp[:, :2])


def fit_reach(flights) -> dict:
    """The chaser's ``reach``: the 10th and 90th percentiles of the held-in
    logs' closest approaches (:func:`flight_approach_minima`), beside each
    run's minima and the held-out share inside / below the range."""
    per = {f.name: flight_approach_minima(f) for f in flights}
    inn = [m for n in CHASE_HELD_IN for m in per.get(n, [])]
    out = [m for n in CHASE_HELD_OUT for m in per.get(n, [])]
    if len(inn) < 5:
        raise ValueError(f"fit_reach needs the held-in runs' approaches; found {len(inn)}")
    lo, hi = (round(float(np.percentile(inn, q)), 2) for q in (10, 90))
    res = {"reach": [lo, hi], "runs": per, "held in": sorted(inn), "held out": sorted(out)}
    if out:
        o = np.array(out)
        res["held out check"] = {"n": int(o.size), "median": float(np.median(o)),
                                 "below": float(np.mean(o < lo)), "inside": float(np.mean((o >= lo) & (o <= hi))),
                                 "above": float(np.mean(o > hi)), "held in median": float(np.median(inn))}
    return res


def measure_chase(flights, simulated: dict | None = None) -> dict:
    """Chase distributions of the held-in and held-out runs, per run and pooled,
    beside ``simulated`` (label -> list of Tracks) when given. A measurement:
    the chaser is not fitted here."""
    tracks = {f.name: track_of(f) for f in flights}
    out = {"runs": {n: chase_stats([t]) for n, t in tracks.items()},
           "held_in": list(CHASE_HELD_IN), "held_out": list(CHASE_HELD_OUT)}
    for label, names in (("held in", CHASE_HELD_IN), ("held out", CHASE_HELD_OUT)):
        if any(n in tracks for n in names):  # a group without logs has no statistics
            out[label] = chase_stats([tracks[n] for n in names if n in tracks])
    for label, trs in (simulated or {}).items():
        out[label] = chase_stats(trs)
    return out


# ------------------------------------------------------------------ chaser (fitted)

#: Grids of the chaser fit: PersonParams.reaction (s), commit_distance and standoff (m).
CHASE_REACTION_GRID = (0.3, 0.6, 1.0)
CHASE_COMMIT_GRID = (0.0, 0.5, 1.0)
CHASE_STANDOFF_GRID = (0.0, 1.0, 1.5, 2.0, 2.5)
#: Error scales of :func:`chase_error`: separation percentiles are relative,
#: closing-speed percentiles in m/s, the share of time within 1 m absolute.
CHASE_CLOSING_SCALE, CHASE_CLOSE_SCALE = 0.3, 0.1


def chase_speeds(track) -> dict:
    """The chaser's speed options from one logged chase: ``mean_speed`` = the
    helmet's mean horizontal speed, ``peak_speed`` = its 90th percentile (the
    chaser redraws its speed uniformly in [2 mean - peak, peak], so this keeps
    both the mean and the spread of the log's sustained speeds; m/s, 2 decimals)."""
    v = _speed(track)
    v = v[np.isfinite(v)]
    return {"mean_speed": round(float(v.mean()), 2), "peak_speed": round(float(np.percentile(v, 90)), 2)}


def chase_error(sim: dict, target: dict) -> float:
    """Mismatch of two :func:`chase_stats`: squared relative error of the
    separation's 10/50/90th percentiles, plus the closing speed's 10/50/90th
    percentiles in units of :data:`CHASE_CLOSING_SCALE` m/s, plus the share of
    time within 1 m in units of :data:`CHASE_CLOSE_SCALE`, plus the squared
    relative error of the person's median speed: the speed options are fixed
    by :func:`chase_speeds` (mean and spread of the draws), but how much of the
    time the person stands is the behaviour's. No outcome enters."""
    sep = sum((s / t - 1) ** 2 for s, t in zip(sim["sep_p"][:3], target["sep_p"][:3]))
    clo = sum(((s - t) / CHASE_CLOSING_SCALE) ** 2 for s, t in zip(sim["closing_p"][:3], target["closing_p"][:3]))
    near = ((sim["frac_close"][0] - target["frac_close"][0]) / CHASE_CLOSE_SCALE) ** 2
    walk = (sim["speed_p"][1] / target["speed_p"][1] - 1) ** 2
    return float(sep + clo + near + walk)


def fit_chase(flights, simulate) -> dict:
    """Fit the chaser to the held-in chase logs (:data:`CHASE_HELD_IN`).

    The speeds come from the logs (:func:`chase_speeds`: open space from
    general1, maze from maze1); then (``reaction``, ``commit_distance``,
    ``standoff``) are chosen on :data:`CHASE_REACTION_GRID` x
    :data:`CHASE_COMMIT_GRID` x :data:`CHASE_STANDOFF_GRID` as the smallest :func:`chase_error` between the pooled held-in statistics and the
    simulated chases at general1's speeds. A stand-off is needed: without
    one (standoff 0) a pursuer closes all the time (median closing speed well
    above the logs' 0), whatever its reaction or lunge.

    Parameters
    ----------
    flights : list of catchme.eval.data.flights.Flight
        At least the held-in runs; held-out ones are shown beside the fit.
    simulate : callable
        ``simulate(reaction, commit_distance, standoff, mean_speed, peak_speed)`` -> list
        of :class:`Track` (closed-loop chases, e.g. the harness's open-space
        cell with the as-flown heuristic: the caller passes it in, so this
        module does not depend on the harness).

    Returns
    -------
    dict
        ``options`` (``chaser_reaction``, ``chaser_commit_distance``,
        ``chaser_standoff``), ``speeds`` (per protocol: ``open-space``,
        ``maze``), ``grid`` (rows reaction, commit_distance, standoff, error), plus :func:`measure_chase`'s
        per-run / held-in / held-out statistics and ``fit`` (the chosen
        simulated chases' statistics).
    """
    tracks = {f.name: track_of(f) for f in flights}
    missing = [n for n in CHASE_HELD_IN if n not in tracks]
    if missing:
        raise ValueError(f"fit_chase needs the held-in runs; missing {missing}")
    speeds = {"open-space": chase_speeds(tracks["general1"]), "maze": chase_speeds(tracks["maze1"])}
    out = measure_chase(flights)
    target = out["held in"]
    grid, best = [], None
    for cand in itertools.product(CHASE_REACTION_GRID, CHASE_COMMIT_GRID, CHASE_STANDOFF_GRID):
        st = chase_stats(simulate(*cand, **speeds["open-space"]))
        err = chase_error(st, target)
        grid.append([*cand, round(err, 4)])
        if best is None or err < best[0]:
            best = (err, cand, st)
    out.update(options=dict(zip(("chaser_reaction", "chaser_commit_distance", "chaser_standoff"), best[1])),
               speeds=speeds, grid=grid, fit=best[2], fit_error=best[0])
    # The reach is read off the logs directly (fit_reach); the grid's chases fly
    # the scenario files' reach, so it is fitted first and copied there.
    try:
        out["reach"] = fit_reach(flights)
        out["options"]["reach"] = out["reach"]["reach"]
    except ValueError as e:  # logs without approaches within 1 m: no reach to read
        out["reach"] = {"error": str(e)}
    return out


def plot_chase(result: dict, path) -> None:
    """Percentiles (10/50/90/99) of speed, separation and closing speed, and the
    time within 1 m / 0.5 m: each run, held in and held out pooled, the fit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = {f"{n} ({'held in' if n in CHASE_HELD_IN else 'held out'})": s for n, s in result["runs"].items()}
    rows.update({k + ", pooled": result[k] for k in ("held in", "held out") if k in result})
    rows["fit (simulated)"] = result["fit"]
    fig, ax = plt.subplots(1, 4, figsize=(15, 3.8))
    q = (10, 50, 90, 99)
    for k, (key, label) in enumerate((("speed_p", "person speed (m/s)"), ("sep_p", "separation (m)"),
                                      ("closing_p", "closing speed (m/s)"))):
        for i, (name, st) in enumerate(rows.items()):
            style = dict(color="k", lw=2, marker="s") if name.startswith("fit") else dict(marker="o", alpha=0.7)
            ax[k].plot(st[key], q, label=name, **style)
        ax[k].set(xlabel=label, ylabel="percentile")
    x = np.arange(len(rows))
    ax[3].bar(x - 0.2, [s["frac_close"][0] for s in rows.values()], 0.4, label="within 1 m")
    ax[3].bar(x + 0.2, [s["frac_close"][1] for s in rows.values()], 0.4, label="within 0.5 m")
    ax[3].set_xticks(x, list(rows), rotation=60, ha="right", fontsize=6)
    ax[3].set(ylabel="share of the time")
    ax[0].legend(fontsize=6)
    ax[3].legend(fontsize=7)
    o = result["options"]
    fig.suptitle(f"Chaser fitted to general1, maze1 (held out test1, test2; no outcome used): "
                 f"reaction {o['chaser_reaction']} s, commit_distance {o['chaser_commit_distance']} m, "
                 f"standoff {o['chaser_standoff']} m, "
                 f"speeds {result['speeds']}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
