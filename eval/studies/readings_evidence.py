"""Which code flew which test: the three readings of the heuristic scored against the thesis's logs.

Issue 21, point 1 (analysis only: nothing here is fitted, and no preset or default
is changed). For every protocol with a Vicon log, the same statistics are computed
on the real flights (:mod:`catchme.eval.data.flights`) and on simulated flights of
each reading (``as_flown``, ``as_python_controller``, ``as_written``,
:class:`catchme.policy.HeuristicSettings`), by one function applied to both:

- focus (yaw1, yaw2; :func:`focus_stats`): the share of tracked time with the
  person within +-:data:`FRONT_HALF_DEG` of the drone's front, the correlation of
  the heading rate with the rate of the person's bearing from the drone (world
  frame), and the median absolute bearing. Simulated: each log's helmet track
  replayed as a ``replay`` person around the drone hovering where the real one
  hovered (:func:`focus_replay_run`, variant ``focus``), and the harness's
  ``focus`` cell :data:`FOCUS_CELL` (the fitted circling walker, 2 m); these cells also fly
  :data:`DIAGNOSTIC` (the C app with the prose's planar detector), which is no
  reading and enters no verdict;
- chases (general1, test1, test2 open space; maze1 maze; :func:`chase_stats`),
  simulated in the harness's cells (:func:`harness_scenario`: the logged chaser
  speeds and the calibrated chaser, as ``catchme reproduce`` flies them):
  drone speed quantiles, share of time moving faster than :data:`MOVING`, the
  speed away from the person while within :data:`AWAY_WITHIN` m (median),
  separation p5/p50/p90, share of time within :data:`CLOSE` m. Simulated: the
  ``open-space`` (variant full) and ``maze`` (variant avoid) scenarios flown the
  whole 120 s (``stop_on_crash=False``: a caught drone flies on, so the
  distributions cover the same length as the logs; the outcomes are reported);
- avoid runs (approach*, approachThrough*): reaction distance and escape angle by
  :func:`catchme.eval.studies.flight_replay.metrics` on the recorded drone and on
  the replay of each run with the recorded helmet track.

Both kinds of trajectory are first put on one uniform clock (:func:`make_track`,
:data:`GRID` s, never interpolating across a gap longer than
:data:`catchme.eval.data.flights.MAX_GAP`): the real drone's Vicon pose (heading =
Vicon yaw + :data:`catchme.eval.data.flights.YAW_OFFSET_DEG`, airborne samples
only) and helmet (:func:`from_flight`), the simulated pose and person of a
:class:`catchme.eval.sim.runner.Trajectory` (:func:`from_trajectory`).
Separations are horizontal, centre to centre (helmet to drone), as in the flight
atlas. Rates and speeds are central differences over :data:`RATE_SPAN` s.

Run::

    python -m catchme.eval.studies.readings_evidence [--runs N] [--avoid-runs K] [--out DIR]

writes ``DIR/evidence.json`` and ``DIR/evidence.md`` (the table of
docs/reproduction.md "Which code flew which test").
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchme.eval.errors import UserError

#: The readings compared (HeuristicSettings presets).
READINGS = ("as_flown", "as_python_controller", "as_written")
#: A diagnostic, not a reading: the C app with the prose's planar detector (flown in the
#: focus cells only, to separate the detector from the rest of the state machine).
DIAGNOSTIC = "as_flown+planar_detector"
#: Columns of the table: the readings, then the diagnostic (never in a verdict).
COLUMNS = READINGS + (DIAGNOSTIC,)
#: Uniform clock of every statistic (s).
GRID = 0.05
#: Span of the central differences (s).
RATE_SPAN = 0.2
#: Half-width of "in front" (deg): the front sensor's 45 deg field of view is +-22.5.
FRONT_HALF_DEG = 45.0
#: "Within" for the speed away from the person (m).
AWAY_WITHIN = 1.0
#: "Close" for the chases (m).
CLOSE = 0.5
#: Contact (m, drone to person centre): the simulator's capture radius, person
#: radius 0.21 + drone radius 0.07.
CONTACT = 0.28
#: A drone faster than this (m/s) counts as moving.
MOVING = 0.1
#: Shortest track a statistic is computed on (s).
MIN_TRACK_S = 2.0
#: Fewest tracked samples for a correlation or a quantile.
MIN_SAMPLES = 10
#: Seconds of flight left out at the end of a chase log (the landing by hand),
#: as the chasers' reach fit leaves them out.
from catchme.eval.studies.people_fit import LANDING_S  # noqa: E402
#: Real runs per protocol.
FOCUS_LOGS = ("yaw1", "yaw2")
CHASE_LOGS = {"open-space": ("general1", "test1", "test2"), "maze": ("maze1",)}
#: The focus protocol's cell flown beside the replays (radius 2 m, as yaw1/yaw2).
FOCUS_CELL = "r2.0"
#: Variant each protocol is flown in (the thesis: maze avoidance only, open space full).
CHASE_VARIANT = {"open-space": "full", "maze": "avoid"}
#: Seconds of hover before the focus log's helmet track starts, on the simulated clock.
FOCUS_LEAD = 1.0
#: How a focus replay's policy starts. "focus": at the first tracked sample of
#: both focus logs the person is within 20 deg of the front sensor and the
#: heading stands still over the next 2 s (:func:`focus_start_evidence`; a
#: SEARCH drone turns 30-50 deg in 2 s), so the detection came before the track.
FOCUS_START = "focus"
#: The focus scenario's deck tilt (eval/scenarios/focus.toml, from yaw1, yaw2).
FOCUS_TRIM = (-0.42, -1.7)


class EvidenceError(UserError, ValueError):
    """A trajectory the statistics cannot use (too short, bad times, nothing tracked)."""


@dataclass(frozen=True)
class Track:
    """A drone and one person on a uniform clock (NaN where either is untracked).

    Attributes
    ----------
    t : ndarray (N,)
        Times (s), step :data:`GRID`.
    drone : ndarray (N, 2)
        Drone horizontal position (m).
    heading : ndarray (N,)
        Front sensor heading (rad, world frame, counter-clockwise).
    person : ndarray (N, 2)
        Person (helmet) horizontal position (m).
    """

    t: np.ndarray
    drone: np.ndarray
    heading: np.ndarray
    person: np.ndarray


def _resample(t, x, grid, max_gap):
    """Columns ``x`` (n, k) sampled at ``t`` (n,) linearly on ``grid``; NaN outside
    the samples, across intervals longer than ``max_gap`` and next to NaN samples."""
    n = t.size
    j = np.searchsorted(t, grid, side="right")
    jj = np.clip(j, 1, n - 1)
    a = ((grid - t[jj - 1]) / (t[jj] - t[jj - 1]))[:, None]
    out = x[jj - 1] + a * (x[jj] - x[jj - 1])
    ok = (j > 0) & ((j < n) | (grid == t[-1])) & ((t[jj] - t[jj - 1]) <= max_gap)
    out[~ok] = np.nan
    return out


def _check_times(t, what):
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 2:
        raise EvidenceError(f"{what}: needs at least 2 samples, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise EvidenceError(f"{what}: {int(np.sum(~np.isfinite(t)))} non-finite sample times")
    if np.any(np.diff(t) <= 0):
        raise EvidenceError(f"{what}: sample times must increase strictly")
    return t


def make_track(t, drone_xy, heading, person_t, person_xy, grid: float = GRID,
               max_gap: float = 0.2) -> Track:
    """Put a drone (``t``, ``drone_xy``, ``heading``) and a person (``person_t``,
    ``person_xy``) on one uniform clock over their common span.

    Parameters
    ----------
    t : array (N,)
        Drone sample times (s), strictly increasing.
    drone_xy : array (N, 2)
        Drone positions (m); NaN rows are untracked (e.g. not airborne).
    heading : array (N,)
        Front sensor heading (rad); unwrapped here before interpolation.
    person_t, person_xy : array (M,), array (M, 2)
        The person's samples.
    grid : float
        Clock step (s).
    max_gap : float
        Longest interval interpolated across (s).

    Returns
    -------
    Track

    Raises
    ------
    EvidenceError
        Fewer than 2 samples, non-finite or non-increasing times, a common span
        shorter than :data:`MIN_TRACK_S`, or no sample where both are tracked.
    """
    t = _check_times(t, "drone track")
    pt = _check_times(person_t, "person track")
    drone_xy, person_xy = np.asarray(drone_xy, float), np.asarray(person_xy, float)
    heading = np.asarray(heading, float)
    if drone_xy.shape != (t.size, 2) or heading.shape != (t.size,) or person_xy.shape != (pt.size, 2):
        raise EvidenceError("track: shapes must be t (N,), drone (N, 2), heading (N,), person (M, 2)")
    lo, hi = max(t[0], pt[0]), min(t[-1], pt[-1])
    if hi - lo < MIN_TRACK_S:
        raise EvidenceError(f"track too short: drone and person overlap {max(hi - lo, 0.0):.2f} s, "
                            f"need {MIN_TRACK_S} s")
    g = lo + grid * np.arange(int(math.floor((hi - lo) / grid + 1e-9)) + 1)
    fin = np.isfinite(heading)
    unw = heading.copy()
    if fin.any():
        unw[fin] = np.unwrap(heading[fin])
    d = _resample(t, np.column_stack([drone_xy, unw]), g, max_gap)
    p = _resample(pt, person_xy, g, max_gap)
    both = np.isfinite(d).all(1) & np.isfinite(p).all(1)
    if not both.any():
        raise EvidenceError("track: no sample where both the drone and the person are tracked")
    return Track(g, d[:, :2], d[:, 2], p)


def from_flight(flight, offset_deg: float | None = None, airborne_z: float = 0.5,
                landing_s: float = 0.0) -> Track:
    """The :class:`Track` of a :class:`catchme.eval.data.flights.Flight`: airborne drone
    samples (z > ``airborne_z``), the last ``landing_s`` seconds of flight left
    out, heading = Vicon yaw + ``offset_deg`` (default
    :data:`catchme.eval.data.flights.YAW_OFFSET_DEG`), the helmet."""
    from catchme.eval.data import flights as F
    if flight.helmet is None:
        raise EvidenceError(f"{flight.name}: no helmet track")
    off = math.radians(F.YAW_OFFSET_DEG if offset_deg is None else offset_deg)
    d, h = flight.drone, flight.helmet
    air = d.pos[:, 2] > airborne_z
    if landing_s > 0 and air.any():
        air &= d.t < d.t[np.flatnonzero(air)[-1]] - landing_s
    xy = np.where(air[:, None], d.pos[:, :2], np.nan)
    return make_track(d.t, xy, d.yaw() + off, h.t, h.pos[:, :2], max_gap=d.max_gap)


def from_trajectory(traj, person: int = 0) -> Track:
    """The :class:`Track` of a simulated :class:`catchme.eval.sim.runner.Trajectory`
    (its pose and its ``person``-th person)."""
    return make_track(traj.t, traj.pose[:, :2], traj.pose[:, 3], traj.t, traj.people[:, person, :],
                      max_gap=1.0)


def _rate(x, wrap_angle=False):
    """Central difference over :data:`RATE_SPAN` on the track's clock (NaN at the ends)."""
    n = max(int(round(RATE_SPAN / GRID / 2)), 1)
    out = np.full(x.shape, np.nan)
    dx = x[2 * n:] - x[:-2 * n]
    if wrap_angle:
        dx = np.angle(np.exp(1j * dx))
    out[n:-n] = dx / (2 * n * GRID)
    return out


