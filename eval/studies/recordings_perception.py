"""The heuristic's perception on the real recordings, for any settings preset:
false moving-object detections, detections of a person, and labels that look
wrong by small stated criteria (docs/recordings.md section 4).

The front sensor gets the recording, the other three nothing (NaN); yaw is
the onboard yaw at the frame times. Everything goes through the policy's own
stages (``catchme.policy.perception.Perceiver`` for detections,
``catchme.policy.clustering.cluster_features_all`` for labels, as the Perceiver
calls it), so a preset's rules are the ones measured. Deterministic.

Criteria (the drone's height ``h`` is Vicon z where the run has a Drone
track, else the onboard z, which agree to 3-5 cm; tilt is ignored, a few
degrees in hover):

- *floor zone*: zone (r, c) reading ``d`` sees the floor when the lowest ray
  of its cone ends within ``FLOOR_TOL`` of the floor or below it:
  ``h + d tan(ROW_ANGLES[r] - ZONE_ANGLE / 2) <= FLOOR_TOL``.
- *floor as object*: an airborne frame whose cluster is labelled OBJECT
  though at least half of its zones are floor zones; *floor as moving*: an
  airborne detection whose cluster at that frame is such a floor cluster.
- *obstacle as ceiling*: a cluster labelled CEILING whose every zone sees,
  even along the top ray of its cone, nothing above ``CEILING_MIN`` (no room
  of these recordings has a ceiling that low).
- *board merged with the floor* (runs with a Vicon ``Surface``): frames with
  the panel ahead (relative yaw within 10 deg) and in view (at least
  ``PANEL_MIN_ZONES`` non-floor zones within ``0.1 D + 0.05`` m of the
  panel's Vicon distance ``D``) whose cluster holds a panel zone and at least
  ``MERGE_FLOOR_ZONES`` floor zones reading nearer than ``D - (0.1 D + 0.05)``
  (so they cannot be the panel itself).
- *close person as wall*: person runs, frames with the person in view
  (``catchme.eval.studies.recordings_check.person_frames``) and the closest reading under
  ``CLOSE_PERSON`` m, labelled WALL or ANGLED_WALL.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from catchme.eval.studies.recordings_common import (SENSOR_OFFSET, load_run, near_in_time, person_frames,
                                                    poisson_interval, pose_at, quat_yaw)
from catchme.policy.frames import N_SENSORS, ROW_ANGLES, ZONE_ANGLE, sanitize

FLOOR_TOL = 0.08  # m; the bottom row reads the floor 0.00 m off at 0.34 m (section 1)
CEILING_MIN = 2.0  # m; below any ceiling of the recorded rooms
PANEL_MIN_ZONES = 4
MERGE_FLOOR_ZONES = 2
CLOSE_PERSON = 1.0  # m
PANEL_MAX_REL_YAW = math.radians(10.0)
PRESETS = ("as_written", "as_flown")
CHECKS = ("floor_object", "floor_moving", "ceiling_low", "board_merged", "person_wall")


def preset(name: str):
    """``HeuristicSettings.<name>()`` for a preset name of :data:`PRESETS`."""
    from catchme.policy import HeuristicSettings

    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    return getattr(HeuristicSettings, name)()


def airborne(rec, h=0.15) -> np.ndarray:
    """Frames flown above ``h`` m (Vicon height where present, else onboard z)."""
    return height(rec) > h


def height(rec) -> np.ndarray:
    """The drone's height (m) at the frame times: Vicon z, else onboard z."""
    if rec.vicon is not None and "Drone" in rec.vicon:
        d = rec.vicon["Drone"]
        return np.interp(rec.t, d.t, d.pos[:, 2])
    return np.interp(rec.t, rec.state.t, rec.state.z)


def _frame_set(frame) -> np.ndarray:
    fs = np.full((N_SENSORS, 8, 8), np.nan)
    fs[0] = frame
    return fs


def detections(rec, settings) -> np.ndarray:
    """Frame indices where the front sensor's moving object is detected.

    ``catchme.policy.perception.Perceiver(settings)`` fed frame by frame; after a
    detection it is reset (back to SEARCH, queues emptied), so every frame
    is a chance to detect and the count measures the detector alone.
    """
    from catchme.policy.perception import Perceiver

    p = Perceiver(settings)
    yaw = rec.yaw_at(rec.t)
    hits = []
    for k in range(len(rec.t)):
        p.update(_frame_set(rec.frames[k]), float(yaw[k]), float(rec.t[k]))
        if p.just_detected:
            if p.moving_sensor == 0:
                hits.append(k)
            p.reset()
    return np.array(hits, dtype=int)


def front_features(rec, settings) -> list:
    """The front sensor's cluster features of every frame (None: nothing valid)."""
    from catchme.policy.clustering import cluster_features_all

    out = []
    for k in range(len(rec.t)):
        f = sanitize(_frame_set(rec.frames[k]), settings.inputs.max_range, settings.inputs.zero_is_valid)
        out.append(cluster_features_all(f, settings)[0])
    return out


