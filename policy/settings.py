"""Every parameter of the heuristic, grouped by the stage it belongs to.

``HeuristicSettings`` composes ten frozen parts, one per stage of thesis
chapter 4, in the manner of ``MpcSettings``:

==================  ==========================================================
``inputs``          which readings are valid (``catchme.policy.frames.sanitize``)
``clustering``      flood fill, centre, size gate and wall tests (thesis 4.1)
``detector``        the moving-object detector's queue and speed (thesis 4.2)
``machine``         the SEARCH/FOCUS state machine (thesis Figure 4.1)
``focus``           the focus yaw PID (thesis 4.3)
``histogram``       column PoC, polar segments and smoothing (thesis 4.4)
``decision``        maximum / minimum features, activation, opposite rule
``regularisation``  keeping the previous direction
``velocity``        speed levels and the flight direction of a segment
``limits``          the bounds on the command (the output guard)
==================  ==========================================================

plus ``single_precision``, which every stage reads (float32 arithmetic as on
the STM32F405). Each part validates itself; an error names the field, e.g.
``HeuristicSettings.focus.kp: must be finite, got inf``.

Values the thesis states are marked *thesis*; values it leaves open are marked
*choice* with the reason for the default (thesis-notes section 2 asks for each
open parameter to be named here). The defaults are the reading of the
thesis's prose; :data:`AS_FLOWN_PERCEPTION` and :data:`AS_FLOWN_DECISION` set
the C app's values (c-app/ of the author's code; file and name on each line),
:data:`AS_PYTHON_CONTROLLER` the Python controller's. Fields marked *bug*
reproduce a behaviour-changing bug of the C app (docs/perception.md audit
table).

Overriding fields: ``replace`` (and each preset) takes a part name with a
dict of its fields, a whole part, or ``single_precision``::

    s = HeuristicSettings.as_flown(focus={"kp": 6.0}, machine={"search_yaw_rate": 0.5})
    s = s.replace(histogram={"rows": (0, 1, 2, 3, 4, 5, 6)})
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, fields
from typing import ClassVar

from catchme.policy.parts import Grouped


class SpeedEstimate(enum.Enum):
    """How a full queue of positions becomes a speed (thesis 4.2)."""

    CONSECUTIVE = "consecutive"  # mean step between consecutive entries / frame interval
    NET = "net"  # first-to-last displacement / time span


class DetectorKind(enum.Enum):
    """What the moving-object detector queues (thesis 4.2; docs/perception.md)."""

    PLANAR_QUEUE = "planar"  # world-frame positions, a speed over the queue (the prose)
    RANGE_QUEUE = "range"  # the closest distance only, pairs two entries apart (c-app)


class FocusExit(enum.Enum):
    """When FOCUS falls back to SEARCH."""

    LOST_FRAMES = "lost"  # lost_frames consecutive frames without the object
    QUIET_FRAMES = "quiet"  # quiet_frames cumulative frames without avoidance (c-app)


class CenterRule(enum.Enum):
    """Which columns (rows) bound a cluster's centre (eq. 4.1)."""

    SPAN = "span"  # first to last column with center_min_zones zones; else any zone
    FIRST_RUN = "first_run"  # first contiguous run of such columns; none: 0..7 (c-app)


class AngledWallTest(enum.Enum):
    """How a cluster whose closest zone is in an edge column is found to be a wall."""

    THIRD_ZONE = "third_zone"  # eq. 4.5-4.7 on the seed row's first three zones
    EDGE_COLUMNS = "edge_columns"  # c-app: uniform edge columns, break rows that agree


class SegmentCombine(enum.Enum):
    """How the columns that fall in one polar segment combine into its PoC."""

    MAX = "max"  # the larger PoC counts (the prose reading)
    RUNNING_MEAN = "running_mean"  # each new column averages with the value so far (c-app)


class SmoothingKind(enum.Enum):
    """The smoothing of the polar PoC array (thesis Fig. 4.10)."""

    MEAN_WITH_MAX = "mean_with_max"  # (x + max over a centred window) / 2 (the prose)
    C_APP = "c_app"  # (x + 2 max over k-reach..k+reach-1) / 3, blind left out
    PYTHON_CONTROLLER = "python_controller"  # as C_APP; an all-zero window marks the segment blind


class MinRule(enum.Enum):
    """Which segment is "the most open" (the minimum-PoC feature)."""

    OPPOSITE_THREAT = "opposite_threat"  # blind count as blind_poc; ties: nearest opposite the threat
    C_APP = "c_app"  # seen segments only, first of ties, segment 0 at 1.0 when none is below 1
    # (the Python controller's "blind count as 1, first of ties" picks the same
    # segment whenever PoC <= 1 and segment 0 is seen, as in both its geometries)


class RegularisationRule(enum.Enum):
    """When the previous direction is kept instead of the new minimum."""

    MARGIN = "margin"  # PoC(previous) - min <= regularisation.margin (the prose reading)
    TABLE = "table"  # |PoC(previous) - min| < a threshold looked up by min and max (c-app)


class RegularisationMemory(enum.Enum):
    """What the regularisation remembers from frame to frame."""

    FLOWN = "flown"  # the segment flown; forgotten on a hover frame and outside avoidance
    EVERY_FRAME = "every_frame"  # c-app: every frame's regularised minimum, quiet frames included
    AFTER_ACTIVE = "after_active"  # python-controller: remembered always, applied after an active frame


