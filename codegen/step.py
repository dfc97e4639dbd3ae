"""The whole heuristic step in C (codegen/c/step/): its generated constants,
its builds and a ctypes policy for the simulator.

``config_header(settings, variant)`` writes ``catchme_config.h`` from the very
``HeuristicSettings`` object the Python policy runs (every number, the segment
map, the focus-error table and the flight directions are computed here by the
Python stages' own functions), so no constant is copied by hand. The C
implements the rules of ``HeuristicSettings.as_flown()`` and those of
``as_python_controller()`` (its smoothing and regularisation memory; the C
computes its float64 in float32); settings that pick another rule (another
enum choice, a prose-reading switch) are refused with a one-line
``ValueError`` naming the field.

``CStepPolicy`` flies the host build through ctypes with the interface of
``policy.HeuristicPolicy`` (``step(frames, yaw, t) -> Command``, ``reset``).

The MPC back-end (``mpc=MpcSettings``): the same perception, then
``catchme_mpc.c`` (``mpc.MpcPolicy.step``'s per-frame logic and packing) and
the generated solver (``catchme.codegen.policy_solver.build_cached``, the very C
``MpcPolicy(solver="c")`` runs); its constants, ``catchme_mpc_config.h``,
come from the ``MpcSettings`` object (:func:`mpc_config_header`).
``CMpcStepPolicy`` flies it with ``MpcPolicy``'s interface and counters.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import re
import shutil
import struct
import tempfile
import threading
from pathlib import Path

import numpy as np

from catchme.codegen import build

STEP_DIR = Path(__file__).parent / "c" / "step"
SOURCES = ("catchme_step.c",)
MPC_SOURCES = ("catchme_mpc.c", "catchme_safety.c")
HEADER = "catchme_step.h"
MPC_HEADERS = ("catchme_mpc.h", "catchme_safety.h")
CONFIG = "catchme_config.h"
MPC_CONFIG = "catchme_mpc_config.h"
LIBRARY = "libcatchme_step.so"
BACKENDS = ("thesis", "mpc")  # the decision after the as-flown perception
VARIANTS = {"full": 0, "search": 1, "focus": 2, "avoid": 3}
MPC_VARIANTS = ("full", "avoid", "focus")  # catchme.mpc.policy.VARIANTS
STATUS_FLAGS = {1: "focus", 2: "detected", 4: "avoiding", 8: "input fixed", 16: "no frames",
                32: "output fixed", 64: "fallback", 128: "safety"}
# The solver's and the safety layer's C in the step's folder: fused
# multiply-adds off (gcc contracts a*b+c on the M4F, not on x86-64 without
# -mfma), so QEMU equals the host bit for bit
FP_CONTRACT_OFF = '#pragma GCC optimize("fp-contract=off")\n'
SOLVER_SHIFT = 16  # status bits 16-21: the cmqp status of the MPC back-end's solve

# MpcSettings fields the C reads: flat name -> (part, field) of the split settings
_MPC_FIELDS = {
    "dt": ("model", "dt"), "tau_v": ("model", "tau_v"), "tau_yaw": ("model", "tau_yaw"),
    "max_speed": ("model", "max_speed"), "max_yaw_rate": ("model", "max_yaw_rate"),
    "n_directions": ("model", "n_directions"),
    "margin": ("constraints", "margin"), "margin_moving": ("constraints", "margin_moving"),
    "moving_sector": ("constraints", "moving_sector"), "range_cap": ("constraints", "range_cap"),
    "blind_free": ("constraints", "blind_free"), "layer_rows": ("constraints", "layer_rows"),
    "layer_tighten": ("constraints", "layer_tighten"), "layer_near": ("constraints", "layer_near"),
    "layer_near_speed": ("constraints", "layer_near_speed"), "layer_speed_margin": ("constraints", "layer_speed_margin"),
    "omega_max": ("yaw", "omega_max"), "bearing_alpha": ("yaw", "bearing_alpha"),
    "omega_filter": ("yaw", "omega_filter"), "avoid_yaw_rate": ("yaw", "avoid_yaw_rate"),
    "escape_threshold": ("escape", "threshold"), "escape_static_threshold": ("escape", "static_threshold"),
    "escape_static_gain": ("escape", "static_gain"), "escape_width": ("escape", "width"),
    "escape_turn": ("escape", "turn"), "escape_free": ("escape", "free"), "escape_lateral": ("escape", "lateral"),
    "escape_closing": ("escape", "closing_penalty"), "escape_threat_moving": ("escape", "threat_moving"),
    "escape_moving_spread": ("escape", "moving_spread"), "ttc_horizon": ("escape", "ttc_horizon"),
    "ttc_head_on": ("escape", "ttc_head_on"), "closing_filter": ("escape", "closing_filter"),
    "closing_min": ("escape", "closing_min"), "escape_tie": ("escape", "tie_tolerance"),
}


def mpc_field(settings, name: str):
    """``settings.name`` of an ``MpcSettings``, flat or split into parts
    (``settings.escape.threshold`` for ``escape_threshold``)."""
    part, field = _MPC_FIELDS[name]
    sub = getattr(settings, part, None)
    if sub is not None and hasattr(sub, field) and not isinstance(sub, (int, float, str)):
        return getattr(sub, field)
    return getattr(settings, name)


def mpc_heuristic_settings(mpc):
    """The MPC back-end's perception: as flown, on the MPC's perception rows."""
    from catchme.policy.settings import HeuristicSettings
    return HeuristicSettings.as_flown(histogram={"rows": tuple(mpc.perception_rows)})


def sources(backend: str = "thesis") -> tuple:
    """The C sources of the step with ``backend`` (the solver's among them for ``mpc``)."""
    from catchme.codegen.emit import SOLVER_SOURCES
    return SOURCES if backend == "thesis" else (*SOURCES, *MPC_SOURCES, *SOLVER_SOURCES)


def _setting(settings, path: str):
    """``settings.clustering.center_rule`` for ``"clustering.center_rule"``."""
    for name in path.split("."):
        settings = getattr(settings, name)
    return settings


def _rules():
    """Field path -> the values the C's rules implement: as_flown's rule
    choices, and for the smoothing, the regularisation memory and the
    arithmetic also the Python controller's (``as_python_controller()``, whose
    float64 the C computes in float32); ``clustering.row_wrap`` either way."""
    from catchme.policy.settings import HeuristicSettings as H
    f, py = H.as_flown(), H.as_python_controller()
    paths = ("clustering.center_rule", "clustering.angled_wall_test", "detector.kind", "machine.focus_exit",
             "machine.focus_gated", "focus.anti_windup", "focus.stale_last_error", "single_precision",
             "histogram.segment_combine", "histogram.smoothing_kind", "decision.min_rule", "regularisation.rule",
             "regularisation.memory", "machine.avoid_in_search", "decision.blind_in_max")
    both = ("single_precision", "histogram.smoothing_kind", "regularisation.memory")
    return {p: (_setting(f, p),) + ((_setting(py, p),) if p in both else ()) for p in paths}


def check_supported(settings) -> None:
    """Raise ValueError (one line) if ``settings`` picks a rule the C lacks."""
    for path, want in _rules().items():
        if _setting(settings, path) not in want:
            raise ValueError(f"HeuristicSettings.{path}={_setting(settings, path)!r}: the C step implements "
                             f"{' or '.join(repr(w) for w in want)} only; start from HeuristicSettings.as_flown() "
                             "or as_python_controller()")
    for path in ("clustering.invalid_distance", "clustering.seed_cap", "detector.priority"):
        if _setting(settings, path) is None:
            raise ValueError(f"HeuristicSettings.{path}=None: the C step needs a value (as_flown has one)")


def _f(x) -> str:
    """A float32 C literal that parses to exactly ``np.float32(x)``."""
    v = float(np.float32(x))
    if math.isinf(v):
        return "HUGE_VALF" if v > 0 else "(-HUGE_VALF)"
    return f"{v!r}f"


def _f_below(x) -> str:
    """For ``v < x`` with float32 ``v``: the smallest float32 >= ``x`` (the
    same test as against the double ``x``; nextafter(1, 2) stays above 1)."""
    v = np.float32(x)
    if float(v) < x:
        v = np.nextafter(v, np.float32(np.inf))
    return _f(v)


def _array(ctype: str, name: str, values, fmt=str) -> str:
    return f"static const {ctype} {name}[{len(values)}] = {{{', '.join(fmt(v) for v in values)}}};"


def config_values(settings, variant: str = "full", mpc=None) -> dict:
    """Every constant of ``catchme_config.h`` (name -> C text), from ``settings``
    (and, for the MPC back-end, the ``MpcSettings`` ``mpc``)."""
    from catchme.policy import avoidance as av
    from catchme.policy import decision, edge_wall
    from catchme.policy.focus import focus_error
    from catchme.policy.avoidance import N_SEGMENTS
    from catchme.policy.frames import FRAME_PERIOD
    from catchme.policy.poc_histogram import C_SENSOR_ORDER, segment_map
    from catchme.policy.settings import RegularisationMemory, SmoothingKind

    check_supported(settings)
    if variant not in VARIANTS:
        raise ValueError(f"variant {variant!r}: expected one of {', '.join(VARIANTS)}")
    if mpc is not None and variant not in MPC_VARIANTS:
        raise ValueError(f"variant {variant!r}: the MPC back-end has {', '.join(MPC_VARIANTS)}")
    s = settings
    nonwall = max(n for n in range(65) if not (n > s.clustering.size_max or n > s.clustering.wall_fraction * 64))
    seg_of, blind = segment_map(s)
    mask = lambda cols: sum(1 << int(c) for c in cols)  # noqa: E731
    dirs = [decision.direction(k, s) for k in range(N_SEGMENTS)]
    table = s.regularisation.table
    wm = 1 - s.histogram.min_weight if s.histogram.mean_weight is None else s.histogram.mean_weight
    f32 = np.float32
    return {
        "CATCHME_VARIANT": str(VARIANTS[variant]),
        "CATCHME_FULL": "0", "CATCHME_SEARCH_ONLY": "1", "CATCHME_FOCUS_ONLY": "2", "CATCHME_AVOID_ONLY": "3",
        "CATCHME_BACKEND_MPC": str(int(mpc is not None)),
        # the input guard's period: MpcPolicy's InputGuard(dt) for the MPC back-end
        "CATCHME_FRAME_PERIOD": _f(FRAME_PERIOD if mpc is None else mpc_field(mpc, "dt")),
        "CATCHME_NSEG": str(N_SEGMENTS),
        "CATCHME_MAX_RANGE": _f(s.inputs.max_range),
        "CATCHME_ZERO_IS_VALID": str(int(s.inputs.zero_is_valid)),
        "CATCHME_CLUSTER_FILL": _f(s.clustering.invalid_distance),
        "CATCHME_SEED_CAP": _f(s.clustering.seed_cap),
        "CATCHME_SEED_NONE": "32",  # helper.c minimum: argmin starts at 32 (catchme.policy.clustering.cluster_c)
        "CATCHME_MARGIN": _f(s.clustering.margin),
        "CATCHME_ROW_WRAP": str(int(s.clustering.row_wrap)),
        "CATCHME_SIZE_MIN": str(s.clustering.size_min),
        "CATCHME_SIZE_NONWALL_MAX": str(nonwall),
        "CATCHME_CENTER_MIN": str(s.clustering.center_min_zones),
        "CATCHME_WALL_OFFSET": _f(s.clustering.angled_wall_column_offset),
        "CATCHME_SKIP_THIRD": str(int(s.clustering.angled_wall_skip_third_column)),
        "CATCHME_SIN_ZONE": _f(edge_wall._SIN32), "CATCHME_COS_ZONE": _f(edge_wall._COS32),
        "CATCHME_TWO_ZONES": _f(edge_wall.TWO_ZONES),
        "CATCHME_QLEN": str(s.detector.queue_length), "CATCHME_PAIR_GAP": str(s.detector.range_pair_gap),
        "CATCHME_PAIR_MAX": _f(s.detector.range_pair_max),
        "CATCHME_SCORE_DIVISOR": _f(f32(s.detector.queue_length - 1) * f32(s.detector.range_period)),
        "CATCHME_SPEED_THRESHOLD": _f(s.detector.speed_threshold),
        "CATCHME_PADDING": str(s.detector.range_padding),
        "CATCHME_QUIET_FRAMES": str(s.machine.quiet_frames),
        "CATCHME_KP": _f(s.focus.kp), "CATCHME_KI": _f(s.focus.ki), "CATCHME_KD": _f(s.focus.kd),
        "CATCHME_FOCUS_LIMIT": _f(s.limits.max_yaw_rate if s.focus.yaw_limit is None else s.focus.yaw_limit),
        "CATCHME_INTEGRAL_RESET_COLS": f"{mask(s.focus.integral_reset_columns)}u",
        "CATCHME_SKIP_FIRST": str(int(s.focus.skip_first)),
        "CATCHME_PID_PERSISTS": str(int(s.focus.pid_persists)),
        "CATCHME_SEARCH_YAW_RATE": _f(s.machine.search_yaw_rate),
        "CATCHME_MAX_YAW_RATE": _f(s.limits.max_yaw_rate), "CATCHME_MAX_SPEED": _f(s.limits.max_speed),
        "CATCHME_DRIVER_ROWS": str(int(s.histogram.over_driver_rows)),
        "CATCHME_AVOID_ROWS": f"{mask(s.histogram.rows)}u",
        "CATCHME_MIN_WEIGHT": _f(s.histogram.min_weight), "CATCHME_MEAN_WEIGHT": _f(wm),
        "CATCHME_MOV_SCALE": _f(s.histogram.moving_scale), "CATCHME_MOV_RANGE": _f(s.histogram.moving_range),
        "CATCHME_MOV_OFFSET": _f(s.histogram.moving_offset),
        "CATCHME_ST_SCALE": _f(s.histogram.static_scale), "CATCHME_ST_RANGE": _f(s.histogram.static_range),
        "CATCHME_RANGE_INCLUSIVE": str(int(s.histogram.range_inclusive)),
        "CATCHME_COLUMN_MIN_VALID": str(s.histogram.column_min_valid),
        "CATCHME_COLUMN_DEFAULT_POC": _f(s.histogram.column_default_poc),
        "CATCHME_BLIND_POC": _f(s.histogram.blind_poc), "CATCHME_REACH": str(s.histogram.smoothing_reach),
        "CATCHME_EMPTY_IS_BLIND": str(int(s.histogram.smoothing_kind is SmoothingKind.PYTHON_CONTROLLER)),
        "CATCHME_REG_AFTER_ACTIVE": str(int(s.regularisation.memory is RegularisationMemory.AFTER_ACTIVE)),
        "CATCHME_POC_THRESHOLD": _f(s.decision.threshold),
        "CATCHME_ACT_MIN_ON": str(int(s.decision.activation_min_below is not None)),
        "CATCHME_ACT_MIN_BELOW": _f(s.decision.activation_min_below or 0.0),
        "CATCHME_OPP_ON": str(int(s.decision.opposite_below is not None)),
        "CATCHME_OPP_BELOW": _f(s.decision.opposite_below or 0.0),
        "CATCHME_OPP_POC": _f(s.decision.opposite_assumed_poc),
        "CATCHME_REG_N": str(len(table)), "CATCHME_REG_DEFAULT": _f(s.regularisation.default),
        "CATCHME_REG_LOW_MAX_ON": str(int(s.regularisation.low_max_below is not None)),
        "CATCHME_REG_LOW_MAX_BELOW": _f(s.regularisation.low_max_below or 0.0),
        "CATCHME_REG_LOW_MAX_THR": _f(s.regularisation.low_max_threshold),
        "CATCHME_ESCAPE_SPEED": _f(s.velocity.escape_speed),
        "CATCHME_MILD_ON": str(int(s.velocity.mild_speed is not None)),
        "CATCHME_MILD_SPEED": _f(s.velocity.mild_speed or 0.0),
        "CATCHME_MILD_BELOW": _f(s.velocity.mild_below),
        "CATCHME_CROWDED_ON": str(int(s.velocity.crowded_speed is not None)),
        "CATCHME_CROWDED_SPEED": _f(s.velocity.crowded_speed or 0.0),
        "CATCHME_CROWDED_ABOVE": _f(s.velocity.crowded_above),
        "CATCHME_SPEED_ZERO_BELOW": _f(s.velocity.zero_below),
        # arrays
        "catchme_priority_rank": _array("uint8_t", "catchme_priority_rank",
                                        [list(s.detector.priority).index(k) for k in range(4)]),
        "catchme_focus_error": _array("float", "catchme_focus_error", [focus_error(c, s) for c in range(8)], _f),
        "catchme_sensor_order": _array("uint8_t", "catchme_sensor_order", list(C_SENSOR_ORDER)),
        "catchme_segment_of": "static const uint8_t catchme_segment_of[4][8] = {"
                              + ", ".join("{" + ", ".join(str(int(v)) for v in row) + "}" for row in seg_of) + "};",
        "catchme_blind": _array("uint8_t", "catchme_blind", [int(b) for b in blind]),
        "catchme_reg_bound": _array("float", "catchme_reg_bound", [b for b, _ in table] or [0.0], _f_below),
        "catchme_reg_thr": _array("float", "catchme_reg_thr", [t for _, t in table] or [0.0], _f),
        "catchme_dir_cos": _array("float", "catchme_dir_cos", [math.cos(a) for a in dirs], _f),
        "catchme_dir_sin": _array("float", "catchme_dir_sin", [math.sin(a) for a in dirs], _f),
        **({} if mpc is None else {
            "catchme_bearing": _bearing_table(),
            # the safety layer's geometry (catchme.mpc.safety.seen_free): the segment each column truly looks into
            "catchme_safety_column_segment": _array("uint8_t", "catchme_safety_column_segment",
                                                    [int(v) for v in av.COLUMN_SEGMENT.ravel()])}),
    }


def _bearing_table() -> str:
    """catchme.policy.moving.object_bearing per (sensor, centre column)."""
    from catchme.policy.frames import COLUMN_ANGLES, SENSOR_ANGLES
    rows = ["{" + ", ".join(_f(float(SENSOR_ANGLES[s] + COLUMN_ANGLES[c])) for c in range(8)) + "}"
            for s in range(4)]
    return "static const float catchme_bearing[4][8] = {" + ", ".join(rows) + "};"


def _n_params(mpc) -> int:
    """``catchme.mpc.qp.n_params`` of an ``MpcSettings``, flat or split (``mpc_field``)."""
    from catchme.mpc.qp import LAYER_PARAMS, N_PARAMS, PARAMS
    try:
        rows = bool(mpc_field(mpc, "layer_rows"))
    except AttributeError:
        rows = False
    return N_PARAMS if rows else N_PARAMS - sum(PARAMS[k] for k in LAYER_PARAMS)


def _vel_bound_cap() -> float:
    from catchme.mpc.packing import VEL_BOUND_CAP
    return VEL_BOUND_CAP


def mpc_config_values(mpc, heuristic, variant: str = "full") -> dict:
    """Every constant of ``catchme_mpc_config.h`` from the ``MpcSettings``
    ``mpc`` and the perception's ``HeuristicSettings`` ``heuristic``."""
    from catchme.mpc.qp import param_slices
    from catchme.policy import avoidance as av
    from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES
    from catchme.policy.frames import SENSOR_ANGLES
    from catchme.policy.poc_histogram import segment_map

    if variant not in MPC_VARIANTS:
        raise ValueError(f"variant {variant!r}: the MPC back-end has {', '.join(MPC_VARIANTS)}")
    g = lambda n: mpc_field(mpc, n)  # noqa: E731
    nd = g("n_directions")
    if N_SEGMENTS % nd:
        raise ValueError(f"MpcSettings n_directions={nd}: must divide the {N_SEGMENTS} segments")
    sl = param_slices()
    dirs = _direction_angles(nd)
    grp = N_SEGMENTS // nd
    _, blind = segment_map(heuristic)
    b = lambda x: str(int(bool(x)))  # noqa: E731
    vals = {
        "CATCHME_MPC_AVOID": b(variant == "avoid"), "CATCHME_MPC_FOCUS": b(variant == "focus"),
        "CATCHME_MPC_NSEG": str(N_SEGMENTS),
        "CATCHME_MPC_NP": str(_n_params(mpc)), "CATCHME_MPC_NDIR": str(nd), "CATCHME_MPC_GROUP": str(grp),
        **{f"CATCHME_MPC_P_{k.upper()}": str(sl[n].start) for k, n in
           (("v", "v"), ("r", "r"), ("uprev", "u_prev"), ("poc", "poc"), ("free", "free"), ("margin", "margin"),
            ("closing", "closing"), ("view_on", "view_on"), ("ref0", "ref0"), ("ref_rate", "ref_rate"),
            ("vel_bound", "vel_bound"), ("yaw_lim", "yaw_lim"))},
        "CATCHME_MPC_VEL_BOUND_CAP": _f(_vel_bound_cap()),
        "CATCHME_MPC_LAYER_ROWS": b(g("layer_rows")), "CATCHME_MPC_LAYER_TIGHTEN": _f(g("layer_tighten")),
        "CATCHME_MPC_LAYER_NEAR": str(int(g("layer_near"))), "CATCHME_MPC_LAYER_NEAR_SPEED": _f(g("layer_near_speed")),
        "CATCHME_MPC_LAYER_SPEED_MARGIN": _f(g("layer_speed_margin")),
        "CATCHME_MPC_TAU_V": _f(g("tau_v")), "CATCHME_MPC_TAU_YAW": _f(g("tau_yaw")),
        "CATCHME_MPC_MAX_SPEED": _f(g("max_speed")), "CATCHME_MPC_MAX_YAW_RATE": _f(g("max_yaw_rate")),
        "CATCHME_MPC_SEARCH_YAW_RATE": _f(heuristic.machine.search_yaw_rate),
        "CATCHME_MPC_AVOID_YAW_RATE": _f(g("avoid_yaw_rate")),
        "CATCHME_MPC_BEARING_ALPHA": _f(g("bearing_alpha")), "CATCHME_MPC_OMEGA_FILTER": _f(g("omega_filter")),
        "CATCHME_MPC_OMEGA_MAX": _f(g("omega_max")),
        "CATCHME_MPC_CLOSING_FILTER": _f(g("closing_filter")), "CATCHME_MPC_CLOSING_MIN": _f(g("closing_min")),
        "CATCHME_MPC_TTC_HORIZON": _f(g("ttc_horizon")), "CATCHME_MPC_TTC_HEAD_ON": b(g("ttc_head_on")),
        "CATCHME_MPC_ESC_THRESHOLD": _f(g("escape_threshold")),
        "CATCHME_MPC_ESC_STATIC_THRESHOLD": _f(g("escape_static_threshold")),
        "CATCHME_MPC_ESC_STATIC_GAIN": _f(g("escape_static_gain")),
        "CATCHME_MPC_ESC_THREAT_MOVING": b(g("escape_threat_moving")),
        "CATCHME_MPC_ESC_CLOSING": _f(g("escape_closing")), "CATCHME_MPC_ESC_SPREAD": str(int(g("escape_moving_spread"))),
        "CATCHME_MPC_ESC_FREE": _f(g("escape_free")), "CATCHME_MPC_ESC_LATERAL": _f(g("escape_lateral")),
        "CATCHME_MPC_ESC_TURN": _f(g("escape_turn")), "CATCHME_MPC_ESC_WIDTH": str(int(g("escape_width"))),
        "CATCHME_MPC_ESC_TIE": _f(g("escape_tie")),
        "CATCHME_MPC_RANGE_CAP": _f(g("range_cap")), "CATCHME_MPC_BLIND_FREE": _f(g("blind_free")),
        "CATCHME_MPC_MARGIN": _f(g("margin")), "CATCHME_MPC_MARGIN_MOVING": _f(g("margin_moving")),
        "CATCHME_MPC_MOVING_SECTOR": _f(g("moving_sector")),
        "CATCHME_MPC_COS_MOVING_SECTOR": _f(math.cos(g("moving_sector"))),
        "catchme_mpc_seg_angle": _array("float", "catchme_mpc_seg_angle", SEGMENT_ANGLES, _f),
        "catchme_mpc_seg_cos": _array("float", "catchme_mpc_seg_cos", np.cos(SEGMENT_ANGLES), _f),
        "catchme_mpc_seg_sin": _array("float", "catchme_mpc_seg_sin", np.sin(SEGMENT_ANGLES), _f),
        "catchme_mpc_seg_cosdiff": _array("float", "catchme_mpc_seg_cosdiff",
                                          np.cos(SEGMENT_ANGLES - SEGMENT_ANGLES[0]), _f),
        # escape_weights' seen segments are catchme.policy.avoidance.BLIND's complement, the packing's blind the perception's
        "catchme_mpc_seen": _array("uint8_t", "catchme_mpc_seen", [int(not x) for x in av.BLIND]),
        "catchme_mpc_blind": _array("uint8_t", "catchme_mpc_blind", [int(x) for x in blind]),
        "catchme_mpc_dir_angle": _array("float", "catchme_mpc_dir_angle", dirs, _f),
        "catchme_mpc_dir_cos": _array("float", "catchme_mpc_dir_cos", np.cos(dirs), _f),
        "catchme_mpc_dir_sin": _array("float", "catchme_mpc_dir_sin", np.sin(dirs), _f),
        "catchme_mpc_proj_cos": _array("float", "catchme_mpc_proj_cos",
                                       np.cos(SEGMENT_ANGLES - np.repeat(dirs, grp)), _f),
        "catchme_mpc_sensor_angle": _array("float", "catchme_mpc_sensor_angle", SENSOR_ANGLES, _f),
    }
    vals.update(_safety_values(mpc))
    return vals


def _safety_values(mpc) -> dict:
    """The safety layer's config struct (``SafetySettings.c_constants()``, in
    the order of catchme_safety.h); ``CATCHME_MPC_SAFETY`` 0 without one."""
    safety = getattr(mpc, "safety", None)
    if safety is None:
        return {"CATCHME_MPC_SAFETY": "0"}
    c = safety.c_constants()
    items = []
    for k, v in c.items():
        if isinstance(v, (list, tuple)):
            fmt = _f if k == "seg_angle" else (lambda x: str(int(x)))
            items.append(f".{k} = {{{', '.join(fmt(x) for x in v)}}}")
        elif k in ("enabled", "memory_frames", "sweeps", "projections"):
            items.append(f".{k} = {int(v)}")
        else:
            items.append(f".{k} = {_f(v)}")
    return {"CATCHME_MPC_SAFETY": "1",
            "catchme_mpc_safety": "static const catchme_safety_config_t catchme_mpc_safety = {"
                                  + ", ".join(items) + "};"}


def looked_defines() -> list:
    """``CATCHME_SAFETY_LOOKED`` (bit j: segment j, ``catchme.mpc.safety.LOOKED``)
    and ``CATCHME_SAFETY_LOOKED_COUNT`` as ``#define`` lines."""
    from catchme.mpc.safety import LOOKED
    mask = sum(1 << j for j in np.flatnonzero(LOOKED))
    return [f"#define CATCHME_SAFETY_LOOKED 0x{mask:08X}u /* catchme.mpc.safety.LOOKED (generated) */",
            f"#define CATCHME_SAFETY_LOOKED_COUNT {int(LOOKED.sum())} /* its bits */"]


def safety_header(text: str, mpc) -> str:
    """catchme_safety.h's ``text`` with its memory sized for the step's
    ``SafetySettings.memory_frames`` (one slot without a safety layer) in
    place of the room for ``catchme.mpc.safety.MAX_FRAMES``, the segment count
    (``catchme.policy.avoidance.N_SEGMENTS``), and the cosines and sines of
    its ``seg_angle`` (and of the boundaries) as constants."""
    from catchme.policy.avoidance import N_SEGMENTS
    safety = getattr(mpc, "safety", None)
    n = int(safety.memory_frames) if safety is not None else 1
    try:
        rows = bool(mpc_field(mpc, "layer_rows")) and safety is not None
    except AttributeError:
        rows = False
    lines = [f"#define CATCHME_SAFETY_MAX_FRAMES {n} /* SafetySettings.memory_frames (generated) */",
             f"#define CATCHME_SAFETY_SEGMENTS {N_SEGMENTS} /* catchme.policy.avoidance.N_SEGMENTS (generated) */",
             f"#define CATCHME_SAFETY_QP_BOUNDS {int(rows)} /* MpcSettings.constraints.layer_rows (generated) */",
             *looked_defines()]
    if safety is not None:  # the trigonometry of the config's segment angles, in flash
        ang = np.asarray(safety.c_constants()["seg_angle"], dtype=float)
        edges = np.arange(len(ang) // 4 + 1) * (2 * math.pi / len(ang))
        for name, v in (("SEG_COS", np.cos(ang)), ("SEG_SIN", np.sin(ang)), ("EDGE_COS", np.cos(edges))):
            lines.append(f"#define CATCHME_SAFETY_{name} {{{', '.join(_f(x) for x in v)}}}")
    new, count = re.subn(r"#define CATCHME_SAFETY_MAX_FRAMES \d+[^\n]*", lambda _: "\n".join(lines), text)
    if count != 1:
        raise ValueError("catchme_safety.h: no CATCHME_SAFETY_MAX_FRAMES line to size")
    return new


def _direction_angles(nd: int) -> np.ndarray:
    from catchme.policy.avoidance import N_SEGMENTS, SEGMENT_ANGLES
    return SEGMENT_ANGLES.reshape(nd, N_SEGMENTS // nd).mean(axis=1)


def mpc_config_header(mpc, heuristic, variant: str = "full") -> str:
    """The text of ``catchme_mpc_config.h``."""
    vals = mpc_config_values(mpc, heuristic, variant)
    lines = ["/* Generated by codegen/step.py from an MpcSettings object: do not edit. */",
             "#ifndef CATCHME_MPC_CONFIG_H", "#define CATCHME_MPC_CONFIG_H", "", "#include <math.h>",
             "#include <stdint.h>", "", '#include "catchme_safety.h"', ""]
    for k, v in vals.items():
        lines.append(v if k.startswith("catchme_") else f"#define {k} {v}")
    return "\n".join([*lines, "", "#endif", ""])


def config_header(settings, variant: str = "full", mpc=None) -> str:
    """The text of ``catchme_config.h`` for ``settings`` and a policy variant."""
    vals = config_values(settings, variant, mpc)
    lines = ["/* Generated by codegen/step.py from a HeuristicSettings object: do not edit. */",
             "#ifndef CATCHME_CONFIG_H", "#define CATCHME_CONFIG_H", "", "#include <math.h>",
             "#include <stdint.h>", ""]
    for k, v in vals.items():
        lines.append(v if k.startswith("catchme_") else f"#define {k} {v}")
    return "\n".join([*lines, "", "#endif", ""])


def solver_folder(mpc) -> Path:
    """The generated and built solver of ``mpc`` (``catchme.codegen.policy_solver.build_cached``:
    the folder ``CSolverAdapter(mpc)`` loads)."""
    from catchme.codegen.policy_solver import build_cached
    return build_cached(mpc)


def _solver_files(mpc) -> list:
    return sorted(p for p in solver_folder(mpc).iterdir() if p.suffix in (".c", ".h"))


def write_sources(folder, settings, variant: str = "full", mpc=None) -> Path:
    """Copy the step's C and write its generated config into ``folder``; for
    the MPC back-end (``mpc``: ``MpcSettings``) also ``catchme_mpc.[ch]``,
    its config and the generated solver."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for name in (*SOURCES, HEADER):
        shutil.copyfile(STEP_DIR / name, folder / name)
    (folder / CONFIG).write_text(config_header(settings, variant, mpc))
    if mpc is not None:
        for name in (*MPC_SOURCES, *MPC_HEADERS):  # no fused multiply-add in any of them (FP_CONTRACT_OFF)
            text = (STEP_DIR / name).read_text()
            if name.endswith(".c") and "fp-contract=off" not in text:
                text = FP_CONTRACT_OFF + text
            if name == "catchme_safety.h":
                text = safety_header(text, mpc)
            (folder / name).write_text(text)
        (folder / MPC_CONFIG).write_text(mpc_config_header(mpc, settings, variant))
        for p in _solver_files(mpc):
            text = p.read_text()
            if p.suffix == ".c":  # round as the host does on the M4F too (no fused multiply-add)
                text = FP_CONTRACT_OFF + text
            (folder / p.name).write_text(text)
    return folder


def cache_root() -> Path:
    """``$CATCHME_CODEGEN_CACHE``/step, else ``~/.cache/catchme/step``."""
    env = os.environ.get("CATCHME_CODEGEN_CACHE")
    return (Path(env) / "step") if env else Path.home() / ".cache" / "catchme" / "step"


def build_host(settings, variant: str = "full", cache_dir=None, opt: str = "-O2", mpc=None) -> Path:
    """The host shared library of the step for ``settings`` (built once per
    content: config, sources and flags), renamed into place atomically.
    ``mpc`` (``MpcSettings``): the MPC back-end."""
    text = config_header(settings, variant, mpc)
    h = hashlib.sha256(text.encode() + opt.encode() + " ".join(build.firmware_flags(opt, arm=False)).encode())
    for name in (*SOURCES, HEADER):
        h.update((STEP_DIR / name).read_bytes())
    if mpc is not None:
        h.update(mpc_config_header(mpc, settings, variant).encode())
        for p in [*(STEP_DIR / n for n in (*MPC_SOURCES, *MPC_HEADERS)), *_solver_files(mpc)]:
            h.update(p.name.encode() + p.read_bytes())
    out = Path(cache_dir or cache_root()) / h.hexdigest()[:16]
    if not (out / LIBRARY).is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix="tmp-", dir=out.parent))
        write_sources(tmp, settings, variant, mpc)
        build.host_library(tmp, list(sources("thesis" if mpc is None else "mpc")), tmp / LIBRARY, opt=opt)
        try:
            tmp.rename(out)
        except OSError:  # another process won the race: use its copy
            shutil.rmtree(tmp, ignore_errors=True)
    return out / LIBRARY


class _Cmd(ctypes.Structure):
    _fields_ = [("vx", ctypes.c_float), ("vy", ctypes.c_float), ("yaw_rate", ctypes.c_float),
                ("status", ctypes.c_uint32)]


_FRAMES = ctypes.POINTER(ctypes.c_float)
#: CStepPolicy.diagnostics by status word (the heuristic back-end's bits only)
_DIAGNOSTICS: dict = {}
_POOL: dict[str, list] = {}  # library path -> [(CDLL, in use)], one static state per copy
_LOCK = threading.Lock()


def _acquire(lib: Path):
    """A loaded copy of ``lib`` no live policy uses (its C state is static:
    two policies alive at once need two copies of the library)."""
    with _LOCK:
        pool = _POOL.setdefault(str(lib), [])
        for slot in pool:
            if not slot[1]:
                slot[1] = True
                return slot
        path, d = lib, None
        if pool:  # dlopen of the same path returns the same handle: copy it
            d = Path(tempfile.mkdtemp(prefix="catchme-step-"))
            path = d / f"copy{len(pool)}.so"
            shutil.copyfile(lib, path)
        dll = ctypes.CDLL(str(path))
        if d is not None and os.name == "posix":  # the mapping outlives the file: leave no copy behind
            shutil.rmtree(d, ignore_errors=True)
        dll.catchme_step.restype = _Cmd
        dll.catchme_step.argtypes = [_FRAMES, ctypes.c_float, ctypes.c_float]
        dll.catchme_reset.restype = None
        dll.catchme_start_focus.restype = ctypes.c_int
        dll.catchme_start_focus.argtypes = [ctypes.c_int]
        slot = [dll, True]
        pool.append(slot)
        return slot


class CStepPolicy:
    """The C step (host build) as a policy: ``step(frames, yaw, t) -> Command``.

    Parameters
    ----------
    settings : HeuristicSettings, optional
        Default ``HeuristicSettings.as_flown()``; the C's constants are generated from it.
    variant : str or Variant
        ``full``, ``search``, ``focus`` or ``avoid`` (as ``HeuristicPolicy``).
    cache_dir : path, optional
        Where builds are kept (default :func:`cache_root`).
    as_sent : bool
        Return the yaw rate as the app sends it to the firmware: the hover
        setpoint's ``attitudeRate.yaw``, deg/s in float32
        (``codegen/c/app/catchme_guard.c``: ``yaw_rate * RAD2DEG``), back in
        rad/s for a flight model with ``math.radians`` (float64, the unit of
        the Python policy's commands). The search turn then is the thesis
        app's 25 deg/s (``c-app/mapping.c``), exactly what the Python policy
        commands, where the step's own float32 rad/s is 2.2e-9 rad/s off
        it. False (default): the step's own output. The simulator's
        ``thesis-c`` flies with True.

    Notes
    -----
    Frames are passed as float32 (what the drone has); ``None`` or a wrong
    shape is the C's NULL (all invalid). ``status`` holds the last step's bits.
    """

    as_sent = False  # CMpcStepPolicy: the step's own rad/s

    def __init__(self, settings=None, variant="full", cache_dir=None, as_sent=False):
        from catchme.policy.settings import HeuristicSettings
        self.settings = settings or HeuristicSettings.as_flown()
        self.variant = getattr(variant, "value", variant)
        self.as_sent = bool(as_sent)
        self.library = build_host(self.settings, self.variant, cache_dir)
        self._slot = _acquire(self.library)
        self._lib = self._slot[0]
        self.status = 0
        self.reset()

    def __del__(self):
        slot = getattr(self, "_slot", None)
        if slot is not None:
            slot[1] = False

    def reset(self) -> None:
        self._lib.catchme_reset()
        self.status = 0

    def start_focus(self, sensor: int) -> None:
        """Begin the next flight in FOCUS on ``sensor`` (0-3); call after
        :meth:`reset` (``HeuristicPolicy.start_focus``, C ``catchme_start_focus``)."""
        if self.variant == "avoid":
            raise ValueError("this variant never leaves SEARCH: it cannot start in FOCUS")
        if sensor not in range(4):
            raise ValueError(f"sensor must be 0-3 (front, left, back, right), got {sensor!r}")
        if not self._lib.catchme_start_focus(int(sensor)):  # pragma: no cover - the checks above are the C's
            raise RuntimeError(f"catchme_start_focus({sensor}) refused")

    def step(self, frames, yaw, t):
        if type(frames) is np.ndarray and frames.shape == (4, 8, 8) and frames.dtype.kind in "fiub":
            # the simulator's frames: cast into this policy's float32 buffer (as np.asarray would)
            buf = self.__dict__.get("_in")
            if buf is None:
                buf = self._in = np.empty((4, 8, 8), np.float32)
                self._in_ptr = buf.ctypes.data_as(_FRAMES)
            np.copyto(buf, frames, casting="unsafe")
            ptr = self._in_ptr
        else:
            arr = None
            try:
                a = np.asarray(frames, dtype=np.float32) if frames is not None else None
                if a is not None and a.shape == (4, 8, 8):
                    arr = np.ascontiguousarray(a)
            except (TypeError, ValueError):
                arr = None
            ptr = arr.ctypes.data_as(_FRAMES) if arr is not None else None
        # as the firmware's stateEstimate.yaw: float32 then keeps 2e-7 rad; catchme.mpc.packing.wrap's
        # arithmetic (a non-finite yaw stays non-finite: the C keeps its last one)
        yaw = (_to_float(yaw) + math.pi) % (2 * math.pi) - math.pi
        c = self._lib.catchme_step(ptr, yaw, _to_float(t))
        self.status = int(c.status)
        rate = float(c.yaw_rate)
        if self.as_sent:  # float32 * float32 is exact in float64: one rounding to float32 is the C's product
            rate = math.radians(_F32.unpack(_F32.pack(rate * APP_RAD2DEG))[0])
        return _command()(float(c.vx), float(c.vy), rate)

    def diagnostics(self) -> dict:
        """The last step's status bits, by name (a fresh dict each call)."""
        d = _DIAGNOSTICS.get(self.status)
        if d is None:  # worked out once per status value: the simulator asks every frame
            sensor = ((self.status >> 8) & 7) - 1
            d = _DIAGNOSTICS[self.status] = {
                "status": self.status, "status_flags": tuple(n for b, n in STATUS_FLAGS.items() if self.status & b),
                "state": "focus" if self.status & 1 else "search", "moving_sensor": None if sensor < 0 else sensor,
                "just_detected": bool(self.status & 2)}
        return {**d, "status_flags": list(d["status_flags"])}


class CMpcStepPolicy(CStepPolicy):
    """The C step with the MPC back-end (host build) as a policy, with the
    interface and counters of ``mpc.MpcPolicy``.

    Parameters
    ----------
    settings : MpcSettings, optional
        The MPC's settings (default ``MpcSettings()``); the solver and
        ``catchme_mpc_config.h`` are generated from them.
    variant : {"full", "avoid", "focus"}
    heuristic_settings : HeuristicSettings, optional
        The perception's (default :func:`mpc_heuristic_settings`: as flown,
        on the MPC's perception rows).
    cache_dir : path, optional

    Notes
    -----
    ``fallbacks`` counts the steps whose solve failed (the solver's reset or
    not-optimal flag, or a non-finite x): the heuristic decision's velocity
    flew, with zero yaw rate, as ``MpcPolicy`` does.
    """

    def __init__(self, settings=None, variant="full", heuristic_settings=None, cache_dir=None):
        from catchme.mpc.settings import MpcSettings
        variant = getattr(variant, "value", variant)
        if variant not in MPC_VARIANTS:
            raise ValueError(f"CMpcStepPolicy: variant must be one of {MPC_VARIANTS}, got {variant!r}")
        self.mpc_settings = settings or MpcSettings()
        self.settings = heuristic_settings or mpc_heuristic_settings(self.mpc_settings)
        self.variant = variant
        self.library = build_host(self.settings, variant, cache_dir, mpc=self.mpc_settings)
        self._slot = _acquire(self.library)
        self._lib = self._slot[0]
        self.status = 0
        self.fallbacks = 0
        self.reset()

    def step(self, frames, yaw, t):
        cmd = super().step(frames, yaw, t)
        if self.status & 64:
            self.fallbacks += 1
        return cmd

    @property
    def params(self) -> np.ndarray:
        """The last step's QP parameter vector (``MpcPolicy.params``' layout)."""
        f = self._lib.catchme_mpc_params
        f.restype = _FRAMES
        return np.ctypeslib.as_array(f(), (_n_params(self.mpc_settings),)).astype(float)

    def diagnostics(self) -> dict:
        from catchme.codegen.policy_solver import STATUS_FLAGS as SOLVER_FLAGS
        d = super().diagnostics()
        st = (self.status >> SOLVER_SHIFT) & 0x3F
        d.update({"fallback": bool(self.status & 64), "fallbacks": self.fallbacks, "safety_active": bool(self.status & 128),
                  "solve_status": "solved" if st == 0 else ", ".join(v for k, v in SOLVER_FLAGS.items() if st & k)})
        return d


@functools.lru_cache(maxsize=1)
def _command():
    """``catchme.policy.types.Command``, imported once (not at this module's import)."""
    from catchme.policy.types import Command
    return Command


#: The app's rad/s to deg/s factor, float32 (codegen/c/app/catchme_guard.c ``RAD2DEG``).
APP_RAD2DEG = float(np.float32(57.29577951))
_F32 = struct.Struct("f")


def _to_float(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def paired_outcomes(results_dir, c_policy: str = "thesis-c") -> dict:
    """Per protocol, the runs of ``c_policy`` paired (same protocol, cell and
    seed) with the other policy's of a ``catchme reproduce`` results folder:
    pairs, errored pairs (either run an error), differing outcomes and
    successes among the others (split into Python-only and C-only successes,
    the McNemar counts, and McNemar's exact p), the largest flight-time
    difference (s) and the Wilcoxon signed-rank p of the paired flight times
    (1 when no pair differs). ``python -m catchme.codegen.step DIR [C_POLICY]``
    prints it."""
    import glob

    import pandas as pd
    from scipy.stats import binomtest, wilcoxon
    files = glob.glob(str(Path(results_dir) / "**" / "*.parquet"), recursive=True)
    if not files:
        raise ValueError(f"{results_dir}: no result rows (*.parquet); give a catchme reproduce --out folder")
    df = pd.concat([pd.read_parquet(f) for f in files])
    key = ["protocol", "cell", "seed"]
    j = df[df.policy == c_policy].merge(df[df.policy != c_policy], on=key, suffixes=("_c", "_py"))
    out = {}
    for proto, g0 in j.groupby("protocol"):
        g = g0[(g0.outcome_c != "error") & (g0.outcome_py != "error")]
        diff = g[g.outcome_c != g.outcome_py]
        sc, sp = g.success_c.astype(bool), g.success_py.astype(bool)
        py_only, c_only = int((sp & ~sc).sum()), int((sc & ~sp).sum())
        dt = (g.flight_time_c - g.flight_time_py).to_numpy(float)
        dt = dt[np.isfinite(dt)]
        out[proto] = {"pairs": len(g0), "errored": len(g0) - len(g), "outcome_differs": len(diff),
                      "success_differs": int((sc != sp).sum()), "python_only": py_only, "c_only": c_only,
                      "mcnemar_p": float(binomtest(py_only, py_only + c_only).pvalue) if py_only + c_only else 1.0,
                      "max_flight_time_diff": float(np.abs(dt).max()) if len(dt) else 0.0,
                      "flight_time_p": float(wilcoxon(dt).pvalue) if np.any(dt != 0) else 1.0,
                      "differing": [f"{cell} seed {seed}: {a} (Python) vs {b} (C)" for cell, seed, a, b in
                                    zip(diff.cell, diff.seed, diff.outcome_py, diff.outcome_c)]}
    return out


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys
    print(json.dumps(paired_outcomes(sys.argv[1], *sys.argv[2:3]), indent=1))
