"""Every parameter of the heuristic, in one documented dataclass.

Values the thesis states are marked *thesis*; values it leaves open are marked
*choice* with the reason for the default (thesis-notes section 2 asks for each
open parameter to be named here).
"""
from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass, fields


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
    QUIET_FRAMES = "quiet"  # focus_quiet_frames cumulative frames without avoidance (c-app)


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

    MARGIN = "margin"  # PoC(previous) - min <= regularisation_margin (the prose reading)
    TABLE = "table"  # |PoC(previous) - min| < a threshold looked up by min and max (c-app)


class RegularisationMemory(enum.Enum):
    """What the regularisation remembers from frame to frame."""

    FLOWN = "flown"  # the segment flown; forgotten on a hover frame and outside avoidance
    EVERY_FRAME = "every_frame"  # c-app: every frame's regularised minimum, quiet frames included
    AFTER_ACTIVE = "after_active"  # python-controller: remembered always, applied after an active frame


#: Settings of the C app as flown that differ from the prose reading, by stage:
#: field name -> value, each with its source (file and name) in a comment.
#: Clustering, features, gating, detector, focus and the SEARCH/FOCUS machine:
AS_FLOWN_PERCEPTION: dict = {
    # Clustering: c-app/objects.c label_nearest_object, recursive_cluster; helper.c minimum.
    "cluster_row_wrap": True,  # objects.c recursive_cluster: neighbours idx +-1 cross row ends
    "cluster_invalid_distance": 3.0,  # helper.c minimum(remove=true): -1 -> 3 in the copy
    "cluster_seed_cap": 3.0,  # helper.c minimum: min starts at 3, argmin at 32
    "zero_is_valid": True,  # test_tof.c appMain: only status not 5/9 (or no target) is -1
    "single_precision": True,  # float arithmetic of the STM32F405 (objects.c, queue_drone.c)
    "max_range": 32.767,  # test_tof.c appMain: every valid-status reading is kept, up to the driver's int16 mm
    # Gating: objects.c objects_main (ObjectSize>4 && ObjectSize<55), getCenter (sum>2).
    "object_size_min": 5,
    "object_size_max": 54,
    "center_min_zones": 3,  # objects.c getCenter: sum > 2
    "center_rule": CenterRule.FIRST_RUN,  # objects.c getCenter: break at the first thin column
    "angled_wall_test": AngledWallTest.EDGE_COLUMNS,  # objects.c detect_wall, check_edge
    "angled_wall_column_offset": 0.05,  # App_defines.h COLUMN_OFFSET
    "angled_wall_skip_third_column": True,  # objects.c check_third_Col: isWall = true at the end
    # Detector: mapping.c mapObjectMovement, findMovingObject; queue_drone.c.
    "detector_kind": DetectorKind.RANGE_QUEUE,
    "queue_length": 20,  # queue_drone.h D_QUEUE_SIZE
    "range_pair_gap": 2,  # queue_drone.c mean_Speed_Between_Objects: x1 = a[i], x2 = a[i+2]
    "range_pair_max": 0.5,  # queue_drone.c mean_Speed_Between_Objects: dist < 0.5f
    "range_period": 0.05,  # queue_drone.c mean_Speed_Between_Objects: (D_QUEUE_SIZE-1)*0.05f
    "moving_speed_threshold": 1.5,  # App_defines.h MOVING_OBJECT_DISTANCE_THRESHOLD
    "range_padding": 9,  # App_defines.h WALL_PUNISH (mapping.c: non-object frames)
    "detector_priority": (0, 1, 2, 3),  # mapping.c: sensors right, back, left, front; last wins
    # SEARCH/FOCUS: avoidance.c closest_area_avoidance (AbortCounter); focus.c yaw_controller.
    "focus_exit": FocusExit.QUIET_FRAMES,
    "focus_quiet_frames": 200,  # App_defines.h ABORT_COUNTER_LIMIT
    "focus_gated": False,  # focus.c yaw_controller: any object cluster drives the PID
    # Focus PID: test_tof.c set_default_FocusData (k, kd, ki); focus.c PID_Controller.
    "focus_kp": 5.0,
    "focus_ki": 0.3,
    "focus_kd": 1.0,
    # focus.c PID_Controller: err per CenterCol 0..7 (in deg; the PID's output is deg/s)
    "focus_error_table": tuple(math.radians(e) for e in (4.0, 2.5, 1.0, 0.0, 0.0, -1.0, -2.5, -4.0)),
    "focus_yaw_limit": math.radians(80.0),  # focus.c PID_Controller: clamp +-80
    "focus_integral_reset_columns": (3, 4),  # focus.c PID_Controller: integralErr = 0
    "focus_anti_windup": False,  # focus.c PID_Controller: none
    "focus_stale_last_error": True,  # focus.c PID_Controller: lastErr is never written
    "focus_pid_persists": True,  # focus.c: timestamp and integral never reset between FOCUS
    "focus_skip_first": True,  # focus.c PID_Controller: no output while the timestamp is 0
}
#: PoC histogram, smoothing, decision, regularisation and speed:
AS_FLOWN_DECISION: dict = {
    # Column PoC: c-app/avoidance.c fill_sensor_data; helper.c distance2PoC4/9,
    # count_negatives, calculate_mean_and_min.
    "poc_over_driver_rows": True,  # fill_sensor_data: array = matrix[j*COLUMN_LENGTH..], a driver row
    "poc_min_weight": 0.9,  # fill_sensor_data: 0.9*minPoC + 0.1*meanPoC
    "poc_mean_weight": 0.1,
    "poc_moving_scale": 1 / 0.111111,  # distance2PoC9: -0.111111 * d^2 + 1 + 0.05
    "poc_moving_offset": 0.05,
    "poc_moving_range": 2.5,  # distance2PoC9: distance <= 2.5
    "poc_range_inclusive": True,  # distance2PoC4/9: distance <= 2 / <= 2.5
    "column_min_valid": 2,  # fill_sensor_data: numberOfInvalid < 7
    "column_default_poc": 0.4,  # App_defines.h DEFAULT_POC_VALUE
    # Segments: fill_sensor_data; helper.c columnInDegree; App_defines.h SECTOR_ANGLE.
    "column_angles_deg": (22.0, 16.0, 10.0, 3.0, -3.0, -10.0, -16.0, -22.0),  # helper.c columnInDegree
    "sector_integer_width": True,  # SECTOR_ANGLE (360/NR_OF_AREAS) = 11 in int arithmetic
    "segment_combine": SegmentCombine.RUNNING_MEAN,  # fill_sensor_data: (previousValue+PoCValue)/2
    # Smoothing: avoidance.c smooth_array; App_defines.h SMOOTHING; helper.c maximum.
    "smoothing_kind": SmoothingKind.C_APP,
    "smoothing_reach": 4,  # App_defines.h SMOOTHING
    # Decision: avoidance.c PoC, closest_area_avoidance; helper.c min_max.
    "min_rule": MinRule.C_APP,  # helper.c min_max: min starts at 1, argmin at 0, skips -1
    "poc_threshold": 0.8,  # closest_area_avoidance: highestPoC > 0.8
    "activation_min_below": 0.98,  # closest_area_avoidance: smallestPoC < 0.98
    "opposite_below": 0.7,  # avoidance.c PoC: PoC[opposite] < 0.7 -> widestArea = opposite
    "opposite_assumed_poc": 0.4,  # avoidance.c PoC: smallestPoC = 0.4
    # Regularisation: avoidance.c regularization; closest_area_avoidance, avoidance_main (areaInit).
    "regularisation_rule": RegularisationRule.TABLE,
    # (bound, threshold): the first with min < bound; the C's last test is "<= 1".
    "regularisation_table": ((0.7, 0.35), (0.8, 0.3), (0.95, 0.21), (0.98, 0.1),
                             (math.nextafter(1.0, 2.0), 0.075)),
    "regularisation_default": 0.6,  # regularization: double threshold = 0.6
    "regularisation_low_max_below": 0.87,  # regularization: highestPoC < 0.87 -> 0.35
    "regularisation_low_max_threshold": 0.35,
    "regularisation_memory": RegularisationMemory.EVERY_FRAME,  # lastWidestArea, areaInit
    # Speed: closest_area_avoidance; App_defines.h DEFAULT_*SPEED; helper.c convert_area_in_degree.
    "escape_speed": 0.8,  # DEFAULT_MAX_SPEED
    "mild_speed": 0.6,  # DEFAULT_SPEED when highestPoC < 0.8 (dead code behind the 0.8 activation)
    "mild_below": 0.8,
    "crowded_speed": 0.3,  # DEFAULT_CLOSE_SPEED when smallestPoC > 0.85
    "crowded_above": 0.85,
    "speed_zero_below": 0.1,  # closest_area_avoidance: fabsf(Speed) < 0.1f -> 0
    "direction_previous_centre": True,  # convert_area_in_degree: 11.25*area - 5.625
    "direction_c_degrees": True,  # convert_area_in_degree: (int); helper.c Convert: pi = 3.14159
}
#: The Python controller's decision, histogram and speeds
#: (python-controller/basicAvoidance.py, helper.py), applied on top of
#: :data:`AS_FLOWN_DECISION` by :meth:`HeuristicSettings.as_python_controller`;
#: it logged shared/data/thesis-flights/logs PoCStorage.csv and Velocity.csv.
AS_PYTHON_CONTROLLER: dict = {
    # fillSensorData: matrix[:, col] of display_matrix[i, j] = driver zone 8 i + j: a true column
    "poc_over_driver_rows": False,
    "poc_moving_scale": 9.0,  # helper.py distance2PoC9: -(1/9) d^2 + 1 + 0.15 for d <= 2
    "poc_moving_offset": 0.15,
    "poc_moving_range": 2.0,
    # helper.py convertColInDegree: atan((7 - 2 col) / 7 * 0.414) in degrees
    "column_angles_deg": tuple(math.degrees(math.atan((7 - 2 * c) / 7 * 0.414)) for c in range(8)),
    "sector_integer_width": False,  # fillSensorData: int(colAngle / 11.25)
    "smoothing_kind": SmoothingKind.PYTHON_CONTROLLER,  # basicAvoidance.py smoothArray
    "smoothing_reach": 6,  # smoothArray(PoC, smoothing=6)
    "single_precision": False,  # numpy float64 arithmetic on the decision side
    "poc_threshold": 0.7,  # closestAreaAvoidance: closestValue > 0.7
    "opposite_below": None,  # PoC(): oppositeDirectionPoC = 0.6; "if < 0.6" never holds
    # helper.py smoothValue: thresholds by farestValue, 4 when it is 1 (always keep)
    "regularisation_table": ((0.6, 0.3), (0.7, 0.25), (0.8, 0.25), (0.9, 0.225), (0.95, 0.2),
                             (0.98, 0.125), (1.0, 0.1)),
    "regularisation_default": 4.0,
    "regularisation_memory": RegularisationMemory.AFTER_ACTIVE,  # areaInit, lastWidestArea
    "direction_c_degrees": False,  # convertAreaInDegree: 11.25*area - 5.625, math.radians
}