#: Settings of the C app as flown that differ from the prose reading, by part:
#: part -> {field -> value}, each with its source (file and name) in a comment.
#: Inputs, clustering, gating, detector, the SEARCH/FOCUS machine and the focus PID:
AS_FLOWN_PERCEPTION: dict = {
    "inputs": {
        "zero_is_valid": True,  # test_tof.c appMain: only status not 5/9 (or no target) is -1
        "max_range": 32.767,  # test_tof.c appMain: every valid-status reading is kept, up to the driver's int16 mm
    },
    # Clustering: c-app/objects.c label_nearest_object, recursive_cluster; helper.c minimum.
    # Gating: objects.c objects_main (ObjectSize>4 && ObjectSize<55), getCenter (sum>2).
    "clustering": {
        "row_wrap": True,  # objects.c recursive_cluster: neighbours idx +-1 cross row ends
        "invalid_distance": 3.0,  # helper.c minimum(remove=true): -1 -> 3 in the copy
        "seed_cap": 3.0,  # helper.c minimum: min starts at 3, argmin at 32
        "size_min": 5,
        "size_max": 54,
        "center_min_zones": 3,  # objects.c getCenter: sum > 2
        "center_rule": CenterRule.FIRST_RUN,  # objects.c getCenter: break at the first thin column
        "angled_wall_test": AngledWallTest.EDGE_COLUMNS,  # objects.c detect_wall, check_edge
        "angled_wall_column_offset": 0.05,  # App_defines.h COLUMN_OFFSET
        "angled_wall_skip_third_column": True,  # objects.c check_third_Col: isWall = true at the end
    },
    # Detector: mapping.c mapObjectMovement, findMovingObject; queue_drone.c.
    "detector": {
        "kind": DetectorKind.RANGE_QUEUE,
        "queue_length": 20,  # queue_drone.h D_QUEUE_SIZE
        "range_pair_gap": 2,  # queue_drone.c mean_Speed_Between_Objects: x1 = a[i], x2 = a[i+2]
        "range_pair_max": 0.5,  # queue_drone.c mean_Speed_Between_Objects: dist < 0.5f
        "range_period": 0.05,  # queue_drone.c mean_Speed_Between_Objects: (D_QUEUE_SIZE-1)*0.05f
        "speed_threshold": 1.5,  # App_defines.h MOVING_OBJECT_DISTANCE_THRESHOLD
        "range_padding": 9,  # App_defines.h WALL_PUNISH (mapping.c: non-object frames)
        "priority": (0, 1, 2, 3),  # mapping.c: sensors right, back, left, front; last wins
    },
    # SEARCH/FOCUS: avoidance.c closest_area_avoidance (AbortCounter); focus.c yaw_controller.
    "machine": {
        "focus_exit": FocusExit.QUIET_FRAMES,
        "quiet_frames": 200,  # App_defines.h ABORT_COUNTER_LIMIT
        "focus_gated": False,  # focus.c yaw_controller: any object cluster drives the PID
    },
    # Focus PID: test_tof.c set_default_FocusData (k, kd, ki); focus.c PID_Controller.
    "focus": {
        "kp": 5.0,
        "ki": 0.3,
        "kd": 1.0,
        # focus.c PID_Controller: err per CenterCol 0..7 (in deg; the PID's output is deg/s)
        "error_table": tuple(math.radians(e) for e in (4.0, 2.5, 1.0, 0.0, 0.0, -1.0, -2.5, -4.0)),
        "yaw_limit": math.radians(80.0),  # focus.c PID_Controller: clamp +-80
        "integral_reset_columns": (3, 4),  # focus.c PID_Controller: integralErr = 0
        "anti_windup": False,  # focus.c PID_Controller: none
        "stale_last_error": True,  # focus.c PID_Controller: lastErr is never written
        "pid_persists": True,  # focus.c: timestamp and integral never reset between FOCUS
        "skip_first": True,  # focus.c PID_Controller: no output while the timestamp is 0
    },
    "single_precision": True,  # float arithmetic of the STM32F405 (objects.c, queue_drone.c)
}
#: PoC histogram, smoothing, decision, regularisation and velocity:
AS_FLOWN_DECISION: dict = {
    # Column PoC: c-app/avoidance.c fill_sensor_data; helper.c distance2PoC4/9,
    # count_negatives, calculate_mean_and_min.
    # Segments: fill_sensor_data; helper.c columnInDegree; App_defines.h SECTOR_ANGLE.
    # Smoothing: avoidance.c smooth_array; App_defines.h SMOOTHING; helper.c maximum.
    "histogram": {
        "over_driver_rows": True,  # fill_sensor_data: array = matrix[j*COLUMN_LENGTH..], a driver row
        "min_weight": 0.9,  # fill_sensor_data: 0.9*minPoC + 0.1*meanPoC
        "mean_weight": 0.1,
        "moving_scale": 1 / 0.111111,  # distance2PoC9: -0.111111 * d^2 + 1 + 0.05
        "moving_offset": 0.05,
        "moving_range": 2.5,  # distance2PoC9: distance <= 2.5
        "range_inclusive": True,  # distance2PoC4/9: distance <= 2 / <= 2.5
        "column_min_valid": 2,  # fill_sensor_data: numberOfInvalid < 7
        "column_default_poc": 0.4,  # App_defines.h DEFAULT_POC_VALUE
        "column_angles_deg": (22.0, 16.0, 10.0, 3.0, -3.0, -10.0, -16.0, -22.0),  # helper.c columnInDegree
        "sector_integer_width": True,  # SECTOR_ANGLE (360/NR_OF_AREAS) = 11 in int arithmetic
        "segment_combine": SegmentCombine.RUNNING_MEAN,  # fill_sensor_data: (previousValue+PoCValue)/2
        "smoothing_kind": SmoothingKind.C_APP,
        "smoothing_reach": 4,  # App_defines.h SMOOTHING
    },
    # Decision: avoidance.c PoC, closest_area_avoidance; helper.c min_max.
    "decision": {
        "min_rule": MinRule.C_APP,  # helper.c min_max: min starts at 1, argmin at 0, skips -1
        "threshold": 0.8,  # closest_area_avoidance: highestPoC > 0.8
        "activation_min_below": 0.98,  # closest_area_avoidance: smallestPoC < 0.98
        "opposite_below": 0.7,  # avoidance.c PoC: PoC[opposite] < 0.7 -> widestArea = opposite
        "opposite_assumed_poc": 0.4,  # avoidance.c PoC: smallestPoC = 0.4
    },
    # Regularisation: avoidance.c regularization; closest_area_avoidance, avoidance_main (areaInit).
    "regularisation": {
        "rule": RegularisationRule.TABLE,
        # (bound, threshold): the first with min < bound; the C's last test is "<= 1".
        "table": ((0.7, 0.35), (0.8, 0.3), (0.95, 0.21), (0.98, 0.1), (math.nextafter(1.0, 2.0), 0.075)),
        "default": 0.6,  # regularization: double threshold = 0.6
        "low_max_below": 0.87,  # regularization: highestPoC < 0.87 -> 0.35
        "low_max_threshold": 0.35,
        "memory": RegularisationMemory.EVERY_FRAME,  # lastWidestArea, areaInit
    },
    # Speed: closest_area_avoidance; App_defines.h DEFAULT_*SPEED; helper.c convert_area_in_degree.
    "velocity": {
        "escape_speed": 0.8,  # DEFAULT_MAX_SPEED
        "mild_speed": 0.6,  # DEFAULT_SPEED when highestPoC < 0.8 (dead code behind the 0.8 activation)
        "mild_below": 0.8,
        "crowded_speed": 0.3,  # DEFAULT_CLOSE_SPEED when smallestPoC > 0.85
        "crowded_above": 0.85,
        "zero_below": 0.1,  # closest_area_avoidance: fabsf(Speed) < 0.1f -> 0
        "direction_previous_centre": True,  # convert_area_in_degree: 11.25*area - 5.625
        "direction_c_degrees": True,  # convert_area_in_degree: (int); helper.c Convert: pi = 3.14159
    },
}
#: The Python controller's decision, histogram and speeds
#: (python-controller/basicAvoidance.py, helper.py), applied on top of
#: :data:`AS_FLOWN_DECISION` by :meth:`HeuristicSettings.as_python_controller`;
#: it logged shared/data/thesis-flights/logs PoCStorage.csv and Velocity.csv.
AS_PYTHON_CONTROLLER: dict = {
    "histogram": {
        # fillSensorData: matrix[:, col] of display_matrix[i, j] = driver zone 8 i + j: a true column
        "over_driver_rows": False,
        "moving_scale": 9.0,  # helper.py distance2PoC9: -(1/9) d^2 + 1 + 0.15 for d <= 2
        "moving_offset": 0.15,
        "moving_range": 2.0,
        # helper.py convertColInDegree: atan((7 - 2 col) / 7 * 0.414) in degrees
        "column_angles_deg": tuple(math.degrees(math.atan((7 - 2 * c) / 7 * 0.414)) for c in range(8)),
        "sector_integer_width": False,  # fillSensorData: int(colAngle / 11.25)
        "smoothing_kind": SmoothingKind.PYTHON_CONTROLLER,  # basicAvoidance.py smoothArray
        "smoothing_reach": 6,  # smoothArray(PoC, smoothing=6)
    },
    "single_precision": False,  # numpy float64 arithmetic on the decision side
    "decision": {
        "threshold": 0.7,  # closestAreaAvoidance: closestValue > 0.7
        "opposite_below": None,  # PoC(): oppositeDirectionPoC = 0.6; "if < 0.6" never holds
    },
    "regularisation": {
        # helper.py smoothValue: thresholds by farestValue, 4 when it is 1 (always keep)
        "table": ((0.6, 0.3), (0.7, 0.25), (0.8, 0.25), (0.9, 0.225), (0.95, 0.2), (0.98, 0.125), (1.0, 0.1)),
        "default": 4.0,
        "memory": RegularisationMemory.AFTER_ACTIVE,  # areaInit, lastWidestArea
    },
    "velocity": {
        "direction_c_degrees": False,  # convertAreaInDegree: 11.25*area - 5.625, math.radians
    },
}