def _q(x, qs):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < MIN_SAMPLES:
        return {f"p{q}": None for q in qs}
    return {f"p{q}": float(np.percentile(x, q)) for q in qs}


def focus_stats(tr: Track) -> dict:
    """Focus statistics of one track (module docstring).

    Returns
    -------
    dict
        ``tracked_s``; ``front_share`` (share of tracked time with the person's
        bearing within +-:data:`FRONT_HALF_DEG` of the heading);
        ``median_abs_bearing_deg``; ``rate_corr`` (Pearson correlation of the
        heading rate with the world bearing rate); ``heading_rate_p50_dps``,
        ``bearing_rate_p50_dps`` (median absolute rates, deg/s). None where fewer
        than :data:`MIN_SAMPLES` samples.
    """
    rel = tr.person - tr.drone
    bw = np.arctan2(rel[:, 1], rel[:, 0])
    b = np.angle(np.exp(1j * (bw - tr.heading)))
    ok = np.isfinite(b)
    n = int(ok.sum())
    hr, br = _rate(tr.heading), _rate(bw, wrap_angle=True)
    both = np.isfinite(hr) & np.isfinite(br)
    corr = None
    if both.sum() >= MIN_SAMPLES and np.std(hr[both]) > 1e-6 and np.std(br[both]) > 1e-6:
        corr = float(np.corrcoef(hr[both], br[both])[0, 1])
    ab = np.degrees(np.abs(b[ok]))
    return {"tracked_s": n * GRID,
            "front_share": float(np.mean(ab <= FRONT_HALF_DEG)) if n >= MIN_SAMPLES else None,
            "median_abs_bearing_deg": float(np.median(ab)) if n >= MIN_SAMPLES else None,
            "rate_corr": corr,
            "heading_rate_p50_dps": float(np.degrees(np.median(np.abs(hr[both])))) if both.sum() >= MIN_SAMPLES else None,
            "bearing_rate_p50_dps": float(np.degrees(np.median(np.abs(br[both])))) if both.sum() >= MIN_SAMPLES else None}


