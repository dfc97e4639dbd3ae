"""Golden decisions of the heuristic's presets: ``as_written``, ``as_flown``
and ``as_python_controller`` in every variant, step by step, on fixed frames
(tests/test_policy_presets_golden.py compares the live presets with them).

Recorded before ``HeuristicSettings`` was grouped by stage (at 179e025), so
the grouping is proven not to change a preset. Frames: the synthetic scenes
(:mod:`catchme.eval.studies.scenes`, closed loop), random frame sets from a
fixed seed with NaN zones and bad yaws and times, and stretches of the real
recordings. After an intended change of a preset (say so in the commit)::

    python -m catchme.eval.studies.presets_golden --regenerate
"""
from __future__ import annotations

import argparse
import enum
import json
import math
import sys
from dataclasses import fields, is_dataclass

import numpy as np

from catchme.eval.sources import ROOT
from catchme.eval.studies.scenes import approach_scene, focus_scene
from catchme.eval.studies.synthetic import random_sequences
from catchme.policy.frames import FRAME_PERIOD
from catchme.policy.heuristic import HeuristicPolicy
from catchme.policy.settings import HeuristicSettings
from catchme.policy.types import State, Variant

#: The recorded decisions and preset values (tests/golden, beside the other golden files).
GOLDEN = ROOT / "tests" / "golden" / "heuristic_presets.npz"
PRESETS_JSON = ROOT / "tests" / "golden" / "heuristic_presets.json"
PRESETS = ("as_written", "as_flown", "as_python_controller")
#: Per step: state (0 SEARCH, 1 FOCUS), vx, vy, yaw rate, flown segment,
#: minimum segment (-1: no decision), maximum PoC (NaN: none), moving sensor (-1: none).
COLUMNS = ("state", "vx", "vy", "yaw_rate", "segment", "min_segment", "max_poc", "moving_sensor")


class _Recorder:
    """A policy that logs every step's decision; the scenes see the policy."""

    def __init__(self, policy):
        self.policy, self.rows = policy, []

    def __getattr__(self, name):
        return getattr(self.policy, name)

    def step(self, frames, yaw, t):
        cmd = self.policy.step(frames, yaw, t)
        d = self.policy.diagnostics()
        ms = d["moving_sensor"]
        self.rows.append((float(self.policy.state is State.FOCUS), cmd.vx, cmd.vy, cmd.yaw_rate,
                          -1 if d["segment"] is None else d["segment"],
                          -1 if d["min_segment"] is None else d["min_segment"],
                          math.nan if d["max_poc"] is None else d["max_poc"], -1 if ms is None else ms))
        return cmd


def _random_steps(seed=20, n=600):
    """Random frame sets (tests/thesis_c.py's detector sequences) with about 8 %
    of zones NaN, now and then an all-invalid set, a NaN yaw or a repeated time."""
    rng = np.random.default_rng(seed)
    steps, t, yaw = [], 3.0, 0.0
    for seq in random_sequences(rng, n):
        for f in seq.astype(float):
            f = np.where(rng.random(f.shape) < 0.08, np.nan, f)
            if rng.random() < 0.02:
                f = np.full_like(f, np.nan)
            yaw = math.remainder(yaw + rng.normal(0.0, 0.05), 2 * math.pi)
            t += FRAME_PERIOD if rng.random() > 0.03 else 0.0
            steps.append((f, math.nan if rng.random() < 0.02 else yaw, t))
    return steps


def recorded_steps(per_run=300):
    """The first ``per_run`` frames of the first run of each group: the front
    sensor plays the run, the back sensor the same 40 frames late."""
    from catchme.eval.data import recordings as R
    root = R.data_root()
    if root is None:
        return None
    firsts = {}
    for name in R.list_runs(root):
        firsts.setdefault(name[0], name)
    steps = []
    for name in firsts.values():
        rec = R.load_run(name)
        yaw = rec.yaw_at(rec.t)
        for k in range(min(len(rec.t), per_run)):
            f = np.full((4, 8, 8), np.nan)
            f[0] = rec.frames[k]
            f[2] = rec.frames[max(k - 40, 0)]
            steps.append((f, float(yaw[k]), float(rec.t[k])))
    return steps