class _Part:
    """Shared validation of a settings part: lists become tuples, every float
    is finite, every enum field holds its enum, then the part's ``_check``."""

    _where: ClassVar[str] = "HeuristicSettings"
    _enums: ClassVar[dict] = {}

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, list):  # from JSON or a dict of overrides
                v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
                object.__setattr__(self, f.name, v)
            if isinstance(v, float) and not math.isfinite(v):
                self._fail(f.name, "must be finite")
        for name, kind in self._enums.items():
            if not isinstance(getattr(self, name), kind):
                self._fail(name, f"must be a {kind.__name__}")
        self._check()

    def _check(self) -> None:
        pass

    def _fail(self, name: str, why: str):
        raise ValueError(f"{self._where}.{name}: {why}, got {getattr(self, name)!r}")

    def _positive(self, *names: str) -> None:
        for name in names:
            if not getattr(self, name) > 0:
                self._fail(name, "must be positive")

    def _optional_positive(self, *names: str) -> None:
        for name in names:
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                self._fail(name, "must be None or a positive finite number")


@dataclass(frozen=True)
class InputSettings(_Part):
    """Which readings are valid (``catchme.policy.frames.sanitize``).

    Attributes
    ----------
    max_range : float
        *choice*, 4.0 m. Readings beyond it are invalid. The VL53L5CX reaches at
        most about 3.5-4 m on a white target in the dark; anything larger is junk.
        C: 32.767 m, every valid-status reading is kept (the driver's int16 mm).
    zero_is_valid : bool
        False: a reading of 0 m is invalid. C: True, the app marks invalid
        only zones without a target or with a status other than 5 and 9, so a
        0 mm reading (the real recordings hold some) is a valid 0 m.
    """

    _where: ClassVar[str] = "HeuristicSettings.inputs"

    max_range: float = 4.0
    zero_is_valid: bool = False

    def _check(self) -> None:
        self._positive("max_range")