def focus_start_evidence(tr: Track, span: float = 2.0) -> dict:
    """What the drone did as a focus log's helmet track begins: the person's
    bearing off the front sensor at the first tracked sample (deg) and the
    heading's net turn over the next ``span`` s (deg)."""
    ok = np.flatnonzero(np.isfinite(tr.person[:, 0]) & np.isfinite(tr.heading))
    if ok.size == 0:
        raise EvidenceError("no sample with both bodies tracked")
    i = ok[0]
    j = ok[ok <= i + int(round(span / GRID))][-1]
    rel = tr.person[i] - tr.drone[i]
    bearing = math.atan2(rel[1], rel[0]) - tr.heading[i]
    turn = np.unwrap(tr.heading[i:j + 1])
    return {"bearing_deg": float(np.degrees(np.angle(np.exp(1j * bearing)))),
            "turn_deg": float(np.degrees(turn[-1] - turn[0])), "span_s": float((j - i) * GRID)}


def chase_stats(tr: Track) -> dict:
    """Chase statistics of one track (module docstring).

    Returns
    -------
    dict
        ``tracked_s``; ``speed`` p10/p50/p90 (m/s); ``moving_share`` (share of
        time faster than :data:`MOVING`); ``away_within_1m_p50`` (median drone
        velocity component away from the person while within
        :data:`AWAY_WITHIN` m, m/s; None with fewer than :data:`MIN_SAMPLES`
        such samples); ``separation`` p5/p50/p90 (m); ``close_share`` (share of
        tracked time within :data:`CLOSE` m); ``approaches`` (runs of tracked
        samples within :data:`AWAY_WITHIN` m), ``contact_share`` (share of them
        that come within :data:`CONTACT` m; None without approaches) and
        ``contacts_per_min`` (entries within :data:`CONTACT` m per tracked minute).
    """
    v = np.column_stack([_rate(tr.drone[:, 0]), _rate(tr.drone[:, 1])])
    sp = np.hypot(v[:, 0], v[:, 1])
    rel = tr.drone - tr.person
    sep = np.hypot(rel[:, 0], rel[:, 1])
    ok = np.isfinite(sep)
    with np.errstate(invalid="ignore", divide="ignore"):
        away = np.sum(v * rel, axis=1) / sep
    near = ok & (sep < AWAY_WITHIN) & np.isfinite(away)
    spf = sp[np.isfinite(sp)]
    return {"tracked_s": int(ok.sum()) * GRID,
            "speed": _q(sp, (10, 50, 90)),
            "moving_share": float(np.mean(spf > MOVING)) if spf.size >= MIN_SAMPLES else None,
            "away_within_1m_p50": float(np.median(away[near])) if near.sum() >= MIN_SAMPLES else None,
            "near_1m_s": int(near.sum()) * GRID,
            "separation": _q(sep, (5, 50, 90)),
            "close_share": float(np.mean(sep[ok] < CLOSE)) if ok.sum() >= MIN_SAMPLES else None,
            **approach_stats(sep)}