@dataclass(frozen=True)
class HeuristicSettings:
    """Parameters of the thesis's heuristic policy.

    Attributes
    ----------
    max_range : float
        *choice*, 4.0 m. Readings beyond it are invalid. The VL53L5CX reaches at
        most about 3.5-4 m on a white target in the dark; anything larger is junk.
    cluster_margin : float
        *choice*, 0.3 m (thesis-notes). Flood fill joins a 4-neighbour whose
        distance is below ``closest + cluster_margin``. The thesis's Figure 4.2
        person at 0.7 m has its body within a few decimetres; 0.3 m keeps a
        person and a wall 0.5 m behind it apart.
    center_min_zones : int
        *thesis*, 2. A column (row) bounds the cluster's centre only if it holds
        at least this many cluster zones (eq. 4.1).
    wall_fraction : float
        *thesis*, 0.9. A cluster of more than this fraction of the 64 zones is a wall.
    angled_wall_tolerance : float
        *choice*, 0.1 (relative). The measured third-column distance matches the
        angled-wall prediction of eq. 4.7 if ``|d3 - d3_pred| <= tol * d3_pred``.
        The thesis gives no tolerance; 10 % is about the datasheet accuracy.
    ranges_are_depth : bool
        *choice*, False. If True, readings are perpendicular depths and the
        angled-wall test first converts them to slant ranges by dividing by the
        column's cosine. The thesis's equations assume slant ranges, so the
        faithful default is False.
    queue_length : int
        *choice*, 5 (thesis-notes). Length of each sensor's queue of world-frame
        object positions. At 15 Hz five entries span 0.27 s.
    moving_speed_threshold : float
        *choice*, 0.5 m/s (thesis-notes). Mean speed over the full queue above
        which the sensor becomes the moving-object sensor.
    moving_speed_estimate : SpeedEstimate
        *choice*, see docs/perception.md. The thesis: "the mean distance between
        the stored objects is calculated and combined with the frame rate".
        ``CONSECUTIVE`` reads it as the mean step between consecutive entries;
        ``NET`` as the displacement over the queue. A centre column flickering
        by one column while the drone rotates adds to every consecutive step but
        cancels in the net displacement.
    moving_max_step : float
        *choice*, 1.0 m. Consecutive queue entries further apart than this are not
        the same object (a person walks under 0.2 m a frame); the queue restarts.
        The thesis does not say; without it a cluster jumping between two objects
        reads as a fast mover.
    search_yaw_rate : float
        *thesis*, 25 deg/s (in rad/s). Constant rotation in SEARCH.
    focus_kp, focus_ki, focus_kd : float
        *choice*, 4.0 1/s, 0.0 1/s^2, 0.1. Yaw-rate PID on the object's angular
        offset from the sensor's centre (rad -> rad/s). The thesis gives no
        gains. kp 4 turns a 20 deg offset into 80 deg/s, enough to follow a person
        circling at 1-2 m at 2 m/s (60-115 deg/s) within a few frames; no
        integral term, since the offset is already the integral of the yaw rate.
    focus_deadband_columns : tuple of int
        *thesis*, (3, 4). The centre columns: with the object's centre there the
        focus has converged and the error is zero (thesis section 4.3).
    lost_frames : int
        *choice*, 10 (thesis-notes). FOCUS falls back to SEARCH after this many
        frames (0.67 s at 15 Hz) without the object in the moving-object sensor.
        While lost, the focus keeps its last yaw-rate output (*choice*: the
        object most likely left the view the way it was going).
    focus_gate : float
        *choice*, 1.0 m. In FOCUS, an object cluster whose distance differs from
        the last focused distance by more than this is not the object.
    poc_moving_scale, poc_moving_range : float
        *thesis*, 9 m^2 and 2.5 m (eq. 4.10): ``1 - d^2/9`` for ``|d| < 2.5``.
    poc_static_scale, poc_static_range : float
        *thesis*, 4 m^2 and 2.0 m (eq. 4.12): ``1 - d^2/4`` for ``|d| < 2``.
    poc_min_weight : float
        *thesis*, 0.8. Column PoC = 0.8 PoC(min) + 0.2 PoC(mean).
    smoothing_window : int
        *thesis*, 5 (Figure 4.10).
    blind_poc : float
        *thesis*, 1.0. PoC of the blind segments between sensors.
    blind_in_smoothing : bool
        *choice*, False. Taken literally, a blind segment (PoC 1) in the window
        raises every sensor segment to at least 0.5 and pins the maximum at 1.
        Blind segments keep their value 1 (so they are never a flight direction)
        but do not enter the neighbours' window maximum.
    blind_in_max : bool
        *choice*, False. The maximum-PoC feature (nearest object) is taken over
        seen segments only; with blind segments in it the drone would always
        think an object is touching it.
    poc_threshold : float
        *choice*, 0.5. If the maximum PoC exceeds it, fly toward the minimum-PoC
        segment. 0.5 is a static obstacle at 1.41 m or the moving object at
        2.12 m: about 1 s of warning against a person at 1.5-2 m/s.
    escape_speed : float
        *choice*, 1.0 m/s. Speed of the escape velocity toward the chosen segment.
        The thesis does not state it; the Crazyflie's 0.75 m/s step settles in
        about 0.5 s, 1 m/s leaves margin under the 20 deg tilt limit.
    regularisation_margin : float
        *choice*, 0.1. Keep the previous direction unless the new minimum's PoC
        is lower than the previous direction's current PoC by more than this.
    avoid_in_search : bool
        *choice*, False. thesis-notes: SEARCH hovers and rotates; basic avoidance
        sets vx, vy in FOCUS (and alone in the avoidance-only variant).
    avoid_rows : tuple of int
        *choice*, all rows 0-7. Rows whose zones enter the column min and mean;
        the thesis uses every valid zone. Dropping the bottom row ignores the
        floor at low hover heights.
    max_speed : float
        *choice*, 1.5 m/s. Bound on the commanded planar speed.
    max_yaw_rate : float
        *choice*, 200 deg/s (in rad/s). Bound on the commanded yaw rate; the
        firmware's rate loop and the thesis's 0.5 m focus failures say the drone
        cannot follow much faster reversals anyway.

    Perception as flown (issue 11; docs/perception.md audit table)
    ---------------------------------------------------------------
    (perception settings documented below this line)

    Defaults keep the prose reading; :data:`AS_FLOWN_PERCEPTION` sets the C
    app's values (file and name there). Fields marked *bug* reproduce a
    behaviour-changing bug of the C app.

    cluster_row_wrap : bool
        *bug*, False. The C fill steps to index +-1, so the last zone of a row
        neighbours the first zone of the next row.
    cluster_invalid_distance : float or None
        None: invalid zones never join. C: 3.0, the value the C's copy of the
        frame gives them, so they join when ``closest + margin > 3``.
    cluster_seed_cap : float or None
        None: the closest valid zone seeds. C: 3.0, only a zone closer than
        this seeds; without one the seed is zone 32 (row 4, column 0) at 3 m.
    zero_is_valid : bool
        False: a reading of 0 m is invalid. C: True, the app marks invalid
        only zones without a target or with a status other than 5 and 9, so a
        0 mm reading (the real recordings hold some) is a valid 0 m.
    single_precision : bool
        False. True: the cluster threshold, the edge-column comparisons and the
        range queue are computed in float32, as on the STM32F405, so readings
        in whole millimetres tie exactly as they did there.
    object_size_min, object_size_max : int
        1 and 64 (no gate). A cluster of fewer zones is ``SMALL``, of more a
        ``WALL``; only clusters in between can be objects. C: 5 and 54.
    center_rule : CenterRule
        ``SPAN``: the first to the last column (row) holding at least
        ``center_min_zones`` zones, any zone if none does. ``FIRST_RUN`` (C
        and the Python controller): the first contiguous run of such columns;
        none gives columns 0..7, centre 3.
    angled_wall_test : AngledWallTest
        ``THIRD_ZONE``: eq. 4.5-4.7 on the seed row. ``EDGE_COLUMNS`` (C):
        with the closest zone in column 0 or 7, the left edge (columns 0, 1,
        2), then the right edge (7, 6, 5): the first column is uniform
        (within ``angled_wall_column_offset`` of its bottom zone) from the
        bottom to a break row, the second column breaks within one row of it,
        the two bottom readings give an approach angle and the third column,
        read against the predicted distance, breaks within one row too.
    angled_wall_column_offset : float
        0.05 m (App_defines.h COLUMN_OFFSET): uniformity tolerance of
        ``EDGE_COLUMNS``.
    angled_wall_skip_third_column : bool
        *bug*, False. check_third_Col ends with ``isWall = true``: two
        uniform edge columns with a valid approach angle make a wall whatever
        the third column reads.
    detector_kind : DetectorKind
        ``PLANAR_QUEUE``: world-frame positions (``queue_length`` entries,
        ``moving_speed_estimate``). ``RANGE_QUEUE`` (C): the closest distance
        of each object frame; when full, the sum of ``|q[k] - q[k + gap]|``
        (circular, pairs of at least ``range_pair_max`` dropped) over
        ``(queue_length - 1) * range_period`` is compared with
        ``moving_speed_threshold``.
    range_pair_gap, range_pair_max, range_period : int, float, float
        2, 0.5 m, 0.05 s (queue_drone.c mean_Speed_Between_Objects).
    range_padding : int
        9 (WALL_PUNISH). ``RANGE_QUEUE``: a frame without an object appends
        the last entry this many times (a non-empty queue only).
    detector_priority : tuple of int or None
        None: among sensors detecting at once the closest object wins. A
        tuple lists sensors by precedence; C: (0, 1, 2, 3), front first (the
        C loops right, back, left, front and the last detection stands).
    focus_exit : FocusExit
        ``LOST_FRAMES``: after ``lost_frames`` frames without the object.
        ``QUIET_FRAMES`` (C): the decision stage runs in FOCUS in every
        variant; after ``focus_quiet_frames`` frames in which it does not
        avoid (cumulative, never reset by avoiding frames), the next such
        frame returns to SEARCH. Losing the object does not end FOCUS.
    focus_quiet_frames : int
        200 (App_defines.h ABORT_COUNTER_LIMIT).
    focus_gated : bool
        True: in FOCUS only an object within ``focus_gate`` of the last
        focused distance counts. C: False, any object cluster.
    focus_error_table : tuple of float or None
        None: the error is the centre column's angle (0 in the dead band).
        Else the error per centre column 0..7 (rad); C: 4, 2.5, 1, 0, 0, -1,
        -2.5, -4, in degrees, since its PID outputs deg/s.
    focus_yaw_limit : float or None
        None: ``max_yaw_rate``. C: 80 deg/s, the PID's clamp.
    focus_integral_reset_columns : tuple of int
        (): no reset. C: (3, 4), the integral is zeroed there.
    focus_anti_windup : bool
        True: a saturated step is not integrated. C: False.
    focus_stale_last_error : bool
        *bug*, False. The C's D term differences against ``lastErr``, which
        is never written: D = kd err / dt.
    focus_pid_persists : bool
        *bug*, False. The C never resets the PID's timestamp and integral:
        the first step of a later FOCUS integrates the error over the whole
        time since the previous FOCUS ended.
    focus_skip_first : bool
        False. C: True, the first PID step ever only stores its timestamp
        (the yaw rate stays at the 0 set on detection).

    Decision as flown (issue 11; docs/perception.md audit table)
    -------------------------------------------------------------
    (decision settings documented below this line)

    Defaults keep the prose reading; :data:`AS_FLOWN_DECISION` sets the C
    app's values and :data:`AS_PYTHON_CONTROLLER` the Python controller's
    (file and name there). Fields marked *bug* reproduce a behaviour-changing
    bug of the C app. ``single_precision`` (above) also makes the column
    statistics (float zone distances, a float sum) and the velocity
    components float32, as on the STM32F405.

    poc_over_driver_rows : bool
        *bug*, False. The C's per-"column" PoC takes the eight consecutive
        driver zones ``8 j .. 8 j + 7``, which are driver row ``j``
        (docs/recordings.md), and places them at column ``j``'s angle.
    poc_mean_weight : float or None
        None: ``1 - poc_min_weight``. C: 0.1, written out (``1 - 0.9`` is
        not 0.1 in binary).
    poc_moving_offset : float
        0. Added to the moving-object curve, which is then capped at 1: C
        0.05 (``1.05 - d^2/9``, 1 up to 0.67 m), Python controller 0.15.
    poc_range_inclusive : bool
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
    smoothing_kind, smoothing_reach : SmoothingKind, int
        ``MEAN_WITH_MAX`` uses ``smoothing_window``. ``C_APP``: each seen
        segment becomes ``(x + 2 m)/3``, ``m`` the maximum of the unsmoothed
        seen segments ``k - reach .. k + reach - 1`` (circular; 4 before, 3
        after for reach 4) and 0; blind segments stay blind.
        ``PYTHON_CONTROLLER``: the same with reach 6, but a segment whose
        window holds only zeros becomes blind (-1 in its logs).
    min_rule : MinRule
        Which segment is the most open; see :class:`MinRule`.
    activation_min_below : float or None
        None: avoid whenever the maximum exceeds ``poc_threshold``. C: 0.98,
        avoid only if also the minimum (after the opposite rule) is below it.
    opposite_below, opposite_assumed_poc : float or None, float
        None: no opposite rule. C: 0.7 and 0.4. If the smoothed PoC of the
        segment opposite the maximum (``argmax + 16``; blind counts as -1,
        so below) is below ``opposite_below``, that segment is the minimum
        and the minimum PoC is taken as ``opposite_assumed_poc`` for the
        activation, the speed and the regularisation.
    regularisation_rule : RegularisationRule
        ``MARGIN`` uses ``regularisation_margin``. ``TABLE``: keep the
        previous segment if ``|PoC(previous) - min| < threshold``, the
        threshold of the first ``(bound, threshold)`` of
        ``regularisation_table`` with ``min < bound``, else
        ``regularisation_default``; ``regularisation_low_max_threshold`` when
        the maximum is below ``regularisation_low_max_below``.
    regularisation_table, regularisation_default : tuple, float
        C: (0.7, 0.35), (0.8, 0.3), (0.95, 0.21), (0.98, 0.1), (<= 1, 0.075);
        0.6. Python controller: (0.6, 0.3), (0.7, 0.25), (0.8, 0.25),
        (0.9, 0.225), (0.95, 0.2), (0.98, 0.125), (1, 0.1); 4.
    regularisation_low_max_below, regularisation_low_max_threshold : float or None, float
        None; C and Python controller: 0.87 and 0.35.
    regularisation_memory : RegularisationMemory
        ``FLOWN``: the previous segment is the one flown last frame (none
        after a hover frame). ``EVERY_FRAME`` (C): every frame's regularised
        minimum is remembered, quiet frames and SEARCH included; only the
        very first frame is not regularised (the memory starts at segment 0).
        ``AFTER_ACTIVE`` (Python controller): remembered likewise, but
        applied only in a frame that follows an avoiding frame.
    mild_speed, mild_below : float or None, float
        None. C and Python controller: 0.6 m/s when the maximum is below 0.8
        (dead in the C, whose activation needs more than 0.8).
    crowded_speed, crowded_above : float or None, float
        None. C and Python controller: 0.3 m/s when the minimum is above 0.85.
    speed_zero_below : float
        0 (m/s). C: a velocity component below 0.1 m/s in magnitude is zeroed.
    direction_previous_centre : bool
        *bug*, False: segment ``k`` is flown at its centre, ``(k + 0.5)
        11.25`` deg. C and Python controller: ``11.25 k - 5.625`` deg, the
        centre of segment ``k - 1``.
    direction_c_degrees : bool
        False. C: that angle is truncated to whole degrees (toward zero, then
        wrapped to [0, 360)) and turned into radians with pi = 3.14159.

    Presets
    -------
    :meth:`as_written` is the reading of the thesis's prose (the defaults
    above); :meth:`as_flown` the C app that flew (``c-app/`` of the author's
    code), bugs that change behaviour included, each behind its own setting.
    """

    max_range: float = 4.0
    cluster_margin: float = 0.3
    center_min_zones: int = 2
    wall_fraction: float = 0.9
    angled_wall_tolerance: float = 0.1
    ranges_are_depth: bool = False
    queue_length: int = 5
    moving_speed_threshold: float = 0.5
    moving_speed_estimate: SpeedEstimate = SpeedEstimate.NET
    moving_max_step: float = 1.0
    search_yaw_rate: float = math.radians(25.0)
    focus_kp: float = 4.0
    focus_ki: float = 0.0
    focus_kd: float = 0.1
    focus_deadband_columns: tuple[int, ...] = (3, 4)
    lost_frames: int = 10
    focus_gate: float = 1.0
    poc_moving_scale: float = 9.0
    poc_moving_range: float = 2.5
    poc_static_scale: float = 4.0
    poc_static_range: float = 2.0
    poc_min_weight: float = 0.8
    smoothing_window: int = 5
    blind_poc: float = 1.0
    blind_in_smoothing: bool = False
    blind_in_max: bool = False
    poc_threshold: float = 0.5
    escape_speed: float = 1.0
    regularisation_margin: float = 0.1
    avoid_in_search: bool = False
    avoid_rows: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 6, 7)
    max_speed: float = 1.5
    max_yaw_rate: float = math.radians(200.0)
    # --- perception as flown (issue 11): fields below this line
    cluster_row_wrap: bool = False
    cluster_invalid_distance: float | None = None
    cluster_seed_cap: float | None = None
    zero_is_valid: bool = False
    single_precision: bool = False
    object_size_min: int = 1
    object_size_max: int = 64
    center_rule: CenterRule = CenterRule.SPAN
    angled_wall_test: AngledWallTest = AngledWallTest.THIRD_ZONE
    angled_wall_column_offset: float = 0.05
    angled_wall_skip_third_column: bool = False
    detector_kind: DetectorKind = DetectorKind.PLANAR_QUEUE
    range_pair_gap: int = 2
    range_pair_max: float = 0.5
    range_period: float = 0.05
    range_padding: int = 9
    detector_priority: tuple[int, ...] | None = None
    focus_exit: FocusExit = FocusExit.LOST_FRAMES
    focus_quiet_frames: int = 200
    focus_gated: bool = True
    focus_error_table: tuple[float, ...] | None = None
    focus_yaw_limit: float | None = None
    focus_integral_reset_columns: tuple[int, ...] = ()
    focus_anti_windup: bool = True
    focus_stale_last_error: bool = False
    focus_pid_persists: bool = False
    focus_skip_first: bool = False
    # --- decision as flown (issue 11): fields below this line
    poc_over_driver_rows: bool = False
    poc_mean_weight: float | None = None
    poc_moving_offset: float = 0.0
    poc_range_inclusive: bool = False
    column_min_valid: int = 1
    column_default_poc: float = 0.0
    column_angles_deg: tuple[float, ...] | None = None
    sector_integer_width: bool = False
    segment_combine: SegmentCombine = SegmentCombine.MAX
    smoothing_kind: SmoothingKind = SmoothingKind.MEAN_WITH_MAX
    smoothing_reach: int = 4
    min_rule: MinRule = MinRule.OPPOSITE_THREAT
    activation_min_below: float | None = None
    opposite_below: float | None = None
    opposite_assumed_poc: float = 0.4
    regularisation_rule: RegularisationRule = RegularisationRule.MARGIN
    regularisation_table: tuple[tuple[float, float], ...] = ()
    regularisation_default: float = 0.6
    regularisation_low_max_below: float | None = None
    regularisation_low_max_threshold: float = 0.35
    regularisation_memory: RegularisationMemory = RegularisationMemory.FLOWN
    mild_speed: float | None = None
    mild_below: float = 0.8
    crowded_speed: float | None = None
    crowded_above: float = 0.85
    speed_zero_below: float = 0.0
    direction_previous_centre: bool = False
    direction_c_degrees: bool = False

    @classmethod
    def as_written(cls, **overrides) -> "HeuristicSettings":
        """The thesis's prose, read as docs/perception.md says (the defaults)."""
        return cls(**overrides)

    @classmethod
    def as_flown(cls, **overrides) -> "HeuristicSettings":
        """The C app that flew in the thesis's experiments, rule by rule
        (:data:`AS_FLOWN_PERCEPTION`, :data:`AS_FLOWN_DECISION`)."""
        return cls(**{**AS_FLOWN_PERCEPTION, **AS_FLOWN_DECISION, **overrides})

    @classmethod
    def as_python_controller(cls, **overrides) -> "HeuristicSettings":
        """:meth:`as_flown` with the Python controller's histogram, decision,
        regularisation and speeds (:data:`AS_PYTHON_CONTROLLER`), the version
        that logged shared/data/thesis-flights/logs PoCStorage.csv and
        Velocity.csv. Perception stays the C app's."""
        return cls.as_flown(**{**AS_PYTHON_CONTROLLER, **overrides})

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"HeuristicSettings.{f.name}: must be finite, got {value}")
        positive = ("max_range", "queue_length", "smoothing_window", "poc_moving_scale",
                    "poc_static_scale", "max_speed", "max_yaw_rate", "lost_frames")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"HeuristicSettings.{name}: must be positive, got {getattr(self, name)}")
        if self.smoothing_window % 2 != 1:
            raise ValueError(f"HeuristicSettings.smoothing_window: must be odd, got {self.smoothing_window}")
        if self.queue_length < 2:
            raise ValueError("HeuristicSettings.queue_length: needs at least 2 entries for a speed")
        if not 0.0 <= self.poc_min_weight <= 1.0:
            raise ValueError(f"HeuristicSettings.poc_min_weight: must be in [0, 1], got {self.poc_min_weight}")
        if not set(self.avoid_rows) <= set(range(8)) or not self.avoid_rows:
            raise ValueError(f"HeuristicSettings.avoid_rows: rows must be in 0..7, got {self.avoid_rows}")
        _check_perception(self)
        _check_decision(self)

    def to_dict(self) -> dict:
        """Plain-dict form, for logs and settings hashes."""
        out = {}
        for k, v in asdict(self).items():
            out[k] = list(v) if isinstance(v, tuple) else v.value if isinstance(v, enum.Enum) else v
        return out


