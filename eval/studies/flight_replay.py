"""The thesis's avoidance runs flown again in the simulator with the recorded person.

For each recorded avoid-stop / avoid-through run (:mod:`catchme.eval.data.flights`) this
module writes a scenario in the Vicon frame with the helmet's track as a
``replay`` person (:mod:`catchme.eval.sim.replay`), flies it closed loop, and compares
the simulated drone with the recorded one by the same metrics
(:func:`metrics`, both drones resampled on one clock):

- reaction distance: the horizontal helmet-to-drone distance when the drone
  is first 0.1 m (:data:`MOVED`) from its hover point, the drone's mean
  position over the :data:`HOVER_WINDOW` s before the helmet is first within
  :data:`NEAR` m (the rule of :func:`catchme.eval.data.flights.reaction`);
- escape angle: the direction of the drone's displacement from that hover
  point :data:`ESCAPE_AFTER` s after the reaction, relative to the person's
  walking direction over the :data:`APPROACH_SPAN` s before the reaction
  (0 = straight away along it, positive = to its left);
- peak speed: the drone's largest horizontal speed (central difference over
  0.2 s) from the reaction to the end of the window;
- minimum separation: the smallest horizontal helmet-to-drone distance minus
  the body radius 0.21 m over the window;
- outcome, crash rule: recorded, the flight atlas's (:func:`catchme.eval.studies.atlas.outcome`:
  the drone tilts beyond 30 degrees or drops below 0.5 m within 5 s of its
  reaction; with its cause, contact, wall or loss of control); simulated, any
  outcome other than ``survived`` (contact, wall, motors stopped).

The window runs from :data:`LEAD` s before the helmet's track starts to
:data:`TAIL` s after the recorded reaction. The room is measured from the
logs (:func:`room`), the hover point and height are the drone's mean pose
over the second before the window, the start yaw is the Vicon yaw plus the
front sensor's offset (:func:`catchme.eval.data.flights.estimate_yaw_offset`), and the
deck is tilted as the drone hovered over that second (:func:`hover_attitude`,
the sensor's ``trim_front_deg`` and ``trim_left_deg``; Vicon's level taken
as level).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchme.eval.sim.people import PERSON_RADIUS  # the person's body radius

GROUPS = ("avoid-stop", "avoid-through")
MOVED = 0.1  # m, the reaction criterion
ESCAPE_AFTER = 1.5  # s
APPROACH_SPAN = 0.5  # s
LEAD = 1.0  # s of hover before the helmet track starts
TAIL = 4.0  # s after the recorded reaction
NEAR = 2.0  # m: the approach begins (catchme.eval.data.flights.NEAR)
HOVER_WINDOW = 1.0  # s of hover before that: the reference point (catchme.eval.data.flights.HOVER_WINDOW)
GRID = 0.01  # s, the clock both drones are compared on
ROOM_HALF = 3.5  # m: the 7 x 7 m Vicon area (thesis 5.7), centred on the origin


@dataclass(frozen=True)
class RecordedRun:
    """One recorded run prepared for the simulator (times on the simulation clock)."""

    name: str
    group: str
    t0: float  # log time of simulation time 0 (s)
    duration: float  # s
    hover: tuple  # (x, y, z), m
    yaw_deg: float  # front sensor heading at the start
    helmet: np.ndarray  # (t, x, y) rows, simulation clock
    drone: np.ndarray  # (t, x, y, z) rows, simulation clock
    outcome: dict  # catchme.eval.studies.atlas.outcome: crashed, cause, onset
    tilt: tuple = (0.0, 0.0)  # hover tilt (deg) toward the front and the left sensor, :func:`hover_attitude`


def hover_attitude(flight, t0, offset_rad, span=1.0):
    """The recorded drone's hover tilt (deg) over the ``span`` s before ``t0`` (log time).

    Medians of its thrust axis's lean toward the front sensor (Vicon yaw +
    ``offset_rad``) and toward the left sensor; positive = that sensor looks
    down. Vicon's level is taken as level (the body's zero orientation is the
    operator's definition, unknown to within a degree or so).
    """
    d = flight.drone
    w = (d.t >= t0 - span) & (d.t <= t0)
    if not w.any():
        return (0.0, 0.0)
    qw, x, y, z = d.quat[w].T
    bx, by = 2 * (x * z + qw * y), 2 * (y * z - qw * x)  # body z axis in the world, horizontal part
    yaw = d.yaw()[w] + offset_rad
    fwd = bx * np.cos(yaw) + by * np.sin(yaw)
    left = -bx * np.sin(yaw) + by * np.cos(yaw)
    return (float(np.degrees(np.median(fwd))), float(np.degrees(np.median(left))))


def prepare(flight, yaw_offset: float) -> RecordedRun:
    """Cut a :class:`catchme.eval.data.flights.Flight` to its window (module docstring)."""
    from catchme.eval.studies.atlas import outcome
    h, d = flight.helmet, flight.drone
    if h is None or h.t.size < 2:
        raise ValueError(f"{flight.name}: no helmet track")
    t0 = float(h.t[0]) - LEAD
    before = (d.t >= t0 - 1.0) & (d.t <= t0)
    if not before.any():
        raise ValueError(f"{flight.name}: no drone samples in the second before the window")
    hover = d.pos[before].mean(0)
    yaw = float(np.angle(np.exp(1j * d.yaw()[before]).mean())) + yaw_offset
    drone = np.column_stack([d.t - t0, d.pos])
    helmet = np.column_stack([h.t - t0, h.pos[:, :2]])
    m = metrics(drone[:, 0], drone[:, 1:3], helmet)
    if m["reaction_time"] is None:
        raise ValueError(f"{flight.name}: the recorded drone never moved {MOVED} m")
    end = m["reaction_time"] + TAIL
    return RecordedRun(flight.name, flight.group, t0, end, tuple(map(float, hover)),
                       math.degrees(yaw), helmet[helmet[:, 0] <= end + 0.5],
                       drone[(drone[:, 0] >= 0) & (drone[:, 0] <= end)], outcome(flight),
                       hover_attitude(flight, t0, yaw_offset))


def room(runs) -> list:
    """The room's rectangle [xmin, ymin, xmax, ymax] in the Vicon frame.

    The 7 x 7 m area centred on the origin, except the wall the avoid-through
    person walks to (+y): at the farthest helmet position of those runs plus
    the body radius (the person stops with the body at the wall).
    """
    through = [r.helmet[:, 2].max() for r in runs if r.group == "avoid-through"]
    ymax = max(through) + PERSON_RADIUS if through else ROOM_HALF
    return [-ROOM_HALF, -ROOM_HALF, ROOM_HALF, round(float(ymax), 2)]


def scenario_text(run: RecordedRun, rect, track_name: str) -> str:
    """The TOML scenario of one run (the track file beside it); ``rect`` is the
    room's rectangle, or a whole ``[room]`` table (:func:`catchme.eval.sim.scenario.read_room`)."""
    from catchme.eval.sim.replay import room_toml
    room = rect if isinstance(rect, dict) else {"rectangle": list(map(float, rect)), "ceiling": 3.0}
    x, y, z = run.hover
    return (f'# {run.name} ({run.group}) as recorded, Vicon frame; written by catchme flights replay\n'
            f'name = "replay-{run.name}"\n'
            f'description = "{run.group} run {run.name}, recorded helmet track"\n'
            f'variant = "avoid"\nduration = {run.duration:.3f}\n\n'
            f'{room_toml(room)}\n'
            f'[drone]\nstart = [{x:.4f}, {y:.4f}]\nyaw_deg = {run.yaw_deg:.2f}\nheight = {z:.3f}\n\n'
            f'[sensor]  # the deck tilted as the drone hovered (Vicon)\n'
            f'trim_front_deg = {run.tilt[0]:.3f}\ntrim_left_deg = {run.tilt[1]:.3f}\n\n'
            f'[[people]]\nbehaviour = "replay"\ntrack = "{track_name}"\nradius = {PERSON_RADIUS}\n')


