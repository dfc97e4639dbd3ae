"""The frozen simulator calibration: the people's parameters that the scenario
files do not fix. The focus walker's are fitted to the thesis's Vicon logs
(:mod:`catchme.eval.studies.people_fit`), and so are the chasers' (their statistics in
the open-space chases, never the outcome counts: docs/calibration.md).

``eval/sim/calibration.toml`` holds the values and their provenance;
:func:`apply` puts them into a scenario. Every harness scenario gets them by
default (``catchme.eval.harness.simhook.scenario_for``).
"""
from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import replace
from pathlib import Path

from catchme.eval.errors import UserError

PATH = Path(__file__).resolve().parent / "calibration.toml"

#: Calibrated parameter -> what it sets (documentation and the fit's bounds).
PARAMETERS = {
    "chaser_reaction": "PersonParams.reaction of chasing people (s)",
    "chaser_accel": "PersonParams.accel of chasing people (m/s^2)",
    "chaser_turn_rate_deg": "PersonParams.turn_rate of chasing people (deg/s)",
    "chaser_commit_distance": "distance within which a chaser commits to a straight lunge (m)",
    "chaser_standoff": "distance within which a chaser closes only in bursts (m); Chaser standoff",
    "circle_reversal_interval": "mean time between reversals of the focus walker (s)",
    "circle_speed": "focus walker's speed along the circle (m/s); replaces the cell's",
    "circle_lateral_accel": "focus walker's largest centripetal acceleration (m/s^2): "
                            "speed = min(speed, sqrt(a * radius))",
}


#: Calibrated parameter -> (lowest, highest) accepted value: physically sane,
#: wide enough for any fit (a file outside them is a mistake, not a finding).
#: A lowest value of 0 is exclusive for the parameters in :data:`POSITIVE`.
BOUNDS = {
    "chaser_reaction": (0.0, 5.0),
    "chaser_accel": (0.0, 50.0),
    "chaser_turn_rate_deg": (0.0, 3600.0),
    "chaser_commit_distance": (0.0, 20.0),
    "chaser_standoff": (0.0, 20.0),
    "circle_reversal_interval": (0.0, 3600.0),
    "circle_speed": (0.0, 10.0),
    "circle_lateral_accel": (0.0, 50.0),
}
POSITIVE = frozenset({"chaser_accel", "chaser_turn_rate_deg", "circle_reversal_interval", "circle_speed",
                      "circle_lateral_accel"})
_TABLES = ("values", "provenance")


class CalibrationError(UserError, ValueError):
    """A calibration file that is missing, not TOML, or has an unknown key or a bad
    value; the message names the file and the key. A :class:`~catchme.eval.errors.UserError`,
    so the CLI shows it as one line and exits 2."""


@functools.lru_cache(maxsize=8)
def _read(path: str, stamp: tuple) -> dict:
    """The checked file; ``stamp`` (mtime, size) makes an edited file be read again."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as e:
        raise CalibrationError(f"{path}: not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CalibrationError(f"{path}: cannot read it ({e.strerror or e})") from None
    return check(data, path)


def check(data: dict, source: str = "calibration") -> dict:
    """``data`` (a parsed calibration file) if every key and value is valid.

    Raises
    ------
    CalibrationError
        For an unknown table or parameter, a missing ``[values]`` table, or a
        value that is not a finite number within :data:`BOUNDS`.
    """
    for key in data:
        if key not in _TABLES:
            raise CalibrationError(f"{source}: unknown key {key!r}; a calibration file has only "
                                   "the tables [values] and [provenance]")
        if not isinstance(data[key], dict):
            raise CalibrationError(f"{source}: {key} must be a table ([{key}])")
    if "values" not in data:
        raise CalibrationError(f"{source}: no [values] table")
    for key, v in data["values"].items():
        if key not in PARAMETERS:
            raise CalibrationError(f"{source}: unknown calibration value values.{key} "
                                   f"(known: {', '.join(PARAMETERS)})")
        lo, hi = BOUNDS[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CalibrationError(f"{source}: values.{key} = {v!r} is not a finite number")
        if not (lo < v if key in POSITIVE else lo <= v) or v > hi:
            side = "(" if key in POSITIVE else "["
            raise CalibrationError(f"{source}: values.{key} = {v!r} is outside {side}{lo:g}, {hi:g}] "
                                   f"({PARAMETERS[key]})")
    return data


def load(path=PATH) -> dict:
    """The checked calibration file: ``{"values": {...}, "provenance": {...}}`` (copies).

    Raises
    ------
    CalibrationError
        See :func:`check`; also when the file is missing or is not TOML.
    """
    path = Path(path)
    try:
        st = path.stat()
    except OSError:
        raise CalibrationError(f"{path}: no such calibration file") from None
    data = _read(str(path), (st.st_mtime_ns, st.st_size))
    return {"values": dict(data["values"]), "provenance": dict(data.get("provenance", {}))}


def values(path=PATH) -> dict:
    """The calibrated values (a copy)."""
    return load(path)["values"]


def apply(sc, vals: dict):
    """``sc`` with the calibrated values in its people.

    Parameters
    ----------
    sc : catchme.eval.sim.Scenario
    vals : dict
        Some or all of :data:`PARAMETERS`.
    """
    people = []
    for p in sc.people:
        if p.behaviour == "chase":
            body = {}
            if "chaser_reaction" in vals:
                body["reaction"] = float(vals["chaser_reaction"])
            if "chaser_accel" in vals:
                body["accel"] = float(vals["chaser_accel"])
            if "chaser_turn_rate_deg" in vals:
                body["turn_rate"] = math.radians(float(vals["chaser_turn_rate_deg"]))
            opts = dict(p.options)
            if "chaser_commit_distance" in vals:
                opts["commit_distance"] = float(vals["chaser_commit_distance"])
            if "chaser_standoff" in vals:
                opts["standoff"] = float(vals["chaser_standoff"])
            p = replace(p, options=opts, params=replace(p.params, **body))
        elif p.behaviour == "circle":
            o = dict(p.options)
            if "circle_reversal_interval" in vals:
                o["reversal_interval"] = float(vals["circle_reversal_interval"])
            if "circle_speed" in vals:  # the focus runs' walker, not the thesis's "about 2 m/s"
                o["speed"] = float(vals["circle_speed"])
            if "circle_lateral_accel" in vals:  # nobody walks a 0.5 m circle at 2 m/s
                o["speed"] = min(o["speed"], math.sqrt(float(vals["circle_lateral_accel"]) * o["circle_radius"]))
            p = replace(p, options=o)
        people.append(p)
    return replace(sc, people=tuple(people))