def _check_perception(s: HeuristicSettings) -> None:
    """Validate the perception-as-flown fields (one-line errors naming the field)."""
    def bad(name, why):
        raise ValueError(f"HeuristicSettings.{name}: {why}, got {getattr(s, name)!r}")

    kinds = {"center_rule": CenterRule, "angled_wall_test": AngledWallTest,
             "detector_kind": DetectorKind, "focus_exit": FocusExit}
    for name, kind in kinds.items():
        if not isinstance(getattr(s, name), kind):
            bad(name, f"must be a {kind.__name__}")
    if not 1 <= s.object_size_min <= s.object_size_max <= 64:
        bad("object_size_max", "need 1 <= object_size_min <= object_size_max <= 64")
    if not 1 <= s.range_pair_gap < s.queue_length:
        bad("range_pair_gap", "must be in 1..queue_length-1")
    for name in ("range_pair_max", "range_period", "angled_wall_column_offset"):
        if getattr(s, name) <= 0:
            bad(name, "must be positive")
    for name in ("range_padding", "focus_quiet_frames"):
        if getattr(s, name) < 0:
            bad(name, "must be >= 0")
    for name in ("cluster_invalid_distance", "cluster_seed_cap", "focus_yaw_limit"):
        v = getattr(s, name)
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            bad(name, "must be None or a positive finite number")
    if s.detector_priority is not None and sorted(s.detector_priority) != [0, 1, 2, 3]:
        bad("detector_priority", "must be None or an order of the sensors 0, 1, 2, 3")
    t = s.focus_error_table
    if t is not None and (len(t) != 8 or not all(math.isfinite(x) for x in t)):
        bad("focus_error_table", "must be None or 8 finite errors (rad), one per column")
    if not set(s.focus_integral_reset_columns) <= set(range(8)):
        bad("focus_integral_reset_columns", "columns must be in 0..7")