def _runs(mask) -> list[tuple[int, int]]:
    """(first, last + 1) of every run of True."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def approach_stats(sep) -> dict:
    """Approaches within :data:`AWAY_WITHIN` m and contacts within :data:`CONTACT` m
    of a separation series on the :data:`GRID` clock (NaN: untracked, which
    ends a run)."""
    sep = np.asarray(sep, float)
    ok = np.isfinite(sep)
    near = _runs(ok & (sep < AWAY_WITHIN))
    hit = [bool(np.nanmin(sep[a:b]) < CONTACT) for a, b in near]
    contacts = len(_runs(ok & (sep < CONTACT)))
    minutes = ok.sum() * GRID / 60.0
    return {"approaches": len(near),
            "contact_share": float(np.mean(hit)) if hit else None,
            "contacts_per_min": contacts / minutes if minutes > 0 else None}


#: SEARCH signature: a 1 s window whose heading turns one way, counter-clockwise, at a
#: rate in this band (deg/s; holds the Python controller's 15 and the C app's 25) ...
SEARCH_BAND = (10.0, 30.0)
#: ... with a residual about the straight line below this (deg): a constant rate.
SEARCH_RESIDUAL = 1.0
#: Window and step of the signature (s).
SEARCH_WINDOW, SEARCH_STEP = 1.0, 0.25
#: "Near" for the signature (m).
SEARCH_NEAR = 1.5


def turn_windows(tr: Track) -> np.ndarray:
    """Per 1 s window every 0.25 s with complete drone samples: start time (s),
    the heading's straight-line rate (deg/s) and residual (deg), the drone's
    straight-line speed (m/s) and the person's median distance (m, NaN
    untracked); shape (n, 5)."""
    w, k = int(round(SEARCH_WINDOW / GRID)), int(round(SEARCH_STEP / GRID))
    x = np.arange(w) * GRID
    rows = []
    for i in range(0, tr.t.size - w + 1, k):
        h, d = tr.heading[i:i + w], tr.drone[i:i + w]
        if not (np.isfinite(h).all() and np.isfinite(d).all()):
            continue
        p = np.polyfit(x, h, 1)
        res = float(np.degrees(np.std(h - np.polyval(p, x))))
        v = np.polyfit(x, d, 1)[0]
        dist = np.hypot(*(tr.person[i:i + w] - d).T)
        rows.append((float(tr.t[i]), math.degrees(p[0]), res, float(np.hypot(*v)),
                     float(np.nanmedian(dist)) if np.isfinite(dist).any() else np.nan))
    return np.array(rows).reshape(-1, 5)


def search_like(windows: np.ndarray) -> np.ndarray:
    """The :func:`turn_windows` rows that turn at a constant rate in :data:`SEARCH_BAND`, shape (n,) bool."""
    rate, res = windows[:, 1], windows[:, 2]
    return (res < SEARCH_RESIDUAL) & (rate >= SEARCH_BAND[0]) & (rate <= SEARCH_BAND[1])


def search_signature(tr: Track) -> dict:
    """The SEARCH rotation seen in a track, and whether the drone avoids while in it.

    Over 1 s windows every 0.25 s (complete drone samples only): the heading's
    straight-line rate and residual, the drone's straight-line speed and the
    person's median distance. A window is *search-like* when its rate is within
    :data:`SEARCH_BAND` and its residual below :data:`SEARCH_RESIDUAL` (only
    SEARCH turns at a constant rate one way; the focus PID follows the person).

    Returns
    -------
    dict
        ``windows``, ``search_windows``, ``search_rate_p50`` (deg/s);
        ``near_search_windows`` and ``near_search_speed_p50`` (drone speed, m/s,
        in search-like windows with the person within :data:`SEARCH_NEAR` m);
        ``near_other_windows``, ``near_other_speed_p50`` (the other near windows).
    """
    win = turn_windows(tr)
    a = win[:, 1:]
    srch = search_like(win)
    near = a[:, 3] < SEARCH_NEAR
    med = (lambda m: float(np.median(a[m, 2])) if m.any() else None)
    return {"windows": int(len(a)), "search_windows": int(srch.sum()),
            "search_rate_p50": float(np.median(a[srch, 0])) if srch.any() else None,
            "near_search_windows": int((srch & near).sum()), "near_search_speed_p50": med(srch & near),
            "near_other_windows": int((~srch & near).sum()), "near_other_speed_p50": med(~srch & near)}


# --- simulated flights ---------------------------------------------------------------

def _policy(reading: str, variant: str):
    """The heuristic in ``variant`` with the ``reading`` preset (as ``catchme sim`` builds it)."""
    import catchme.policy as policy
    H = policy.HeuristicSettings
    settings = (H.as_flown(detector=H.as_written().detector) if reading == DIAGNOSTIC
                else getattr(H, reading)())
    return policy.HeuristicPolicy(settings, variant=policy.Variant(variant))


def focus_replay_run(flight, folder: Path, offset_deg: float | None = None, room: dict | None = None,
                     start_state: str = FOCUS_START) -> Path:
    """Write the scenario of one focus log flown again: the drone hovers where and
    how high the real one hovered (its mean pose over the first second of the
    window), heading as the real one did, the helmet track as a ``replay`` person,
    variant ``focus``, in ``room`` (a ``[room]`` table, :func:`catchme.eval.sim.scenario.read_room`;
    default the 7 x 7 m Vicon area); the simulated clock starts
    :data:`FOCUS_LEAD` s before the helmet track; the policy starts in
    ``start_state`` (default :data:`FOCUS_START`). Returns the scenario path."""
    from catchme.eval.data import flights as F
    from catchme.eval.studies.flight_replay import ROOM_HALF
    from catchme.eval.sim.people import PERSON_RADIUS
    from catchme.eval.sim.replay import room_toml
    if room is None:
        room = {"rectangle": [-ROOM_HALF, -ROOM_HALF, ROOM_HALF, ROOM_HALF], "ceiling": 3.0}
    h, d = flight.helmet, flight.drone
    if h is None or h.t.size < 2:
        raise EvidenceError(f"{flight.name}: no helmet track")
    t0 = float(h.t[0]) - FOCUS_LEAD
    w = (d.t >= t0) & (d.t <= t0 + 1.0) & (d.pos[:, 2] > 0.5)
    if not w.any():
        raise EvidenceError(f"{flight.name}: the drone is not airborne when the helmet track starts")
    x, y, z = d.pos[w].mean(0)
    off = math.radians(F.YAW_OFFSET_DEG if offset_deg is None else offset_deg)
    yaw = math.degrees(float(np.angle(np.exp(1j * (d.yaw()[w] + off)).mean())))
    dur = float(h.t[-1] - t0)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{flight.name}-helmet.csv").write_text(
        "t,x,y\n" + "".join(f"{t - t0:.4f},{px:.4f},{py:.4f}\n" for t, (px, py) in zip(h.t, h.pos[:, :2])))
    path = folder / f"{flight.name}.toml"
    path.write_text(
        f'# {flight.name} (focus) flown again with the recorded helmet; written by '
        f'catchme.eval.studies.readings_evidence\nname = "focus-replay-{flight.name}"\n'
        f'description = "focus log {flight.name}, recorded helmet track"\nvariant = "focus"\n'
        f'duration = {dur:.3f}\n\n{room_toml(room)}\n[drone]\nstart = [{x:.4f}, {y:.4f}]\nyaw_deg = {yaw:.2f}\nheight = {z:.3f}\n'
        f'start_state = "{start_state}"\n\n'
        f'[sensor]\ntrim_front_deg = {FOCUS_TRIM[0]}\ntrim_left_deg = {FOCUS_TRIM[1]}\n\n'
        f'[[people]]\nbehaviour = "replay"\ntrack = "{flight.name}-helmet.csv"\nradius = {PERSON_RADIUS}\n')
    return path


def _events(traj):
    states = [e[2] for e in traj.events if e[1] == "policy_state"]
    return {"outcome": traj.outcome, "flight_time": traj.flight_time,
            "detected": any(str(s).lower().endswith("focus") for s in states)}


def _fly(scenario, reading, variant, seed, stop_on_crash=True):
    from catchme.eval.sim import run_episode
    return run_episode(scenario, _policy(reading, variant), seed, log_frames=False,
                       stop_on_crash=stop_on_crash)


def real_rows(root=None) -> dict:
    """The statistics of the real focus and chase logs (name -> dict)."""
    from catchme.eval.data import flights as F
    out = {}
    for n in FOCUS_LOGS:
        f = F.load_run(n, root)
        out[n] = {"focus": focus_stats(from_flight(f)), "start": focus_start_evidence(from_flight(f)),
                  "search": search_signature(from_flight(f)),
                  # sensitivity to the front sensor's offset (its spread over the avoidance runs, 9 deg)
                  "front_share_offset_pm9": [focus_stats(from_flight(f, F.YAW_OFFSET_DEG + s))["front_share"]
                                              for s in (-9.0, 9.0)]}
    for proto, names in CHASE_LOGS.items():
        for n in names:
            # Without the landing: test1 and test2 end with the person taking the
            # drone by hand (LANDING_S).
            tr = from_flight(F.load_run(n, root), landing_s=LANDING_S)
            out[n] = {"protocol": proto, "chase": chase_stats(tr), "search": search_signature(tr)}
    return out


def simulated_focus(seeds, folder: Path, root=None, log=print) -> dict:
    """Per reading: the focus statistics of each replayed focus log and of the
    ``focus`` scenario, per seed (cell -> reading -> list of dicts)."""
    from catchme.eval.data import flights as F
    from catchme.eval.sim import load
    cells = {f"replay-{n}": load(focus_replay_run(F.load_run(n, root), folder)) for n in FOCUS_LOGS}
    cells["focus-scenario"] = harness_scenario("focus", "focus", FOCUS_CELL)
    out = {}
    for cell, sc in cells.items():
        out[cell] = {}
        for r in COLUMNS:
            rows = []
            for s in seeds:
                traj = _fly(sc, r, "focus", s)
                try:
                    st = focus_stats(from_trajectory(traj))
                    sg = search_signature(from_trajectory(traj))
                    st["search_share"] = sg["search_windows"] / sg["windows"] if sg["windows"] else None
                except EvidenceError as e:
                    st = {"error": str(e)}
                rows.append({**st, **_events(traj), "seed": s})
            out[cell][r] = rows
            log(f"{cell} {r}: front share {_med([x.get('front_share') for x in rows])}, "
                f"detected {sum(x['detected'] for x in rows)}/{len(rows)}")
    return out


def harness_scenario(protocol: str, variant: str, cell: str | None = None):
    """The scenario of a harness cell (:func:`catchme.eval.harness.simhook.scenario_for`:
    the protocol's logged chaser speeds and the calibrated people, as ``catchme
    reproduce`` flies it); ``cell`` by name, default the first."""
    from catchme.eval.harness import PROTOCOLS as P
    from catchme.eval.harness.simhook import scenario_for
    cells = P[protocol].make_cells(variant)
    pick = [c for c in cells if cell is None or c.cell == cell]
    if not pick:
        raise EvidenceError(f"{protocol}: no cell {cell!r} (cells: {', '.join(c.cell for c in cells)})")
    return scenario_for(pick[0])


def simulated_chases(seeds, log=print) -> dict:
    """Per protocol and reading: the chase statistics per seed over the whole duration,
    in the harness's cell (:func:`harness_scenario`)."""
    out = {}
    for proto, variant in CHASE_VARIANT.items():
        sc = harness_scenario(proto, variant)
        out[proto] = {}
        for r in READINGS:
            rows = []
            for s in seeds:
                traj = _fly(sc, r, variant, s, stop_on_crash=False)
                tr = from_trajectory(traj)
                rows.append({**chase_stats(tr), "search": search_signature(tr), **_events(traj), "seed": s})
            out[proto][r] = rows
            log(f"{proto} {r}: speed p50 {_med([x['speed']['p50'] for x in rows])}, "
                f"away {_med([x['away_within_1m_p50'] for x in rows])}")
    return out


