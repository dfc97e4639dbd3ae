"""The focus runs and short windows of the chase and maze logs, flown again with the recorded person.

Beside the avoidance runs (:mod:`catchme.eval.studies.flight_replay`), ``catchme
flights replay`` flies:

- **focus** (yaw1, yaw2): the whole log, the recorded helmet circling as a
  ``replay`` person, the drone hovering where and how high the real one hovered,
  variant ``focus`` (the scenario of
  :func:`catchme.eval.studies.readings_evidence.focus_replay_run`). Metrics, the
  same function on both drones (:func:`catchme.eval.studies.readings_evidence.focus_stats`):
  the share of tracked time with the person within +-45 deg of the front sensor,
  the correlation of the heading rate with the person's bearing rate, and whether
  the drone entered FOCUS (simulated: a ``policy_state`` event; recorded: taken as
  yes, as in that study: the real heading follows the person both ways round,
  which SEARCH never does);
- **chase** (general1, test1, test2: open space, variant ``full``) and **maze**
  (maze1, variant ``avoid``): windows of :data:`WINDOW` s (:func:`find_windows`),
  each started from the recorded drone's state at the window start (position,
  height, heading = Vicon yaw + the front sensor's offset, velocity = the
  central difference over 2 x :data:`PRE` s), the recorded helmet replayed from
  that moment. A window never crosses a tracking gap of either body
  (:func:`check_window`) and the drone is airborne through it. Metrics
  (:func:`window_metrics`, both drones on one :data:`GRID` s clock): the
  simulated drone's distance from the recorded one after each of
  :data:`HORIZONS` s and at the window end (beside the recorded drone's own
  displacement over the same time, the error of a drone that stayed put), the
  separation (horizontal, centre to centre) at the window end, and the chase
  statistics of :func:`catchme.eval.studies.readings_evidence.chase_stats` on the
  window (median speed away from the person while within 1 m, drone speed).

The policy starts every window fresh (SEARCH, no memory), whatever state the
real drone's state machine was in: the window's first second shows the
simulated drone's own reaction, not a continuation of the real one's.
Rooms: unless a room file is given (:func:`catchme.eval.sim.scenario.read_room`),
the maze's windows fly in the plan maze1 allows (the shipped maze's,
:mod:`catchme.eval.studies.maze_plan`, in the Vicon frame), the others in the
7 x 7 m Vicon area.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchme.eval.errors import UserError
from catchme.eval.studies import readings_evidence as ev
from catchme.eval.studies.flight_replay import ROOM_HALF

#: The replay's groups, in output order.
GROUPS = ("avoid-stop", "avoid-through", "focus", "chase", "maze")
#: The loader's group (:data:`catchme.eval.data.flights.GROUPS`) -> the replay's.
REPLAY_GROUP = {"avoid-stop": "avoid-stop", "avoid-through": "avoid-through", "focus": "focus",
                "open-space": "chase", "chase": "chase", "maze": "maze"}
#: The heuristic's variant per windowed group (the thesis: open space full, maze avoidance only).
WINDOW_VARIANT = {"chase": "full", "maze": "avoid"}
#: Window length (s), windows per log, and the start-velocity half span (s).
WINDOW, WINDOWS, PRE = 3.0, 8, 0.1
#: Shortest window (s): the chase statistics need 2 s of track.
MIN_WINDOW = ev.MIN_TRACK_S
#: Times after the window start (s) at which the drones are compared (the end too).
HORIZONS = (1.0, 2.0)
#: Clock of the comparison (s).
GRID = 0.05
#: Drone height (m) below which it is not flying.
AIRBORNE = 0.5


class ReplayInputError(UserError, ValueError):
    """A flight or window the replay cannot use; the message names it."""


def default_room(group: str | None = None, root=None) -> dict:
    """The room a group's windows fly in, as a ``[room]`` table: for ``maze``
    the plan maze1 allows (:func:`catchme.eval.studies.maze_plan.vicon_room`,
    the shipped maze's, in the Vicon frame), else the 7 x 7 m Vicon area
    centred on the origin (thesis 5.7)."""
    if group == "maze":
        from catchme.eval.studies import maze_plan

        return maze_plan.vicon_room(maze_plan.fit(root))
    return {"rectangle": [-ROOM_HALF, -ROOM_HALF, ROOM_HALF, ROOM_HALF], "ceiling": 3.0}


# --- focus -----------------------------------------------------------------------------

def focus_scenario(flight, folder: Path, room: dict | None = None) -> Path:
    """Write the focus replay of ``flight`` (:func:`catchme.eval.studies.readings_evidence.focus_replay_run`)
    into ``folder``; a flight it cannot use is a :class:`ReplayInputError` naming it."""
    try:
        return ev.focus_replay_run(flight, folder, room=room)
    except ev.EvidenceError as e:
        raise ReplayInputError(f"{flight.name}: {e}" if flight.name not in str(e) else str(e)) from None


def focus_recorded(flight) -> dict:
    """Focus statistics of the recorded flight (``entered_focus`` taken as yes, module docstring)."""
    try:
        st = ev.focus_stats(ev.from_flight(flight))
    except ev.EvidenceError as e:
        raise ReplayInputError(f"{flight.name}: {e}" if flight.name not in str(e) else str(e)) from None
    return {**st, "entered_focus": True, "first_focus_s": None}


def focus_simulated(traj, flight=None) -> dict:
    """Focus statistics of a simulated focus replay, whether and when it entered FOCUS.

    With ``flight`` (the recorded log), the statistics count only the times its
    helmet was tracked, as on the recorded side: not the lead before the track
    starts nor its tracking gaps (where the replayed person walks the straight
    line between the samples either side)."""
    try:
        people = traj.people[:, 0, :].copy()
        if flight is not None:
            t0 = float(flight.helmet.t[0]) - ev.FOCUS_LEAD
            people[~np.isfinite(flight.helmet.at(traj.t + t0)[:, 0])] = np.nan
        st = ev.focus_stats(ev.make_track(traj.t, traj.pose[:, :2], traj.pose[:, 3], traj.t, people, max_gap=1.0))
    except ev.EvidenceError as e:
        st = {"error": str(e), "front_share": None, "rate_corr": None}
    first = next((float(t) for t, kind, s in traj.events
                  if kind == "policy_state" and str(s).lower().endswith("focus")), None)
    return {**st, "entered_focus": first is not None, "first_focus_s": first, "sim_outcome": traj.outcome}


def summarise_focus(rows) -> dict:
    """Median front share, rate correlation, FOCUS entered: recorded and simulated."""
    def med(side, k):
        xs = [r[side][k] for r in rows if r[side].get(k) is not None]
        return float(np.median(xs)) if xs else None
    return {"runs": len(rows),
            **{f"{k}_{side}": med(side, k) for side in ("recorded", "simulated")
               for k in ("front_share", "rate_corr")},
            "entered_focus_recorded": sum(bool(r["recorded"]["entered_focus"]) for r in rows),
            "entered_focus_simulated": sum(bool(r["simulated"]["entered_focus"]) for r in rows)}


# --- windows ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Window:
    """One window of a chase or maze log, on the simulation clock (0 = the window start)."""

    name: str  # "<flight>@<start>"
    flight: str
    group: str
    t0: float  # log time of the window start (s)
    length: float  # s
    start: tuple  # (x, y), m
    height: float  # m
    yaw_deg: float  # front sensor heading
    velocity: tuple  # (vx, vy), m/s
    drone: np.ndarray  # (t, x, y, heading) rows of the recorded drone
    helmet: np.ndarray  # (t, x, y) rows of the recorded helmet
    lead: float = 0.0  # s before the start the drone is led along its recorded path (lead_path)
    lead_path: np.ndarray | None = None  # (t, x, y, heading) rows from -lead to 0


def _overlap(gaps, lo, hi):
    return [(float(a), float(b)) for a, b in np.asarray(gaps).reshape(-1, 2) if a < hi and b > lo]


def window_problem(flight, t0: float, length: float) -> str | None:
    """Why ``[t0 - PRE, t0 + length]`` (log time) is no window, or None if it is one:
    a body untracked or in a tracking gap there, or the drone not airborne."""
    lo, hi = t0 - PRE, t0 + length
    for what, b in (("drone", flight.drone), ("helmet", flight.helmet)):
        if b is None or b.t.size < 2:
            return f"no {what} track"
        if lo < b.t[0] or hi > b.t[-1]:
            return f"outside the {what} track ({b.t[0]:.1f}-{b.t[-1]:.1f} s)"
        g = _overlap(b.gaps, lo, hi)
        if g:
            return f"crosses a {what} tracking gap ({g[0][0]:.1f}-{g[0][1]:.1f} s)"
    d = flight.drone
    w = (d.t >= lo) & (d.t <= hi)
    if np.any(d.pos[w, 2] <= AIRBORNE):
        return f"the drone is below {AIRBORNE} m (not flying)"
    return None


def check_window(flight, t0: float, length: float) -> None:
    """Raise :class:`ReplayInputError` naming the flight and the window if it is none."""
    why = window_problem(flight, t0, length)
    if why:
        raise ReplayInputError(f"{flight.name}: window {t0:.1f}-{t0 + length:.1f} s {why}")


def find_windows(flight, length: float = WINDOW, count: int = WINDOWS, lead: float = 0.0) -> list[float]:
    """Up to ``count`` window starts (log time, s), evenly spread over the log's
    valid windows on a grid of ``length`` s (non-overlapping) from the first time
    both bodies are tracked; each valid over its ``lead`` s lead-in too.

    Raises
    ------
    ReplayInputError
        The flight has no valid window (too short, or never tracked that long).
    """
    d, h = flight.drone, flight.helmet
    if h is None or h.t.size < 2:
        raise ReplayInputError(f"{flight.name}: no helmet track to replay")
    lo, hi = max(d.t[0], h.t[0]) + PRE + lead, min(d.t[-1], h.t[-1])
    starts = []
    t = lo
    while t + length <= hi + 1e-9:
        if window_problem(flight, t - lead, length + lead) is None:
            starts.append(float(t))
            t += length
        else:
            t += 0.25  # slide past the gap
    if not starts:
        with_lead = f" (after a {lead:g} s lead-in)" if lead > 0 else ""
        raise ReplayInputError(f"{flight.name}: too short to replay: no {length:g} s window{with_lead} with the drone "
                               f"airborne and both bodies tracked without a gap (tracked together "
                               f"{max(hi - lo, 0.0):.1f} s)")
    if len(starts) > count:
        starts = [starts[int(i)] for i in np.round(np.linspace(0, len(starts) - 1, count))]
    return starts


def prepare_window(flight, t0: float, length: float, offset_deg: float, group: str,
                   lead: float = 0.0) -> Window:
    """Cut the window at ``t0`` (log time) of ``flight`` (checked, :func:`check_window`,
    over the ``lead`` s before it too: there the simulated drone is led along the
    recorded path while the policy flies on the frames, :func:`catchme.eval.sim.replay.led_state`)."""
    if lead > 0:
        why = window_problem(flight, t0 - lead, length + lead)
        if why:
            raise ReplayInputError(f"{flight.name}: window {t0:.1f}-{t0 + length:.1f} s with its {lead:g} s "
                                   f"lead-in {why}")
    check_window(flight, t0, length)
    d, h = flight.drone, flight.helmet
    pos = d.at([t0 - PRE, t0, t0 + PRE])
    vel = (pos[2, :2] - pos[0, :2]) / (2 * PRE)
    yaw = np.unwrap(d.yaw()) + math.radians(offset_deg)
    w = (d.t >= t0) & (d.t <= t0 + length)
    wh = (h.t >= t0 - lead - PRE) & (h.t <= t0 + length + 0.5)
    lead_path = None
    if lead > 0:
        wl = (d.t > t0 - lead) & (d.t < t0)
        tl = np.concatenate([[-lead], d.t[wl] - t0, [0.0]])
        lead_path = np.column_stack([tl, np.interp(tl + t0, d.t, d.pos[:, 0]), np.interp(tl + t0, d.t, d.pos[:, 1]),
                                     np.interp(tl + t0, d.t, yaw)])
    drone = np.column_stack([np.concatenate([[0.0], d.t[w] - t0]),
                             np.vstack([pos[1, :2], d.pos[w, :2]]),
                             np.concatenate([[np.interp(t0, d.t, yaw)], yaw[w]])])
    keep = np.concatenate([[True], np.diff(drone[:, 0]) > 0])
    helmet = np.column_stack([h.t[wh] - t0, h.pos[wh, :2]])
    return Window(f"{flight.name}@{t0:.1f}", flight.name, group, float(t0), float(length),
                  (float(pos[1, 0]), float(pos[1, 1])), float(pos[1, 2]),
                  math.degrees(math.atan2(math.sin(np.interp(t0, d.t, yaw)), math.cos(np.interp(t0, d.t, yaw)))),
                  (float(vel[0]), float(vel[1])), drone[keep], helmet, float(lead), lead_path)


def window_scenario_text(win: Window, room: dict, track_name: str, lead_name: str = "") -> str:
    """The TOML scenario of one window (the track files beside it; the simulated
    clock starts ``win.lead`` s before the window)."""
    from catchme.eval.sim.people import PERSON_RADIUS
    from catchme.eval.sim.replay import room_toml
    x, y = win.start
    lead = ""
    if win.lead > 0:
        x, y = win.lead_path[0, 1:3]
        lead = f'lead_track = "{lead_name}"  # led along the recorded path for {win.lead:g} s\n'
    return (f'# {win.flight} ({win.group}) from {win.t0:.2f} s of the log, the drone started as recorded; '
            f'written by catchme flights replay\n'
            f'name = "replay-{win.flight}-{win.t0:.1f}"\n'
            f'description = "{win.group} log {win.flight}, {win.length:g} s from {win.t0:.2f} s, '
            f'recorded helmet track"\n'
            f'variant = "{WINDOW_VARIANT[win.group]}"\nduration = {win.length + win.lead:.3f}\n\n'
            f'{room_toml(room)}\n'
            f'[drone]\nstart = [{x:.4f}, {y:.4f}]\nyaw_deg = {win.yaw_deg:.2f}\nheight = {win.height:.3f}\n'
            f'velocity = [{win.velocity[0]:.4f}, {win.velocity[1]:.4f}]\n{lead}\n'
            f'[[people]]\nbehaviour = "replay"\ntrack = "{track_name}"\nradius = {PERSON_RADIUS}\n'
            f't_offset = {win.lead:.3f}\n')


def write_window(win: Window, room: dict, folder: Path) -> Path:
    """Write ``folder/FLIGHT-T.toml`` and its helmet track; returns the scenario path."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{win.flight}-{win.t0:.1f}"
    (folder / f"{stem}-helmet.csv").write_text(
        "t,x,y\n" + "".join(f"{t:.4f},{x:.4f},{y:.4f}\n" for t, x, y in win.helmet))
    lead_name = ""
    if win.lead > 0:
        lead_name = f"{stem}-lead.csv"
        (folder / lead_name).write_text("t,x,y,yaw_deg\n" + "".join(
            f"{t + win.lead:.4f},{x:.4f},{y:.4f},{math.degrees(h):.3f}\n" for t, x, y, h in win.lead_path))
    path = folder / f"{stem}.toml"
    path.write_text(window_scenario_text(win, room, f"{stem}-helmet.csv", lead_name))
    return path


def window_metrics(win: Window, traj=None) -> dict:
    """Metrics of the recorded drone (``traj`` None) or of a simulated one over the window.

    Returns
    -------
    dict
        ``end_separation`` (m, horizontal, centre to centre), ``away_within_1m_p50``
        and ``near_1m_s``, ``speed_p50`` (:func:`catchme.eval.studies.readings_evidence.chase_stats`);
        simulated also ``error_at`` (horizon -> distance from the recorded drone, m;
        the key ``end`` at the window end) and ``sim_outcome``; recorded
        ``displacement_at`` (the same horizons: how far the recorded drone moved).
    """
    if traj is None:
        t, xy, hd = win.drone[:, 0], win.drone[:, 1:3], win.drone[:, 3]
    else:
        k = traj.t > win.lead + 1e-9  # the window proper (the lead-in is the recording)
        t = np.concatenate([[0.0], traj.t[k] - win.lead])
        xy = np.vstack([win.start, traj.pose[k, :2]])
        hd = np.concatenate([[math.radians(win.yaw_deg)], np.unwrap(traj.pose[k, 3])])
    tr = ev.make_track(t, xy, hd, win.helmet[:, 0], win.helmet[:, 1:3], grid=GRID, max_gap=1.0)
    cs = ev.chase_stats(tr)
    end = min(win.length, t[-1])
    d_end = np.array([np.interp(end, t, xy[:, 0]), np.interp(end, t, xy[:, 1])])
    h_end = np.array([np.interp(end, win.helmet[:, 0], win.helmet[:, 1]),
                      np.interp(end, win.helmet[:, 0], win.helmet[:, 2])])
    out = {"end_separation": float(np.hypot(*(d_end - h_end))), "away_within_1m_p50": cs["away_within_1m_p50"],
           "near_1m_s": cs["near_1m_s"], "speed_p50": cs["speed"]["p50"]}
    rt, rxy = win.drone[:, 0], win.drone[:, 1:3]
    marks = {**{f"{h:g}": h for h in HORIZONS if h < win.length}, "end": win.length}

    def at(tt, p, s):
        return np.array([np.interp(s, tt, p[:, 0]), np.interp(s, tt, p[:, 1])])

    if traj is None:
        out["displacement_at"] = {k: float(np.hypot(*(at(rt, rxy, s) - rxy[0]))) for k, s in marks.items()}
    else:
        out["error_at"] = {k: float(np.hypot(*(at(t, xy, s) - at(rt, rxy, s)))) for k, s in marks.items()}
        out["sim_outcome"] = traj.outcome
        states = [(float(tt), str(x)) for tt, kind, x in traj.events if kind == "policy_state"]
        before = [x for tt, x in states if tt <= win.lead + 1e-9]
        out["state_at_start"] = before[-1] if before else None  # the policy's state when the window starts
        out["entered_focus"] = any(x.lower().endswith("focus") for _, x in states)
    return out


def summarise_windows(rows) -> dict:
    """Per group: medians over the windows (recorded and simulated) and the simulated outcomes."""
    def med(xs):
        xs = [x for x in xs if x is not None and np.isfinite(x)]
        return float(np.median(xs)) if xs else None
    keys = list(rows[0]["simulated"]["error_at"]) if rows else []
    s = {"windows": len(rows), "flights": sorted({r["flight"] for r in rows})}
    for k in keys:
        s[f"error_at_{k}"] = med([r["simulated"]["error_at"][k] for r in rows])
        s[f"displacement_at_{k}"] = med([r["recorded"]["displacement_at"][k] for r in rows])
    for side in ("recorded", "simulated"):
        s[f"end_separation_{side}"] = med([r[side]["end_separation"] for r in rows])
        s[f"away_within_1m_{side}"] = med([r[side]["away_within_1m_p50"] for r in rows])
        s[f"away_windows_{side}"] = sum(r[side]["away_within_1m_p50"] is not None for r in rows)
        s[f"speed_p50_{side}"] = med([r[side]["speed_p50"] for r in rows])
    s["end_separation_error"] = med([abs(r["simulated"]["end_separation"] - r["recorded"]["end_separation"])
                                     for r in rows])
    s["focus_at_start"] = sum(str(r["simulated"].get("state_at_start")).lower().endswith("focus") for r in rows)
    s["entered_focus"] = sum(bool(r["simulated"].get("entered_focus")) for r in rows)
    s["sim_outcomes"] = {o: sum(r["simulated"]["sim_outcome"] == o for r in rows)
                         for o in sorted({r["simulated"]["sim_outcome"] for r in rows})}
    return s
