"""The flight atlas: what each thesis Vicon run measures (docs/thesis-flights.md).

Per avoidance run (:func:`avoidance_row`): the person's horizontal speed (peak,
mean over the run-in, at 1 m from the drone), the drone's reaction distance, its
escape angle relative to the approach, its escape speeds, the minimum separation
and the outcome under :func:`outcome`'s crash rule. Per chase (:func:`chase_row`):
the distributions of person speed, separation, closing speed and time spent close.
Separations are horizontal, helmet to drone (the person is upright: the helmet
marks the body's axis). Every speed is a difference by logged times
(:meth:`catchme.eval.data.flights.Body.velocity`, 0.2 s span).
"""
from __future__ import annotations

import math

import numpy as np

from catchme.eval.data import flights as F

#: Crash rule, loss of control: the drone tilts more than this (degrees) ...
CRASH_TILT_DEG = 30.0
#: ... or drops below this height (m) ...
CRASH_Z = 0.5
#: ... within this long (s) after its reaction (later drops are the landing).
CRASH_WINDOW = 5.0
#: Contact: the helmet's horizontal distance (m) at or just before the loss of
#: control is below this (shoulder half-width ~0.2 m plus the drone's arm).
CONTACT_SEP = 0.3
#: How long before the loss of control (s) a contact counts as its cause.
CONTACT_LEAD = 0.5
#: Wall: the drone is within this distance (m) of the wall line (see :func:`outcome`).
WALL_MARGIN = 0.3
#: The escape is measured this long after the reaction (s).
ESCAPE_SPAN = 1.5
#: "Close" for the chases (m).
CLOSE = (0.5, 1.0)


def _sep(f: F.Flight) -> np.ndarray:
    hd = f.helmet_at(f.drone.t)
    return np.hypot(*(hd[:, :2] - f.drone.pos[:, :2]).T)


def outcome(f: F.Flight) -> dict:
    """Outcome of an avoidance run under the stated crash rule.

    Crashed when, within :data:`CRASH_WINDOW` s of the reaction, the drone tilts
    beyond :data:`CRASH_TILT_DEG` or drops below :data:`CRASH_Z` (the onset is the
    first such sample). The cause: ``contact`` if the separation fell below
    :data:`CONTACT_SEP` in the :data:`CONTACT_LEAD` s up to the onset; else
    ``wall`` if the drone at the onset is within :data:`WALL_MARGIN` of, or past,
    the wall line (perpendicular to the approach through the helmet's farthest
    point along it: the person walks to the wall in avoid-through, stops before it
    in avoid-stop, so this is a lower bound on the wall's distance); else
    ``loss of control`` after the dodge.
    """
    r = F.reaction(f)
    d = f.drone
    if r is None:
        return {"crashed": False, "cause": None, "onset": None}
    win = (d.t > r.t) & (d.t <= r.t + CRASH_WINDOW)
    bad = np.flatnonzero(win & ((d.tilt_deg() > CRASH_TILT_DEG) | (d.pos[:, 2] < CRASH_Z)))
    if bad.size == 0:
        return {"crashed": False, "cause": None, "onset": None}
    i = int(bad[0])
    sep = _sep(f)
    lead = (d.t >= d.t[i] - CONTACT_LEAD) & (d.t <= d.t[i])
    u = approach_direction(f)
    h = f.helmet
    far = np.nanmax(h.pos[:, :2] @ u) if h is not None else np.inf
    if np.nanmin(np.where(lead, sep, np.inf)) < CONTACT_SEP:
        cause = "contact"
    elif f.group == "avoid-through" and d.pos[i, :2] @ u > far - WALL_MARGIN:
        cause = "wall"
    else:
        cause = "loss of control"
    return {"crashed": True, "cause": cause, "onset": float(d.t[i] - r.t)}


def approach_direction(f: F.Flight) -> np.ndarray:
    """Unit vector of the person's run-in (helmet, onset to reaction)."""
    a, b = F.run_in(f)
    v = f.helmet.pos[b, :2] - f.helmet.pos[a, :2]
    return v / np.linalg.norm(v)


def avoidance_row(f: F.Flight) -> dict:
    """The atlas numbers of one avoid-stop or avoid-through run (see module doc)."""
    r = F.reaction(f)
    h, d = f.helmet, f.drone
    a, b = F.run_in(f)
    hv = h.horizontal_speed()
    sep = _sep(f)
    hsep = np.hypot(*(d.at(h.t)[:, :2] - h.pos[:, :2]).T)
    one = np.flatnonzero((hsep < 1.0) & (h.t >= h.t[a]))
    u = approach_direction(f)
    j = int(np.searchsorted(d.t, r.t + ESCAPE_SPAN))
    j = min(j, d.t.size - 1)
    esc = d.pos[j, :2] - r.hover[:2]
    ang = math.degrees(math.atan2(u[0] * esc[1] - u[1] * esc[0], u @ esc))
    dv = d.horizontal_speed()
    w = (d.t >= r.t) & (d.t <= r.t + ESCAPE_SPAN)
    ts = F.thesis_speed(f)
    o = outcome(f)
    return {
        "name": f.name, "group": f.group,
        "person_peak": float(np.nanmax(hv[a:])), "person_mean_runin": ts["corrected"],
        "person_at_1m": float(hv[one[0]]) if one.size else None,
        "thesis_metric": ts["thesis_metric"],
        "reaction_distance": r.distance, "reaction_t": r.t,
        "escape_angle_deg": ang, "escape_peak": float(np.nanmax(dv[w])),
        "escape_mean": float(np.linalg.norm(esc) / (d.t[j] - r.t)),
        "min_separation": float(np.nanmin(sep[d.t >= r.t - 2.0])),
        "hover": [float(x) for x in r.hover],
        **o,
    }