@dataclass(frozen=True)
class ClusteringSettings(_Part):
    """Flood fill, the cluster's centre, the size gate and the wall tests
    (thesis 4.1; ``catchme.policy.clustering``, ``catchme.policy.edge_wall``).

    Attributes
    ----------
    margin : float
        *choice*, 0.3 m (thesis-notes). Flood fill joins a 4-neighbour whose
        distance is below ``closest + margin``. The thesis's Figure 4.2
        person at 0.7 m has its body within a few decimetres; 0.3 m keeps a
        person and a wall 0.5 m behind it apart.
    row_wrap : bool
        *bug*, False. The C fill steps to index +-1, so the last zone of a row
        neighbours the first zone of the next row.
    invalid_distance : float or None
        None: invalid zones never join. C: 3.0, the value the C's copy of the
        frame gives them, so they join when ``closest + margin > 3``.
    seed_cap : float or None
        None: the closest valid zone seeds. C: 3.0, only a zone closer than
        this seeds; without one the seed is zone 32 (row 4, column 0) at 3 m.
    center_min_zones : int
        *thesis*, 2. A column (row) bounds the cluster's centre only if it holds
        at least this many cluster zones (eq. 4.1). C: 3.
    center_rule : CenterRule
        ``SPAN``: the first to the last column (row) holding at least
        ``center_min_zones`` zones, any zone if none does. ``FIRST_RUN`` (C
        and the Python controller): the first contiguous run of such columns;
        none gives columns 0..7, centre 3.
    wall_fraction : float
        *thesis*, 0.9. A cluster of more than this fraction of the 64 zones is a wall.
    size_min, size_max : int
        1 and 64 (no gate). A cluster of fewer zones is ``SMALL``, of more a
        ``WALL``; only clusters in between can be objects. C: 5 and 54.
    angled_wall_test : AngledWallTest
        ``THIRD_ZONE``: eq. 4.5-4.7 on the seed row. ``EDGE_COLUMNS`` (C):
        with the closest zone in column 0 or 7, the left edge (columns 0, 1,
        2), then the right edge (7, 6, 5): the first column is uniform
        (within ``angled_wall_column_offset`` of its bottom zone) from the
        bottom to a break row, the second column breaks within one row of it,
        the two bottom readings give an approach angle and the third column,
        read against the predicted distance, breaks within one row too.
    angled_wall_tolerance : float
        *choice*, 0.1 (relative). The measured third-column distance matches the
        angled-wall prediction of eq. 4.7 if ``|d3 - d3_pred| <= tol * d3_pred``.
        The thesis gives no tolerance; 10 % is about the datasheet accuracy.
    angled_wall_column_offset : float
        0.05 m (App_defines.h COLUMN_OFFSET): uniformity tolerance of
        ``EDGE_COLUMNS``.
    angled_wall_skip_third_column : bool
        *bug*, False. check_third_Col ends with ``isWall = true``: two
        uniform edge columns with a valid approach angle make a wall whatever
        the third column reads.
    ranges_are_depth : bool
        *choice*, False. If True, readings are perpendicular depths and the
        angled-wall test first converts them to slant ranges by dividing by the
        column's cosine. The thesis's equations assume slant ranges, so the
        faithful default is False.
    """

    _where: ClassVar[str] = "HeuristicSettings.clustering"
    _enums: ClassVar[dict] = {"center_rule": CenterRule, "angled_wall_test": AngledWallTest}

    margin: float = 0.3
    row_wrap: bool = False
    invalid_distance: float | None = None
    seed_cap: float | None = None
    center_min_zones: int = 2
    center_rule: CenterRule = CenterRule.SPAN
    wall_fraction: float = 0.9
    size_min: int = 1
    size_max: int = 64
    angled_wall_test: AngledWallTest = AngledWallTest.THIRD_ZONE
    angled_wall_tolerance: float = 0.1
    angled_wall_column_offset: float = 0.05
    angled_wall_skip_third_column: bool = False
    ranges_are_depth: bool = False

    def _check(self) -> None:
        if not 1 <= self.size_min <= self.size_max <= 64:
            self._fail("size_max", "need 1 <= size_min <= size_max <= 64")
        self._positive("angled_wall_column_offset")
        self._optional_positive("invalid_distance", "seed_cap")