def _play(policy, steps):
    for f, yaw, t in steps:
        policy.step(f, yaw, t)


#: name -> run(policy); a run returns False when its frames are absent.
SCENES = {
    "approach": lambda p: approach_scene(p, speed=2.0, duration=5.0),
    "approach_side": lambda p: approach_scene(p, speed=1.5, duration=4.0, start=(1.0, 6.0)),
    # slow enough for as_flown's range queue and size gate to see a mover
    "approach_slow": lambda p: approach_scene(p, speed=0.8, duration=6.0, start=(6.0, 4.5)),
    "circle_1m": lambda p: focus_scene(p, 1.0, duration=6.0),
    "circle_2m_translate": lambda p: focus_scene(p, 2.0, duration=6.0, translate=True),
    "random": lambda p: _play(p, _random_steps()),
    "recorded": lambda p: False if (s := recorded_steps()) is None else _play(p, s),
}


def decisions(preset: str, variant: Variant, scene: str):
    """The (n, 8) decision rows of a preset in a variant on a scene, or None."""
    rec = _Recorder(HeuristicPolicy(getattr(HeuristicSettings, preset)(), variant))
    if SCENES[scene](rec) is False:
        return None
    return np.array(rec.rows, dtype=float)


def _plain(v):
    if isinstance(v, enum.Enum):
        return f"{type(v).__name__}.{v.name}"
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v


def flat_values(settings) -> dict:
    """Every field of ``settings``, as flat ``name -> value`` (JSON-safe)."""
    out = {}
    for f in fields(settings):
        v = getattr(settings, f.name)
        if is_dataclass(v):
            out.update({f"{f.name}.{k}": x for k, x in flat_values(v).items()})
        else:
            out[f.name] = _plain(v)
    return out