def avoid_rows(seeds, folder: Path, root=None, log=print) -> dict:
    """Reaction distance and escape angle of every avoidance run, recorded and
    replayed per reading and seed (:mod:`catchme.eval.studies.flight_replay`)."""
    from catchme.eval.data import flights as F
    from catchme.eval.sim import load
    from catchme.eval.studies import flight_replay as fr
    names = [n for n in F.list_runs(root) if F.group_of(n) in fr.GROUPS]
    prepared = {}
    for n in names:
        try:
            prepared[n] = fr.prepare(F.load_run(n, root), math.radians(F.YAW_OFFSET_DEG))
        except ValueError as e:
            log(f"{n}: skipped ({e})")
    rect = fr.room(prepared.values())
    out = {"recorded": {}, "simulated": {r: [] for r in READINGS}}
    for n, run in prepared.items():
        sc = load(fr.write_run(run, rect, folder))
        rec = fr.recorded_metrics(run)
        out["recorded"][n] = {"group": run.group, **rec}
        for r in READINGS:
            for s in seeds:
                sim = fr.simulated_metrics(_fly(sc, r, "avoid", s), run)
                out["simulated"][r].append({"run": n, "group": run.group, "seed": s, "recorded": rec,
                                            "simulated": sim, **fr.compare(rec, sim)})
    for r in READINGS:
        log(f"avoid {r}: {fr.summarise(out['simulated'][r])}")
    return out