@dataclass(frozen=True)
class DetectorSettings(_Part):
    """The moving-object detector (thesis 4.2; ``catchme.policy.moving``,
    ``catchme.policy.detector``).

    Attributes
    ----------
    kind : DetectorKind
        ``PLANAR_QUEUE``: world-frame positions (``queue_length`` entries,
        ``speed_estimate``). ``RANGE_QUEUE`` (C): the closest distance
        of each object frame; when full, the sum of ``|q[k] - q[k + gap]|``
        (circular, pairs of at least ``range_pair_max`` dropped) over
        ``(queue_length - 1) * range_period`` is compared with
        ``speed_threshold``.
    queue_length : int
        *choice*, 5 (thesis-notes). Length of each sensor's queue of world-frame
        object positions. At 15 Hz five entries span 0.27 s. C: 20 (D_QUEUE_SIZE).
    speed_threshold : float
        *choice*, 0.5 m/s (thesis-notes). Mean speed over the full queue above
        which the sensor becomes the moving-object sensor. C: 1.5.
    speed_estimate : SpeedEstimate
        *choice*, see docs/perception.md. The thesis: "the mean distance between
        the stored objects is calculated and combined with the frame rate".
        ``CONSECUTIVE`` reads it as the mean step between consecutive entries;
        ``NET`` as the displacement over the queue. A centre column flickering
        by one column while the drone rotates adds to every consecutive step but
        cancels in the net displacement.
    max_step : float
        *choice*, 1.0 m. Consecutive queue entries further apart than this are not
        the same object (a person walks under 0.2 m a frame); the queue restarts.
        The thesis does not say; without it a cluster jumping between two objects
        reads as a fast mover.
    range_pair_gap, range_pair_max, range_period : int, float, float
        2, 0.5 m, 0.05 s (queue_drone.c mean_Speed_Between_Objects).
    range_padding : int
        9 (WALL_PUNISH). ``RANGE_QUEUE``: a frame without an object appends
        the last entry this many times (a non-empty queue only).
    priority : tuple of int or None
        None: among sensors detecting at once the closest object wins. A
        tuple lists sensors by precedence; C: (0, 1, 2, 3), front first (the
        C loops right, back, left, front and the last detection stands).
    """

    _where: ClassVar[str] = "HeuristicSettings.detector"
    _enums: ClassVar[dict] = {"kind": DetectorKind, "speed_estimate": SpeedEstimate}

    kind: DetectorKind = DetectorKind.PLANAR_QUEUE
    queue_length: int = 5
    speed_threshold: float = 0.5
    speed_estimate: SpeedEstimate = SpeedEstimate.NET
    max_step: float = 1.0
    range_pair_gap: int = 2
    range_pair_max: float = 0.5
    range_period: float = 0.05
    range_padding: int = 9
    priority: tuple[int, ...] | None = None

    def _check(self) -> None:
        self._positive("queue_length")
        if self.queue_length < 2:
            self._fail("queue_length", "needs at least 2 entries for a speed")
        if not 1 <= self.range_pair_gap < self.queue_length:
            self._fail("range_pair_gap", "must be in 1..queue_length-1")
        self._positive("range_pair_max", "range_period")
        if self.range_padding < 0:
            self._fail("range_padding", "must be >= 0")
        if self.priority is not None and sorted(self.priority) != [0, 1, 2, 3]:
            self._fail("priority", "must be None or an order of the sensors 0, 1, 2, 3")


@dataclass(frozen=True)
class MachineSettings(_Part):
    """The SEARCH/FOCUS state machine (thesis Figure 4.1; ``catchme.policy.perception``).

    Attributes
    ----------
    search_yaw_rate : float
        *thesis*, 25 deg/s (in rad/s). Constant rotation in SEARCH.
    lost_frames : int
        *choice*, 10 (thesis-notes). FOCUS falls back to SEARCH after this many
        frames (0.67 s at 15 Hz) without the object in the moving-object sensor.
        While lost, the focus keeps its last yaw-rate output (*choice*: the
        object most likely left the view the way it was going).
    focus_exit : FocusExit
        ``LOST_FRAMES``: after ``lost_frames`` frames without the object.
        ``QUIET_FRAMES`` (C): the decision stage runs in FOCUS in every
        variant; after ``quiet_frames`` frames in which it does not
        avoid (cumulative, never reset by avoiding frames), the next such
        frame returns to SEARCH. Losing the object does not end FOCUS.
    quiet_frames : int
        200 (App_defines.h ABORT_COUNTER_LIMIT).
    focus_gate : float
        *choice*, 1.0 m. In FOCUS, an object cluster whose distance differs from
        the last focused distance by more than this is not the object.
    focus_gated : bool
        True: in FOCUS only an object within ``focus_gate`` of the last
        focused distance counts. C: False, any object cluster.
    avoid_in_search : bool
        *choice*, False. thesis-notes: SEARCH hovers and rotates; basic avoidance
        sets vx, vy in FOCUS (and alone in the avoidance-only variant).
    """

    _where: ClassVar[str] = "HeuristicSettings.machine"
    _enums: ClassVar[dict] = {"focus_exit": FocusExit}

    search_yaw_rate: float = math.radians(25.0)
    lost_frames: int = 10
    focus_exit: FocusExit = FocusExit.LOST_FRAMES
    quiet_frames: int = 200
    focus_gate: float = 1.0
    focus_gated: bool = True
    avoid_in_search: bool = False

    def _check(self) -> None:
        self._positive("lost_frames")
        if self.quiet_frames < 0:
            self._fail("quiet_frames", "must be >= 0")


@dataclass(frozen=True)
class FocusSettings(_Part):
    """The focus yaw PID (thesis 4.3; ``catchme.policy.focus``).

    Attributes
    ----------
    kp, ki, kd : float
        *choice*, 4.0 1/s, 0.0 1/s^2, 0.1. Yaw-rate PID on the object's angular
        offset from the sensor's centre (rad -> rad/s). The thesis gives no
        gains. kp 4 turns a 20 deg offset into 80 deg/s, enough to follow a person
        circling at 1-2 m at 2 m/s (60-115 deg/s) within a few frames; no
        integral term, since the offset is already the integral of the yaw rate.
        C: 5, 0.3, 1 (test_tof.c set_default_FocusData).
    deadband_columns : tuple of int
        *thesis*, (3, 4). The centre columns: with the object's centre there the
        focus has converged and the error is zero (thesis section 4.3).
    error_table : tuple of float or None
        None: the error is the centre column's angle (0 in the dead band).
        Else the error per centre column 0..7 (rad); C: 4, 2.5, 1, 0, 0, -1,
        -2.5, -4, in degrees, since its PID outputs deg/s.
    yaw_limit : float or None
        None: ``limits.max_yaw_rate``. C: 80 deg/s, the PID's clamp.
    integral_reset_columns : tuple of int
        (): no reset. C: (3, 4), the integral is zeroed there.
    anti_windup : bool
        True: a saturated step is not integrated. C: False.
    stale_last_error : bool
        *bug*, False. The C's D term differences against ``lastErr``, which
        is never written: D = kd err / dt.
    pid_persists : bool
        *bug*, False. The C never resets the PID's timestamp and integral:
        the first step of a later FOCUS integrates the error over the whole
        time since the previous FOCUS ended.
    skip_first : bool
        False. C: True, the first PID step ever only stores its timestamp
        (the yaw rate stays at the 0 set on detection).
    """

    _where: ClassVar[str] = "HeuristicSettings.focus"

    kp: float = 4.0
    ki: float = 0.0
    kd: float = 0.1
    deadband_columns: tuple[int, ...] = (3, 4)
    error_table: tuple[float, ...] | None = None
    yaw_limit: float | None = None
    integral_reset_columns: tuple[int, ...] = ()
    anti_windup: bool = True
    stale_last_error: bool = False
    pid_persists: bool = False
    skip_first: bool = False

    def _check(self) -> None:
        self._optional_positive("yaw_limit")
        t = self.error_table
        if t is not None and (len(t) != 8 or not all(math.isfinite(x) for x in t)):
            self._fail("error_table", "must be None or 8 finite errors (rad), one per column")
        if not set(self.integral_reset_columns) <= set(range(8)):
            self._fail("integral_reset_columns", "columns must be in 0..7")