def track_text(run: RecordedRun) -> str:
    """The helmet track as a ``t,x,y`` CSV."""
    return "t,x,y\n" + "".join(f"{t:.4f},{x:.4f},{y:.4f}\n" for t, x, y in run.helmet)


def metrics(t, drone_xy, helmet, end=None) -> dict:
    """Reaction distance, escape angle, peak speed, minimum separation (module docstring).

    Parameters
    ----------
    t : array (N,)
        Drone sample times (s), increasing.
    drone_xy : array (N, 2)
        Drone positions (m).
    helmet : array (M, 3)
        Helmet (t, x, y) rows; interpolated onto the drone's clock, held at the ends.
    end : float, optional
        End of the window (s); default the last sample.

    Returns
    -------
    dict
        ``reaction_time``, ``reaction_distance``, ``escape_angle_deg``,
        ``peak_speed``, ``min_separation``, ``hover_drift`` (how far the
        hover point moved from the window's start before the person came
        within :data:`NEAR`: the reference point's distance from the first
        sample, m) (None where undefined).
    """
    t = np.asarray(t, float)
    end = t[-1] if end is None else min(end, t[-1])
    g = np.arange(max(t[0], 0.0), end + 1e-9, GRID)
    dx, dy = np.interp(g, t, drone_xy[:, 0]), np.interp(g, t, drone_xy[:, 1])
    hx, hy = np.interp(g, helmet[:, 0], helmet[:, 1]), np.interp(g, helmet[:, 0], helmet[:, 2])
    out = {"reaction_time": None, "reaction_distance": None, "escape_angle_deg": None, "hover_drift": None,
           "peak_speed": None, "min_separation": float(np.min(np.hypot(dx - hx, dy - hy)) - PERSON_RADIUS)}
    # The reference is where the drone hovers just before the person comes
    # within NEAR (as catchme.eval.data.flights.reaction): the hover drifts by decimetres
    # over the seconds before, which would read as an early reaction.
    dist = np.hypot(dx - hx, dy - hy)
    near = np.flatnonzero((g >= helmet[0, 0]) & (dist < NEAR))
    if not near.size:
        return out
    tn = g[near[0]]
    w = (g >= tn - HOVER_WINDOW) & (g <= tn)
    ref = (float(dx[w].mean()), float(dy[w].mean()))
    out["hover_drift"] = float(math.hypot(ref[0] - dx[0], ref[1] - dy[0]))
    moved = (g > tn) & (np.hypot(dx - ref[0], dy - ref[1]) > MOVED)
    if not moved.any():
        return out
    k = int(np.argmax(moved))
    tr = g[k]
    out["reaction_time"] = float(tr)
    out["reaction_distance"] = float(math.hypot(dx[k] - hx[k], dy[k] - hy[k]))
    j = max(int(np.searchsorted(g, tr - APPROACH_SPAN)), 0)
    walk = math.atan2(hy[k] - hy[j], hx[k] - hx[j])
    ke = int(np.searchsorted(g, tr + ESCAPE_AFTER))
    if ke < g.size:
        esc = math.atan2(dy[ke] - ref[1], dx[ke] - ref[0])
        out["escape_angle_deg"] = float(math.degrees((esc - walk + math.pi) % (2 * math.pi) - math.pi))
    n = int(round(0.1 / GRID))  # central difference over 0.2 s
    if g.size > 2 * n:
        sp = np.hypot(dx[2 * n:] - dx[:-2 * n], dy[2 * n:] - dy[:-2 * n]) / (g[2 * n:] - g[:-2 * n])
        after = g[n:-n] >= tr
        out["peak_speed"] = float(sp[after].max()) if after.any() else None
    return out