def floor_zones(frames: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The *floor zone* test (module docstring), shape (N, 8, 8) of bool."""
    low = np.tan(ROW_ANGLES - ZONE_ANGLE / 2)[None, :, None]
    with np.errstate(invalid="ignore"):
        return np.isfinite(frames) & (h[:, None, None] + frames * low <= FLOOR_TOL)


def top_heights(frames: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Height (m) the top ray of each zone's cone reaches at its reading."""
    high = np.tan(ROW_ANGLES + ZONE_ANGLE / 2)[None, :, None]
    return h[:, None, None] + frames * high


def panel_zones(rec, floor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Zones reading the Vicon ``Surface`` panel and the frames with it ahead.

    Returns
    -------
    zones : numpy.ndarray of bool, shape (N, 8, 8)
        Non-floor zones within ``0.1 D + 0.05`` m of the panel's distance D
        along the heading, in frames with the panel ahead.
    in_view : numpy.ndarray of bool, shape (N,)
        Frames with the panel ahead and at least ``PANEL_MIN_ZONES`` such zones.
    near : numpy.ndarray of bool, shape (N, 8, 8)
        Zones reading nearer than ``D - (0.1 D + 0.05)``: they cannot be the panel.
    """

    n = len(rec.t)
    if rec.vicon is None or not {"Drone", "Surface"} <= set(rec.vicon):
        return np.zeros((n, 8, 8), bool), np.zeros(n, bool), np.zeros((n, 8, 8), bool)
    d = rec.vicon["Drone"]
    pos, _ = pose_at(d, rec.t)
    idx = np.clip(np.searchsorted(d.t, rec.t), 0, len(d.t) - 1)
    yaw = quat_yaw(d.quat[idx])  # the panel's normal is world x (docs/recordings.md 2)
    dist = (rec.vicon["Surface"].pos[:, 0].mean() - pos[:, 0] - SENSOR_OFFSET * np.cos(yaw)) / np.cos(yaw)
    ahead = (np.abs(np.angle(np.exp(1j * yaw))) < PANEL_MAX_REL_YAW) & (dist > 0.1)
    dd = dist[:, None, None]
    with np.errstate(invalid="ignore"):
        zones = (ahead[:, None, None] & ~floor & np.isfinite(rec.frames)
                 & (np.abs(rec.frames - dd) < 0.1 * dd + 0.05))
        near = ahead[:, None, None] & (rec.frames < dd - (0.1 * dd + 0.05))
    return zones, ahead & (zones.sum(axis=(1, 2)) >= PANEL_MIN_ZONES), near


@dataclass
class RunFigures:
    """Perception figures of one run under one preset.

    Attributes
    ----------
    minutes, air_frames : float, int
        Recorded span (min) and airborne frames.
    hits : numpy.ndarray
        Detection frame indices.
    person_in_view : int or None
        Detections within 1 s of a person-in-view frame (person runs).
    counts : dict of str to int
        Frames (detections for ``floor_moving``) failing each check of
        :data:`CHECKS`; ``bases`` the frames each was tried on.
    labels : dict of str to int
        Airborne frames per cluster label (``none``: nothing valid).
    """

    minutes: float
    air_frames: int
    hits: np.ndarray
    person_in_view: int | None = None
    counts: dict = field(default_factory=dict)
    bases: dict = field(default_factory=dict)
    labels: dict = field(default_factory=dict)

    @property
    def per_min(self) -> float:
        return len(self.hits) / self.minutes if self.minutes > 0 else math.nan


def run_figures(rec, settings, person: bool = False) -> RunFigures:
    """Every figure of one recording under ``settings`` (module docstring)."""
    from catchme.policy.clustering import Label


    h = height(rec)
    air = h > 0.15
    hits = detections(rec, settings)
    feats = front_features(rec, settings)
    floor = floor_zones(rec.frames, h)
    tops = top_heights(rec.frames, h)
    pzones, pview, pnear = panel_zones(rec, floor)
    n = len(rec.t)
    floor_cluster = np.zeros(n, bool)
    label = np.full(n, "none", dtype=object)
    ceiling_low = np.zeros(n, bool)
    merged = np.zeros(n, bool)
    for k, f in enumerate(feats):
        if f is None:
            continue
        label[k] = f.label.value
        m = f.mask
        floor_cluster[k] = floor[k][m].sum() * 2 >= m.sum()
        if f.label is Label.CEILING:
            top = tops[k][m]
            ceiling_low[k] = bool(np.all(np.isfinite(top)) and np.all(top < CEILING_MIN))
        merged[k] = (pview[k] and (pzones[k] & m).any()
                     and (floor[k] & pnear[k] & m).sum() >= MERGE_FLOOR_ZONES)
    is_obj = label == Label.OBJECT.value
    out = RunFigures(minutes=rec.duration / 60.0, air_frames=int(air.sum()), hits=hits)
    out.counts["floor_object"] = int((air & is_obj & floor_cluster).sum())
    out.bases["floor_object"] = int(air.sum())
    air_hits = hits[air[hits]] if len(hits) else hits
    out.counts["floor_moving"] = int(floor_cluster[air_hits].sum())
    out.bases["floor_moving"] = len(air_hits)
    out.counts["ceiling_low"] = int((air & ceiling_low).sum())
    out.bases["ceiling_low"] = int(air.sum())
    out.counts["board_merged"] = int((air & merged).sum())
    out.bases["board_merged"] = int((air & pview).sum())
    if person and rec.vicon is not None and "Drone" in rec.vicon:
        pf = person_frames(rec)
        closest = np.nanmin(np.where(np.isfinite(rec.frames), rec.frames, np.inf).reshape(n, -1), axis=1)
        close = pf & (closest < CLOSE_PERSON)
        wall = np.isin(label, (Label.WALL.value, Label.ANGLED_WALL.value))
        out.counts["person_wall"] = int((close & wall).sum())
        out.bases["person_wall"] = int(close.sum())
        out.person_in_view = int(near_in_time(rec.t[hits], rec.t[pf]).sum()) if len(hits) else 0
    for v in np.unique(label[air]):
        out.labels[str(v)] = int((label[air] == v).sum())
    return out


def figures(runs, presets=PRESETS) -> dict:
    """:func:`run_figures` of every run of ``runs`` (an
    ``catchme.eval.data.recording_runs.Runs``) under every preset.

    Returns
    -------
    dict
        ``{preset: {run: RunFigures}}``, runs in role order approach,
        rotate, object, person.
    """

    names = list(dict.fromkeys(runs.approach + runs.rotate + runs.object + runs.person))
    out = {}
    for p in presets:
        s = preset(p)
        out[p] = {n: run_figures(load_run(n, runs.root), s, person=n in runs.person) for n in names}
    return out


def _pool(rows: dict, names) -> tuple[int, float, float]:
    c = sum(len(rows[n].hits) for n in names)
    m = sum(rows[n].minutes for n in names)
    return c, m, (c / m if m > 0 else math.nan)


def tables(runs, figs: dict) -> list[str]:
    """Markdown lines: detections per run and pooled, then the label checks,
    each preset side by side (cells ``as_written / as_flown``)."""

    presets = list(figs)
    head = " / ".join(presets)
    lines = [f"Detections (front sensor, reset after each; cells: {head})", "",
             "| run | role | min | detections | per min |", "|---|---|---|---|---|"]

    def cell(fn):
        return " / ".join(fn(figs[p]) for p in presets)

    for role in ("rotate", "object", "person"):
        for n in runs.role(role):
            extra = ""
            if role == "person":
                extra = " (in view: " + cell(lambda r: str(r[n].person_in_view)) + ")"
            lines.append(f"| {n} | {role} | {figs[presets[0]][n].minutes:.2f} | "
                         f"{cell(lambda r: str(len(r[n].hits)))}{extra} | {cell(lambda r: f'{r[n].per_min:.2f}')} |")
    for role, what in (("rotate", "Rotate pooled (all false)"), ("object", "Object pooled (all false)"),
                       ("person", "person runs pooled")):
        names = runs.role(role)
        if not names:
            continue
        ci = cell(lambda r: "{:.1f}-{:.1f}".format(*poisson_interval(_pool(r, names)[0], _pool(r, names)[1])))
        lines.append(f"| **{what}** | | {_pool(figs[presets[0]], names)[1]:.2f} | "
                     f"**{cell(lambda r: str(_pool(r, names)[0]))}** | "
                     f"**{cell(lambda r: f'{_pool(r, names)[2]:.2f}')}** (95 %: {ci}) |")
    names = list(figs[presets[0]])
    lines += ["", f"Labels that look wrong (airborne frames; cells: {head}; "
              "n = frames the check applies to)", "",
              "| run | airborne | floor as object | floor as moving (of det.) | obstacle as ceiling "
              "| board merged with floor (of n) | close person as wall (of n) |",
              "|---|---|---|---|---|---|---|"]
    for n in names:
        def c(key, base=False):
            if key not in figs[presets[0]][n].counts:
                return "-"
            s = cell(lambda r: str(r[n].counts[key]))
            return s + (f" (n {cell(lambda r: str(r[n].bases[key]))})" if base else "")
        lines.append(f"| {n} | {figs[presets[0]][n].air_frames} | {c('floor_object')} | "
                     f"{c('floor_moving', True)} | {c('ceiling_low')} | {c('board_merged', True)} | "
                     f"{c('person_wall', True)} |")
    tot = {k: cell(lambda r: str(sum(x.counts.get(k, 0) for x in r.values()))) for k in CHECKS}
    lines.append(f"| **all** | {sum(x.air_frames for x in figs[presets[0]].values())} | "
                 + " | ".join(f"**{tot[k]}**" for k in CHECKS) + " |")
    return lines