def _check_decision(s: HeuristicSettings) -> None:
    """Validate the decision-as-flown fields (one-line errors naming the field)."""
    def bad(name, why):
        raise ValueError(f"HeuristicSettings.{name}: {why}, got {getattr(s, name)!r}")

    kinds = {"segment_combine": SegmentCombine, "smoothing_kind": SmoothingKind, "min_rule": MinRule,
             "regularisation_rule": RegularisationRule, "regularisation_memory": RegularisationMemory}
    for name, kind in kinds.items():
        if not isinstance(getattr(s, name), kind):
            bad(name, f"must be a {kind.__name__}")
    if s.poc_mean_weight is not None and not 0.0 <= s.poc_mean_weight <= 1.0:
        bad("poc_mean_weight", "must be None or in [0, 1]")
    if not 0 <= s.column_min_valid <= 8:
        bad("column_min_valid", "must be in 0..8")
    a = s.column_angles_deg
    if a is not None and (len(a) != 8 or not all(math.isfinite(x) and abs(x) < 45 for x in a)):
        bad("column_angles_deg", "must be None or 8 finite column azimuths within +-45 deg")
    if not 1 <= s.smoothing_reach <= 16:
        bad("smoothing_reach", "must be in 1..16")
    t = s.regularisation_table
    if not all(len(e) == 2 and all(math.isfinite(x) for x in e) for e in t):
        bad("regularisation_table", "must hold (bound, threshold) pairs of finite numbers")
    if s.regularisation_rule is RegularisationRule.TABLE and not t:
        bad("regularisation_table", "must not be empty with regularisation_rule=TABLE")
    for name in ("escape_speed", "mild_speed", "crowded_speed", "speed_zero_below"):
        v = getattr(s, name)
        if v is not None and v < 0:
            bad(name, "must be None or >= 0")