@dataclass(frozen=True)
class HistogramSettings(_Part):
    """Column statistics, column PoC, polar segments and smoothing (thesis
    4.4; ``catchme.policy.avoidance``, ``catchme.policy.poc_histogram``).

    Attributes
    ----------
    rows : tuple of int
        *choice*, all rows 0-7. Rows whose zones enter the column min and mean;
        the thesis uses every valid zone. Dropping the bottom row ignores the
        floor at low hover heights.
    over_driver_rows : bool
        *bug*, False. The C's per-"column" PoC takes the eight consecutive
        driver zones ``8 j .. 8 j + 7``, which are driver row ``j``
        (docs/recordings.md), and places them at column ``j``'s angle.
    min_weight : float
        *thesis*, 0.8. Column PoC = 0.8 PoC(min) + 0.2 PoC(mean). C: 0.9.
    mean_weight : float or None
        None: ``1 - min_weight``. C: 0.1, written out (``1 - 0.9`` is
        not 0.1 in binary).
    moving_scale, moving_range : float
        *thesis*, 9 m^2 and 2.5 m (eq. 4.10): ``1 - d^2/9`` for ``|d| < 2.5``.
    moving_offset : float
        0. Added to the moving-object curve, which is then capped at 1: C
        0.05 (``1.05 - d^2/9``, 1 up to 0.67 m), Python controller 0.15.
    static_scale, static_range : float
        *thesis*, 4 m^2 and 2.0 m (eq. 4.12): ``1 - d^2/4`` for ``|d| < 2``.
    range_inclusive : bool
        False: a curve is 0 from its range on. C: ``d <= range`` is inside.
    column_min_valid, column_default_poc : int, float
        1 and 0: a column with no valid zone has PoC 0. C: a column with
        fewer than 2 valid zones (7 or 8 of them -1) gets PoC 0.4
        (DEFAULT_POC_VALUE), whatever the one zone reads.
    column_angles_deg : tuple of float or None
        None: column ``j`` looks at ``(3.5 - j) 5.625`` deg and the segment
        edges lie on the field-of-view borders (module docstring of
        policy/avoidance.py). A tuple: the column azimuths within a sensor
        (deg); the column's body angle ``sensor + alpha`` (wrapped to
        [0, 360)) divided by the sector width and truncated is its segment,
        31 at most. C: 22, 16, 10, 3, -3, -10, -16, -22 (each sensor then
        fills five segments: front 30-2, left 6-10, back 14-18, right 22-26,
        twelve blind).
    sector_integer_width : bool
        *bug*, False (11.25 deg). C: SECTOR_ANGLE is ``360/32`` in integer
        arithmetic, 11 deg; angles from 352 deg on clamp to segment 31.
    segment_combine : SegmentCombine
        ``MAX``: the larger column PoC counts. ``RUNNING_MEAN`` (C, Python
        controller): in column order each new column averages with the value
        so far, ``((a + b)/2 + c)/2`` for three.
    blind_poc : float
        *thesis*, 1.0. PoC of the blind segments between sensors.
    smoothing_kind : SmoothingKind
        ``MEAN_WITH_MAX`` uses ``smoothing_window``. ``C_APP``: each seen
        segment becomes ``(x + 2 m)/3``, ``m`` the maximum of the unsmoothed
        seen segments ``k - reach .. k + reach - 1`` (circular; 4 before, 3
        after for reach 4) and 0; blind segments stay blind.
        ``PYTHON_CONTROLLER``: the same with reach 6, but a segment whose
        window holds only zeros becomes blind (-1 in its logs).
    smoothing_window : int
        *thesis*, 5 (Figure 4.10).
    smoothing_reach : int
        4 (App_defines.h SMOOTHING); the Python controller 6.
    blind_in_smoothing : bool
        *choice*, False. Taken literally, a blind segment (PoC 1) in the window
        raises every sensor segment to at least 0.5 and pins the maximum at 1.
        Blind segments keep their value 1 (so they are never a flight direction)
        but do not enter the neighbours' window maximum.
    """

    _where: ClassVar[str] = "HeuristicSettings.histogram"
    _enums: ClassVar[dict] = {"segment_combine": SegmentCombine, "smoothing_kind": SmoothingKind}

    rows: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7)
    over_driver_rows: bool = False
    min_weight: float = 0.8
    mean_weight: float | None = None
    moving_scale: float = 9.0
    moving_range: float = 2.5
    moving_offset: float = 0.0
    static_scale: float = 4.0
    static_range: float = 2.0
    range_inclusive: bool = False
    column_min_valid: int = 1
    column_default_poc: float = 0.0
    column_angles_deg: tuple[float, ...] | None = None
    sector_integer_width: bool = False
    segment_combine: SegmentCombine = SegmentCombine.MAX
    blind_poc: float = 1.0
    smoothing_kind: SmoothingKind = SmoothingKind.MEAN_WITH_MAX
    smoothing_window: int = 5
    smoothing_reach: int = 4
    blind_in_smoothing: bool = False

    def _check(self) -> None:
        self._positive("smoothing_window", "moving_scale", "static_scale")
        if self.smoothing_window % 2 != 1:
            self._fail("smoothing_window", "must be odd")
        if not 0.0 <= self.min_weight <= 1.0:
            self._fail("min_weight", "must be in [0, 1]")
        if self.mean_weight is not None and not 0.0 <= self.mean_weight <= 1.0:
            self._fail("mean_weight", "must be None or in [0, 1]")
        if not set(self.rows) <= set(range(8)) or not self.rows:
            self._fail("rows", "rows must be in 0..7")
        if not 0 <= self.column_min_valid <= 8:
            self._fail("column_min_valid", "must be in 0..8")
        a = self.column_angles_deg
        if a is not None and (len(a) != 8 or not all(math.isfinite(x) and abs(x) < 45 for x in a)):
            self._fail("column_angles_deg", "must be None or 8 finite column azimuths within +-45 deg")
        if not 1 <= self.smoothing_reach <= 16:
            self._fail("smoothing_reach", "must be in 1..16")


