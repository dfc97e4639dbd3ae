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


#: Settings of the C app as flown that differ from the prose reading, by stage:
#: field name -> value, each with its source (file and name) in a comment.
#: Clustering, features, gating, detector, focus and the SEARCH/FOCUS machine:
AS_FLOWN_PERCEPTION: dict = {
}
#: PoC histogram, smoothing, decision, regularisation and speed:
AS_FLOWN_DECISION: dict = {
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

    Decision as flown (issue 11; docs/perception.md audit table)
    -------------------------------------------------------------
    (decision settings documented below this line)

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
    # --- decision as flown (issue 11): fields below this line

    @classmethod
    def as_written(cls, **overrides) -> "HeuristicSettings":
        """The thesis's prose, read as docs/perception.md says (the defaults)."""
        return cls(**overrides)

    @classmethod
    def as_flown(cls, **overrides) -> "HeuristicSettings":
        """The C app that flew in the thesis's experiments, rule by rule
        (:data:`AS_FLOWN_PERCEPTION`, :data:`AS_FLOWN_DECISION`)."""
        return cls(**{**AS_FLOWN_PERCEPTION, **AS_FLOWN_DECISION, **overrides})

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

    def to_dict(self) -> dict:
        """Plain-dict form, for logs and settings hashes."""
        out = {}
        for k, v in asdict(self).items():
            out[k] = list(v) if isinstance(v, tuple) else v.value if isinstance(v, enum.Enum) else v
        return out