def chase_row(f: F.Flight, span: float = F.SPEED_SPAN) -> dict:
    """Distributions of one chase (airborne drone and tracked helmet only): person
    speed, separation, closing speed (minus the separation's time derivative by
    logged drone times, positive = closing) and the time spent within each of
    :data:`CLOSE` metres (fraction of the tracked airborne time and episodes)."""
    d = f.drone
    sep = _sep(f)
    air = d.pos[:, 2] > CRASH_Z
    ok = air & np.isfinite(sep)
    k = np.searchsorted(d.t, d.t - span / 2, side="right") - 1
    j = np.searchsorted(d.t, d.t + span / 2, side="left")
    k, j = np.clip(k, 0, d.t.size - 1), np.clip(j, 0, d.t.size - 1)
    good = ok & ok[k] & ok[j] & (d.t[j] - d.t[k] <= span + 2 * d.max_gap) & (j > k)
    closing = np.full(d.t.size, np.nan)
    closing[good] = -(sep[j[good]] - sep[k[good]]) / (d.t[j[good]] - d.t[k[good]])
    hv = f.helmet.horizontal_speed()
    hair = d.at(f.helmet.t)[:, 2] > CRASH_Z
    dt = np.diff(d.t, append=d.t[-1])
    dt = np.where(dt <= d.max_gap, dt, 0.0)
    tracked = float(dt[ok].sum())

    def q(x):
        x = x[np.isfinite(x)]
        return {"n": int(x.size), "mean": float(x.mean()), "p10": float(np.percentile(x, 10)),
                "p50": float(np.percentile(x, 50)), "p90": float(np.percentile(x, 90)),
                "min": float(x.min()), "max": float(x.max())}

    close = {}
    for c in CLOSE:
        inside = ok & (sep < c)
        starts = np.flatnonzero(inside & ~np.concatenate([[False], inside[:-1]]))
        close[f"{c:.1f}"] = {"fraction": float(dt[inside].sum() / tracked) if tracked else None,
                             "seconds": float(dt[inside].sum()), "episodes": int(starts.size)}
    return {"name": f.name, "group": f.group, "tracked_s": tracked,
            "person_speed": q(hv[hair]), "separation": q(sep[ok]), "closing_speed": q(closing),
            "close": close, "_series": {"person_speed": hv[hair], "separation": sep[ok],
                                         "closing_speed": closing[np.isfinite(closing)]}}


def bias_summary(rows: dict) -> dict:
    """Ratios corrected / thesis: against the published speeds (avoid-stop) and
    against the script's metric recomputed (both tests): median, min, max."""
    def s(x):
        x = np.asarray(x, float)
        return {"median": float(np.median(x)), "min": float(x.min()), "max": float(x.max()), "n": int(x.size)}
    pub = [r["corrected"] / r["thesis"] for r in rows.values() if r["thesis"] is not None]
    met = {g: [r["corrected"] / r["thesis_metric"] for r in rows.values() if r["group"] == g]
           for g in ("avoid-stop", "avoid-through")}
    rep = [r["thesis_metric"] / r["thesis"] for r in rows.values() if r["thesis"] is not None]
    return {"corrected_over_published": s(pub), "script_replica_over_published": s(rep),
            **{f"corrected_over_metric_{g}": s(v) for g, v in met.items()},
            "corrected_over_metric_all": s(met["avoid-stop"] + met["avoid-through"])}


def corrected_speeds(root=None) -> dict[str, dict]:
    """Per avoid-stop and avoid-through run: ``thesis`` (the published Fig. 5.4
    speed, avoid-stop only; None for avoid-through, whose published order does not
    match the files), ``thesis_metric`` (the script's number recomputed),
    ``corrected`` (m/s, by logged time) and ``crashed`` (the published outcome for
    avoid-stop, :func:`outcome` for avoid-through).
    """
    out = {}
    for name in F.list_runs(root):
        g = F.group_of(name)
        if g not in ("avoid-stop", "avoid-through"):
            continue
        f = F.load_run(name, root)
        s = F.thesis_speed(f)
        if s is None:
            continue
        k = int(name.removeprefix("approach")) - 1 if g == "avoid-stop" else None
        crashed = F.THESIS_STOP_CRASHED[k] if k is not None else outcome(f)["crashed"]
        out[name] = {"group": g, "thesis": F.THESIS_STOP_SPEEDS[k] if k is not None else None,
                     "thesis_metric": s["thesis_metric"], "corrected": s["corrected"],
                     "mean_dt": s["mean_dt"], "crashed": bool(crashed)}
    return out