@dataclass(frozen=True)
class DecisionSettings(_Part):
    """The features of the smoothed PoC array and the activation (thesis 4.4;
    ``catchme.policy.decision``).

    Attributes
    ----------
    blind_in_max : bool
        *choice*, False. The maximum-PoC feature (nearest object) is taken over
        seen segments only; with blind segments in it the drone would always
        think an object is touching it.
    min_rule : MinRule
        Which segment is the most open; see :class:`MinRule`.
    threshold : float
        *choice*, 0.5. If the maximum PoC exceeds it, fly toward the minimum-PoC
        segment. 0.5 is a static obstacle at 1.41 m or the moving object at
        2.12 m: about 1 s of warning against a person at 1.5-2 m/s. C: 0.8,
        Python controller 0.7.
    activation_min_below : float or None
        None: avoid whenever the maximum exceeds ``threshold``. C: 0.98,
        avoid only if also the minimum (after the opposite rule) is below it.
    opposite_below, opposite_assumed_poc : float or None, float
        None: no opposite rule. C: 0.7 and 0.4. If the smoothed PoC of the
        segment opposite the maximum (``argmax + 16``; blind counts as -1,
        so below) is below ``opposite_below``, that segment is the minimum
        and the minimum PoC is taken as ``opposite_assumed_poc`` for the
        activation, the speed and the regularisation.
    """

    _where: ClassVar[str] = "HeuristicSettings.decision"
    _enums: ClassVar[dict] = {"min_rule": MinRule}

    blind_in_max: bool = False
    min_rule: MinRule = MinRule.OPPOSITE_THREAT
    threshold: float = 0.5
    activation_min_below: float | None = None
    opposite_below: float | None = None
    opposite_assumed_poc: float = 0.4


@dataclass(frozen=True)
class RegularisationSettings(_Part):
    """Keeping the previous direction instead of the new minimum (thesis 4.4;
    ``catchme.policy.decision``).

    Attributes
    ----------
    rule : RegularisationRule
        ``MARGIN`` uses ``margin``. ``TABLE``: keep the previous segment if
        ``|PoC(previous) - min| < threshold``, the threshold of the first
        ``(bound, threshold)`` of ``table`` with ``min < bound``, else
        ``default``; ``low_max_threshold`` when the maximum is below
        ``low_max_below``.
    margin : float
        *choice*, 0.1. Keep the previous direction unless the new minimum's PoC
        is lower than the previous direction's current PoC by more than this.
    table, default : tuple, float
        C: (0.7, 0.35), (0.8, 0.3), (0.95, 0.21), (0.98, 0.1), (<= 1, 0.075);
        0.6. Python controller: (0.6, 0.3), (0.7, 0.25), (0.8, 0.25),
        (0.9, 0.225), (0.95, 0.2), (0.98, 0.125), (1, 0.1); 4.
    low_max_below, low_max_threshold : float or None, float
        None; C and Python controller: 0.87 and 0.35.
    memory : RegularisationMemory
        ``FLOWN``: the previous segment is the one flown last frame (none
        after a hover frame). ``EVERY_FRAME`` (C): every frame's regularised
        minimum is remembered, quiet frames and SEARCH included; only the
        very first frame is not regularised (the memory starts at segment 0).
        ``AFTER_ACTIVE`` (Python controller): remembered likewise, but
        applied only in a frame that follows an avoiding frame.
    """

    _where: ClassVar[str] = "HeuristicSettings.regularisation"
    _enums: ClassVar[dict] = {"rule": RegularisationRule, "memory": RegularisationMemory}

    rule: RegularisationRule = RegularisationRule.MARGIN
    margin: float = 0.1
    table: tuple[tuple[float, float], ...] = ()
    default: float = 0.6
    low_max_below: float | None = None
    low_max_threshold: float = 0.35
    memory: RegularisationMemory = RegularisationMemory.FLOWN

    def _check(self) -> None:
        if not all(len(e) == 2 and all(math.isfinite(x) for x in e) for e in self.table):
            self._fail("table", "must hold (bound, threshold) pairs of finite numbers")
        if self.rule is RegularisationRule.TABLE and not self.table:
            self._fail("table", "must not be empty with rule=TABLE")


