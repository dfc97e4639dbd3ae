"""The frozen simulator calibration: parameters physics and the recordings do
not fix, fitted on the open-space and focus protocols (docs/calibration.md).

``eval/calibration.toml`` holds the values and their provenance;
:func:`apply` puts them into a scenario. Every harness scenario gets them by
default (``eval.harness.simhook.scenario_for``).
"""
from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import replace
from pathlib import Path

PATH = Path(__file__).resolve().parent / "calibration.toml"

#: Calibrated parameter -> what it sets (documentation and the fit's bounds).
PARAMETERS = {
    "chaser_reaction": "PersonParams.reaction of chasing people (s)",
    "chaser_accel": "PersonParams.accel of chasing people (m/s^2)",
    "chaser_turn_rate_deg": "PersonParams.turn_rate of chasing people (deg/s)",
    "chaser_commit_distance": "distance within which a chaser commits to a straight lunge (m)",
    "circle_reversal_interval": "mean time between reversals of the focus walker (s)",
    "circle_lateral_accel": "focus walker's largest centripetal acceleration (m/s^2): "
                            "speed = min(speed, sqrt(a * radius))",
}


@functools.lru_cache(maxsize=4)
def _read(path: str) -> dict:
    return tomllib.loads(Path(path).read_text())


def load(path=PATH) -> dict:
    """The calibration file: ``{"values": {...}, "provenance": {...}}``."""
    data = _read(str(path))
    unknown = set(data.get("values", {})) - set(PARAMETERS)
    if unknown:
        raise ValueError(f"{path}: unknown calibration value(s) {sorted(unknown)}")
    return data


def values(path=PATH) -> dict:
    """The calibrated values (a copy)."""
    return dict(load(path)["values"])


def apply(sc, vals: dict):
    """``sc`` with the calibrated values in its people.

    Parameters
    ----------
    sc : eval.sim.Scenario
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
            p = replace(p, options=opts, params=replace(p.params, **body))
        elif p.behaviour == "circle":
            o = dict(p.options)
            if "circle_reversal_interval" in vals:
                o["reversal_interval"] = float(vals["circle_reversal_interval"])
            if "circle_lateral_accel" in vals:  # nobody walks a 0.5 m circle at 2 m/s
                o["speed"] = min(o["speed"], math.sqrt(float(vals["circle_lateral_accel"]) * o["circle_radius"]))
            p = replace(p, options=o)
        people.append(p)
    return replace(sc, people=tuple(people))