def recorded_metrics(run: RecordedRun) -> dict:
    """:func:`metrics` of the recorded drone, with the atlas's outcome and crash cause."""
    d = run.drone
    m = metrics(d[:, 0], d[:, 1:3], run.helmet, run.duration)
    m["crashed"] = bool(run.outcome["crashed"])
    m["cause"] = run.outcome["cause"]
    return m


def simulated_metrics(traj, run: RecordedRun) -> dict:
    """:func:`metrics` of a simulated :class:`catchme.eval.sim.Trajectory` of ``run``'s scenario."""
    t = np.concatenate([[0.0], traj.t])
    xy = np.vstack([run.hover[:2], traj.pose[:, :2]])
    m = metrics(t, xy, run.helmet, end=run.duration)
    m["crashed"] = traj.outcome != "survived"
    m["sim_outcome"] = traj.outcome
    return m


def compare(rec: dict, sim: dict) -> dict:
    """Per-run errors: reaction distance (m), escape angle (deg, wrapped), outcome agreement."""
    rd = (None if rec["reaction_distance"] is None or sim["reaction_distance"] is None
          else abs(sim["reaction_distance"] - rec["reaction_distance"]))
    ea = (None if rec["escape_angle_deg"] is None or sim["escape_angle_deg"] is None
          else abs((sim["escape_angle_deg"] - rec["escape_angle_deg"] + 180) % 360 - 180))
    return {"reaction_error": rd, "escape_error_deg": ea, "outcome_agrees": rec["crashed"] == sim["crashed"]}


