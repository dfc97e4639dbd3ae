"""People fitted to the thesis's Vicon logs (issue 12, point 3), not to outcome counts.

Each fit measures statistics of the helmet track in a documented subset of the
runs (the *held-in* runs), chooses behaviour options whose simulated tracks
give the same statistics, and reports the statistics of the fit, of every
held-in run and of the remaining (held-out) runs side by side. No outcome of
any protocol (the thesis's counts) enters a fit, so every protocol's outcome
is out-of-sample.

Tracks come from :mod:`eval.flights` (cleaned logs; gaps never bridged). All
statistics are taken on a regular grid of :data:`DT` seconds, interpolated
between logged samples (never across a gap), so the irregular sampling does
not weight them.
"""
from __future__ import annotations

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
    """The helmet-minus-drone :class:`Track` of an :class:`eval.flights.Flight`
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
        per reversal; tracked time if none).
    """
    starts, means, segs, speeds = [], [], [], []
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
        "reversals": revs, "tracked_s": tracked,
        "reversal_interval": tracked / max(revs, 1),
    }


def simulate_circle(options: dict, seeds, duration: float = 30.0, dt: float = 0.01) -> list[Track]:
    """Tracks of the ``circle`` behaviour alone around a fixed drone (no policy):
    ``options`` as in a scenario file (``circle_radius`` required)."""
    from eval.sim.people import Circle, PersonParams
    from eval.sim.world import World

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

    Returns
    -------
    dict
        ``options`` (for a ``circle`` person), ``runs`` (stats per run),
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
    return {"options": opts, "circle_radius_simulated": base["circle_radius"], "runs": runs,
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