#: The flat field names the golden values were recorded under -> the grouped
#: settings' field paths (issue 20 grouped HeuristicSettings by stage).
RECORDED_AS = {
    "max_range": "inputs.max_range", "zero_is_valid": "inputs.zero_is_valid",
    "cluster_margin": "clustering.margin", "cluster_row_wrap": "clustering.row_wrap",
    "cluster_invalid_distance": "clustering.invalid_distance", "cluster_seed_cap": "clustering.seed_cap",
    "center_min_zones": "clustering.center_min_zones", "center_rule": "clustering.center_rule",
    "wall_fraction": "clustering.wall_fraction", "object_size_min": "clustering.size_min",
    "object_size_max": "clustering.size_max", "angled_wall_test": "clustering.angled_wall_test",
    "angled_wall_tolerance": "clustering.angled_wall_tolerance",
    "angled_wall_column_offset": "clustering.angled_wall_column_offset",
    "angled_wall_skip_third_column": "clustering.angled_wall_skip_third_column",
    "ranges_are_depth": "clustering.ranges_are_depth", "detector_kind": "detector.kind",
    "queue_length": "detector.queue_length", "moving_speed_threshold": "detector.speed_threshold",
    "moving_speed_estimate": "detector.speed_estimate", "moving_max_step": "detector.max_step",
    "range_pair_gap": "detector.range_pair_gap", "range_pair_max": "detector.range_pair_max",
    "range_period": "detector.range_period", "range_padding": "detector.range_padding",
    "detector_priority": "detector.priority", "search_yaw_rate": "machine.search_yaw_rate",
    "lost_frames": "machine.lost_frames", "focus_exit": "machine.focus_exit",
    "focus_quiet_frames": "machine.quiet_frames", "focus_gate": "machine.focus_gate",
    "focus_gated": "machine.focus_gated", "avoid_in_search": "machine.avoid_in_search", "focus_kp": "focus.kp",
    "focus_ki": "focus.ki", "focus_kd": "focus.kd", "focus_deadband_columns": "focus.deadband_columns",
    "focus_error_table": "focus.error_table", "focus_yaw_limit": "focus.yaw_limit",
    "focus_integral_reset_columns": "focus.integral_reset_columns", "focus_anti_windup": "focus.anti_windup",
    "focus_stale_last_error": "focus.stale_last_error", "focus_pid_persists": "focus.pid_persists",
    "focus_skip_first": "focus.skip_first", "avoid_rows": "histogram.rows",
    "poc_over_driver_rows": "histogram.over_driver_rows", "poc_min_weight": "histogram.min_weight",
    "poc_mean_weight": "histogram.mean_weight", "poc_moving_scale": "histogram.moving_scale",
    "poc_moving_range": "histogram.moving_range", "poc_moving_offset": "histogram.moving_offset",
    "poc_static_scale": "histogram.static_scale", "poc_static_range": "histogram.static_range",
    "poc_range_inclusive": "histogram.range_inclusive", "column_min_valid": "histogram.column_min_valid",
    "column_default_poc": "histogram.column_default_poc", "column_angles_deg": "histogram.column_angles_deg",
    "sector_integer_width": "histogram.sector_integer_width", "segment_combine": "histogram.segment_combine",
    "blind_poc": "histogram.blind_poc", "smoothing_kind": "histogram.smoothing_kind",
    "smoothing_window": "histogram.smoothing_window", "smoothing_reach": "histogram.smoothing_reach",
    "blind_in_smoothing": "histogram.blind_in_smoothing", "blind_in_max": "decision.blind_in_max",
    "min_rule": "decision.min_rule", "poc_threshold": "decision.threshold",
    "activation_min_below": "decision.activation_min_below", "opposite_below": "decision.opposite_below",
    "opposite_assumed_poc": "decision.opposite_assumed_poc", "regularisation_rule": "regularisation.rule",
    "regularisation_margin": "regularisation.margin", "regularisation_table": "regularisation.table",
    "regularisation_default": "regularisation.default",
    "regularisation_low_max_below": "regularisation.low_max_below",
    "regularisation_low_max_threshold": "regularisation.low_max_threshold",
    "regularisation_memory": "regularisation.memory", "escape_speed": "velocity.escape_speed",
    "mild_speed": "velocity.mild_speed", "mild_below": "velocity.mild_below",
    "crowded_speed": "velocity.crowded_speed", "crowded_above": "velocity.crowded_above",
    "speed_zero_below": "velocity.zero_below",
    "direction_previous_centre": "velocity.direction_previous_centre",
    "direction_c_degrees": "velocity.direction_c_degrees", "max_speed": "limits.max_speed",
    "max_yaw_rate": "limits.max_yaw_rate", "single_precision": "single_precision",
}


def key(preset, variant, scene):
    return f"{preset}/{variant.value}/{scene}"


def all_decisions():
    out = {}
    for preset in PRESETS:
        for variant in Variant:
            for scene in SCENES:
                d = decisions(preset, variant, scene)
                if d is not None:
                    out[key(preset, variant, scene)] = d
    return out


def main(argv=None) -> int:
    """``--regenerate``: write :data:`GOLDEN` and :data:`PRESETS_JSON` from the live presets."""
    ap = argparse.ArgumentParser(description="Golden decisions of the heuristic's presets.")
    ap.add_argument("--regenerate", action="store_true", required=True,
                    help="rewrite tests/golden/heuristic_presets.{npz,json} from the live presets")
    ap.parse_args(argv)
    GOLDEN.parent.mkdir(exist_ok=True)
    arrays = all_decisions()
    np.savez_compressed(GOLDEN, **arrays)
    flat = {p: flat_values(getattr(HeuristicSettings, p)()) for p in PRESETS}
    old = {path: name for name, path in RECORDED_AS.items()}
    PRESETS_JSON.write_text(json.dumps({p: {old[k]: v for k, v in f.items()} for p, f in flat.items()},
                                       indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN} ({sum(len(a) for a in arrays.values())} decisions in {len(arrays)} runs) "
          f"and {PRESETS_JSON}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