# --- summary -------------------------------------------------------------------------

def _med(xs):
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.median(xs)) if xs else None


def _env(xs):
    """(median, min, max, n) of the non-None values."""
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return (float(np.median(xs)), float(min(xs)), float(max(xs)), len(xs)) if xs else (None, None, None, 0)


def verdict(real: float | None, cells: dict) -> dict:
    """Per reading whether ``real`` lies in its seeds' [min, max] envelope, and the
    reading whose median is nearest (``nearest``); ``match`` lists the readings
    whose envelope holds it (empty: no reading matches). The :data:`DIAGNOSTIC`
    column is enveloped but never in ``match`` or ``nearest``."""
    env = {r: _env(v) for r, v in cells.items()}
    if real is None:
        return {"match": [], "nearest": None, "envelopes": env}
    match = [r for r, (m, lo, hi, n) in env.items() if n and lo <= real <= hi and r != DIAGNOSTIC]
    ranked = sorted((abs(m - real), r) for r, (m, lo, hi, n) in env.items() if n and r != DIAGNOSTIC)
    return {"match": match, "nearest": ranked[0][1] if ranked else None, "envelopes": env}


def summarise(real, focus, chases, avoid) -> list[dict]:
    """Table rows: protocol, statistic, real value, per-reading envelopes, verdict."""
    rows = []

    def add(proto, stat, real_v, cells):
        rows.append({"protocol": proto, "statistic": stat, "real": real_v, **verdict(real_v, cells)})

    for n in FOCUS_LOGS:
        for k in ("front_share", "rate_corr", "median_abs_bearing_deg"):
            add(f"focus {n} (replayed)", k, real[n]["focus"][k],
                {r: [x.get(k) for x in focus[f"replay-{n}"][r]] for r in focus[f"replay-{n}"]})
        # a heading turning at a constant SEARCH-like rate: the focus PID following a steady
        # circler does it too, but the C's return to SEARCH after 200 quiet frames does it for good
        sg = real[n]["search"]
        add(f"focus {n} (replayed)", "search-like share of time", sg["search_windows"] / sg["windows"],
            {r: [x.get("search_share") for x in focus[f"replay-{n}"][r]] for r in focus[f"replay-{n}"]})
        # real: FOCUS was entered (yaw rates of both signs that follow the person; SEARCH turns one way)
        add(f"focus {n} (replayed)", "detected share", 1.0,
            {r: [float(np.mean([x["detected"] for x in v]))] for r, v in focus[f"replay-{n}"].items()})
    fr_real = _med([real[n]["focus"]["front_share"] for n in FOCUS_LOGS])
    add("focus scenario (2 m walker) vs yaw1/yaw2 median", "front_share", fr_real,
        {r: [x.get("front_share") for x in v] for r, v in focus["focus-scenario"].items()})
    for proto, names in CHASE_LOGS.items():
        for key, get in (("speed p50", lambda c: c["speed"]["p50"]), ("speed p90", lambda c: c["speed"]["p90"]),
                         ("moving share", lambda c: c["moving_share"]),
                         ("away within 1 m p50", lambda c: c["away_within_1m_p50"]),
                         ("separation p5", lambda c: c["separation"]["p5"]),
                         ("separation p50", lambda c: c["separation"]["p50"]),
                         ("separation p90", lambda c: c["separation"]["p90"]),
                         ("close share (0.5 m)", lambda c: c["close_share"]),
                         ("1-m approaches reaching contact", lambda c: c["contact_share"]),
                         ("contacts per minute", lambda c: c["contacts_per_min"])):
            rv = [get(real[n]["chase"]) for n in names]
            add(f"{proto} ({', '.join(names)})", key, _med(rv),
                {r: [get(x) for x in chases[proto][r]] for r in READINGS})
    names = CHASE_LOGS["open-space"]
    share = (lambda x: x["search_windows"] / x["windows"] if x["windows"] else None)
    add(f"open-space SEARCH signature ({', '.join(names)})", "search-like share of time",
        _med([share(real[n]["search"]) for n in names]),
        {r: [share(x["search"]) for x in chases["open-space"][r]] for r in READINGS})
    for key in ("search_rate_p50", "near_search_speed_p50", "near_other_speed_p50"):
        # pooled over the open-space logs: the median of the logs that have such windows
        add(f"open-space SEARCH signature ({', '.join(names)})", key,
            _med([real[n]["search"][key] for n in names]),
            {r: [x["search"][key] for x in chases["open-space"][r]] for r in READINGS})
    for g in ("avoid-stop", "avoid-through"):
        rec = [v for v in avoid["recorded"].values() if v["group"] == g]
        for k in ("reaction_distance", "escape_angle_deg"):
            sims = {}
            for r in READINGS:
                per_run = {}
                for x in avoid["simulated"][r]:
                    if x["group"] == g:
                        per_run.setdefault(x["run"], []).append(x["simulated"][k])
                f = (lambda v: abs(v)) if k == "escape_angle_deg" else (lambda v: v)
                # median over the runs of the per-run seed median, per seed index: one value per seed
                seeds = sorted({x["seed"] for x in avoid["simulated"][r]})
                sims[r] = [_med([f(v[i]) if v[i] is not None else None for v in per_run.values() if len(v) > i])
                           for i in range(len(seeds))]
            f = (lambda v: abs(v)) if k == "escape_angle_deg" else (lambda v: v)
            label = "abs escape angle (deg)" if k == "escape_angle_deg" else "reaction distance (m)"
            add(f"{g} ({len(rec)} runs, replayed)", f"median {label}",
                _med([f(v[k]) if v[k] is not None else None for v in rec]), sims)
    return rows