#: The issue's targets (as-flown heuristic).
TARGETS = {"median_reaction_error": 0.15, "escape_within_30_share": 0.70, "outcome_agreement": 0.80}


def summarise(rows) -> dict:
    """Median reaction error, share of escapes within 30 degrees, outcome agreement,
    and whether each meets :data:`TARGETS`.

    ``rows`` are dicts with ``recorded`` (:func:`recorded_metrics`) and the
    keys of :func:`compare`. A run without a simulated reaction counts as an
    infinite reaction error.
    """
    rd = [math.inf if r["reaction_error"] is None else r["reaction_error"] for r in rows]
    # Escapes: over the runs whose recorded drone has an angle (a recorded crash
    # within 1.5 s has none); a simulated crash before it is a miss.
    within = [r["escape_error_deg"] is not None and r["escape_error_deg"] <= 30
              for r in rows if r["recorded"]["escape_angle_deg"] is not None]
    agree = [r["outcome_agrees"] for r in rows]
    drift = {side: [r[side]["hover_drift"] for r in rows if r.get(side, {}).get("hover_drift") is not None]
             for side in ("recorded", "simulated")}
    s = {"runs": len(rows), "median_reaction_error": float(np.median(rd)) if rd else None,
         # the hover before the person comes: how far it moved, recorded and simulated (m)
         "hover_drift_recorded": float(np.median(drift["recorded"])) if drift["recorded"] else None,
         "hover_drift_simulated": float(np.median(drift["simulated"])) if drift["simulated"] else None,
         "escape_runs": len(within),
         "escape_within_30_share": float(np.mean(within)) if within else None,
         "outcome_agreement": float(np.mean(agree)) if rows else None}
    s["meets"] = {"median_reaction_error": s["median_reaction_error"] is not None
                  and s["median_reaction_error"] <= TARGETS["median_reaction_error"],
                  "escape_within_30_share": s["escape_within_30_share"] is not None
                  and s["escape_within_30_share"] >= TARGETS["escape_within_30_share"],
                  "outcome_agreement": s["outcome_agreement"] is not None
                  and s["outcome_agreement"] >= TARGETS["outcome_agreement"]}
    return s


def write_run(run: RecordedRun, rect, folder: Path) -> Path:
    """Write ``folder/NAME.toml`` and ``folder/NAME-helmet.csv``; returns the scenario path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{run.name}-helmet.csv").write_text(track_text(run))
    path = folder / f"{run.name}.toml"
    path.write_text(scenario_text(run, rect, f"{run.name}-helmet.csv"))
    return path