@dataclass(frozen=True)
class VelocitySettings(_Part):
    """The escape velocity: speed levels and the direction of a segment
    (thesis 4.4; ``catchme.policy.decision``).

    Attributes
    ----------
    escape_speed : float
        *choice*, 1.0 m/s. Speed of the escape velocity toward the chosen segment.
        The thesis does not state it; the Crazyflie's 0.75 m/s step settles in
        about 0.5 s, 1 m/s leaves margin under the 20 deg tilt limit. C: 0.8.
    mild_speed, mild_below : float or None, float
        None. C and Python controller: 0.6 m/s when the maximum is below 0.8
        (dead in the C, whose activation needs more than 0.8).
    crowded_speed, crowded_above : float or None, float
        None. C and Python controller: 0.3 m/s when the minimum is above 0.85.
    zero_below : float
        0 (m/s). C: a velocity component below 0.1 m/s in magnitude is zeroed.
    direction_previous_centre : bool
        *bug*, False: segment ``k`` is flown at its centre, ``(k + 0.5)
        11.25`` deg. C and Python controller: ``11.25 k - 5.625`` deg, the
        centre of segment ``k - 1``.
    direction_c_degrees : bool
        False. C: that angle is truncated to whole degrees (toward zero, then
        wrapped to [0, 360)) and turned into radians with pi = 3.14159.
    """

    _where: ClassVar[str] = "HeuristicSettings.velocity"

    escape_speed: float = 1.0
    mild_speed: float | None = None
    mild_below: float = 0.8
    crowded_speed: float | None = None
    crowded_above: float = 0.85
    zero_below: float = 0.0
    direction_previous_centre: bool = False
    direction_c_degrees: bool = False

    def _check(self) -> None:
        for name in ("escape_speed", "mild_speed", "crowded_speed", "zero_below"):
            v = getattr(self, name)
            if v is not None and v < 0:
                self._fail(name, "must be None or >= 0")


@dataclass(frozen=True)
class LimitSettings(_Part):
    """The bounds on the command, the output guard (``catchme.policy.heuristic``).

    Attributes
    ----------
    max_speed : float
        *choice*, 1.5 m/s. Bound on the commanded planar speed.
    max_yaw_rate : float
        *choice*, 200 deg/s (in rad/s). Bound on the commanded yaw rate; the
        firmware's rate loop and the thesis's 0.5 m focus failures say the drone
        cannot follow much faster reversals anyway.
    """

    _where: ClassVar[str] = "HeuristicSettings.limits"

    max_speed: float = 1.5
    max_yaw_rate: float = math.radians(200.0)

    def _check(self) -> None:
        self._positive("max_speed", "max_yaw_rate")


PARTS = {"inputs": InputSettings, "clustering": ClusteringSettings, "detector": DetectorSettings,
         "machine": MachineSettings, "focus": FocusSettings, "histogram": HistogramSettings,
         "decision": DecisionSettings, "regularisation": RegularisationSettings,
         "velocity": VelocitySettings, "limits": LimitSettings}


@dataclass(frozen=True)
class HeuristicSettings(Grouped):
    """Parameters of the thesis's heuristic policy (the module's docstring has the parts).

    Parameters
    ----------
    inputs, clustering, detector, machine, focus, histogram, decision, regularisation, velocity, limits
        The parts; each may also be given as a dict of its fields, e.g.
        ``HeuristicSettings(focus={"kp": 5.0})``.
    single_precision : bool
        False. True: the cluster threshold, the edge-column comparisons, the
        range queue, the column statistics (float zone distances, a float
        sum) and the velocity components are computed in float32, as on the
        STM32F405, so readings in whole millimetres tie exactly as they did
        there.

    Presets
    -------
    :meth:`as_written` is the reading of the thesis's prose (the defaults);
    :meth:`as_flown` the C app that flew (``c-app/`` of the author's code),
    bugs that change behaviour included, each behind its own setting;
    :meth:`as_python_controller` the Python controller that logged the
    thesis's PoC and velocity logs.
    """

    inputs: InputSettings = field(default_factory=InputSettings)
    clustering: ClusteringSettings = field(default_factory=ClusteringSettings)
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    machine: MachineSettings = field(default_factory=MachineSettings)
    focus: FocusSettings = field(default_factory=FocusSettings)
    histogram: HistogramSettings = field(default_factory=HistogramSettings)
    decision: DecisionSettings = field(default_factory=DecisionSettings)
    regularisation: RegularisationSettings = field(default_factory=RegularisationSettings)
    velocity: VelocitySettings = field(default_factory=VelocitySettings)
    limits: LimitSettings = field(default_factory=LimitSettings)
    single_precision: bool = False

    PARTS: ClassVar[dict] = PARTS
    TOP: ClassVar[tuple] = ("single_precision",)

    def __post_init__(self):
        self._take_parts()
        if not isinstance(self.single_precision, bool):
            raise ValueError(f"HeuristicSettings.single_precision: must be a bool, got {self.single_precision!r}")

    @classmethod
    def as_written(cls, **changes) -> HeuristicSettings:
        """The thesis's prose, read as docs/perception.md says (the defaults);
        ``changes`` as :meth:`replace` takes them."""
        return cls().replace(**changes)

    @classmethod
    def as_flown(cls, **changes) -> HeuristicSettings:
        """The C app that flew in the thesis's experiments, rule by rule
        (:data:`AS_FLOWN_PERCEPTION`, :data:`AS_FLOWN_DECISION`); ``changes``
        as :meth:`replace` takes them, e.g. ``as_flown(focus={"kp": 6.0})``."""
        return cls().replace(**_merge(AS_FLOWN_PERCEPTION, AS_FLOWN_DECISION, changes))

    @classmethod
    def as_python_controller(cls, **changes) -> HeuristicSettings:
        """:meth:`as_flown` with the Python controller's histogram, decision,
        regularisation and speeds (:data:`AS_PYTHON_CONTROLLER`), the version
        that logged shared/data/thesis-flights/logs PoCStorage.csv and
        Velocity.csv. Perception stays the C app's."""
        return cls.as_flown(**_merge(AS_PYTHON_CONTROLLER, changes))


def _merge(*dicts: dict) -> dict:
    """Changes of several ``replace`` calls as one: a part's field dicts merge, later ones win."""
    out: dict = {}
    for d in dicts:
        for k, v in d.items():
            out[k] = {**out[k], **v} if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