def _fmt(x):
    if x is None:
        return "-"
    return f"{x:.2f}" if abs(x) < 10 else f"{x:.0f}"


def markdown(result) -> str:
    """The evidence table: each cell the seeds' median [min, max]."""
    lines = [f"`{result['command']}` at `{result['commit']}`; {result['seeds']} seeds per simulated cell "
             f"(avoid runs: {result['avoid_seeds']} per run); every number is out-of-sample "
             "(nothing is fitted here).", "",
             "| protocol | statistic | real | " + " | ".join(COLUMNS) + " | in envelope | nearest |",
             "|---|---|---|" + "---|" * len(COLUMNS) + "---|---|"]
    for row in result["table"]:
        cells = []
        for r in COLUMNS:
            m, lo, hi, n = row["envelopes"].get(r, (None, None, None, 0))
            cells.append("-" if not n else (_fmt(m) if n == 1 else f"{_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}]"))
        lines.append(f"| {row['protocol']} | {row['statistic']} | {_fmt(row['real'])} | " + " | ".join(cells)
                     + f" | {', '.join(row['match']) or '**none**'} | {row['nearest'] or '-'} |")
    return "\n".join(lines) + "\n"


def _commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent, timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main(argv=None) -> int:
    """Command line: ``python -m catchme.eval.studies.readings_evidence [--runs N] [--avoid-runs K] [--out DIR]``."""
    from catchme.eval.data import flights as F
    ap = argparse.ArgumentParser(prog="python -m catchme.eval.studies.readings_evidence",
                                 description="The three readings of the heuristic scored against the thesis's "
                                             "Vicon logs (issue 21, point 1).")
    ap.add_argument("--runs", type=int, default=10, help="seeds per simulated focus and chase cell (default 10)")
    ap.add_argument("--avoid-runs", type=int, default=3, help="seeds per replayed avoidance run (default 3)")
    ap.add_argument("--out", type=Path, default=Path("out/readings-evidence"), help="output folder (default out/readings-evidence)")
    a = ap.parse_args(argv)
    if a.runs < 1 or a.avoid_runs < 1:
        print("error: --runs and --avoid-runs must be >= 1", file=sys.stderr)
        return 2
    if F.data_root() is None:
        print("error: the thesis's Vicon logs are not found (set CATCHME_SHARED or CATCHME_FLIGHTS)",
              file=sys.stderr)
        return 2
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()

    def log(msg):
        print(f"[{time.time() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    real = real_rows()
    log("real logs done")
    focus = simulated_focus(range(a.runs), a.out / "scenarios", log=log)
    chases = simulated_chases(range(a.runs), log=log)
    avoid = avoid_rows(range(a.avoid_runs), a.out / "scenarios", log=log)
    result = {"command": f"python -m catchme.eval.studies.readings_evidence --runs {a.runs} "
                         f"--avoid-runs {a.avoid_runs} --out {a.out}",
              "commit": _commit(), "seeds": a.runs, "avoid_seeds": a.avoid_runs,
              "yaw_offset_deg": F.YAW_OFFSET_DEG, "real": real, "focus": focus, "chases": chases,
              "avoid": avoid, "table": summarise(real, focus, chases, avoid),
              "wall_s": None}
    result["wall_s"] = round(time.time() - t0, 1)
    (a.out / "evidence.json").write_text(json.dumps(result, indent=1, default=str))
    (a.out / "evidence.md").write_text(markdown(result))
    print(markdown(result))
    log(f"wrote {a.out}/evidence.json, evidence.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
