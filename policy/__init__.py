"""The thesis's heuristic control policy (thesis chapter 4), stage by stage."""
from catchme.policy.frames import (BODY_COLUMN_ANGLES, COLUMN_ANGLES, FOV, FRAME_PERIOD, FRAME_RATE, FRAME_SHAPE, HALF_FOV,
                                   ROW_ANGLES, SENSOR_ANGLES, SENSOR_NAMES, ZONE_ANGLE, sanitize)
from catchme.policy.types import HOVER, Command, Perception, State, TrackedObject, Variant
from catchme.policy.settings import HeuristicSettings
from catchme.policy.clustering import ClusterFeatures, Label, approach_angle, cluster, cluster_features, is_angled_wall, outer_center
from catchme.policy.moving import MovingObjectDetector
from catchme.policy.focus import FocusPID, focus_error
from catchme.policy.avoidance import BLIND, N_SEGMENTS, SEGMENT_ANGLES, SEGMENT_WIDTH, Decision, column_poc, decide, poc, polar_segments, smooth
from catchme.policy.perception import Perceiver
from catchme.policy.heuristic import HeuristicPolicy
from catchme.policy.inputs import InputGuard

__all__ = [
    "BLIND", "BODY_COLUMN_ANGLES", "COLUMN_ANGLES", "FOV", "FRAME_PERIOD", "FRAME_RATE", "FRAME_SHAPE",
    "HALF_FOV", "HOVER", "N_SEGMENTS",
    "ROW_ANGLES", "SEGMENT_ANGLES", "SEGMENT_WIDTH", "SENSOR_ANGLES", "SENSOR_NAMES",
    "ZONE_ANGLE", "ClusterFeatures", "Command", "Decision", "FocusPID", "HeuristicPolicy",
    "HeuristicSettings", "InputGuard", "Label", "MovingObjectDetector", "Perceiver", "Perception", "State",
    "TrackedObject", "Variant", "approach_angle", "cluster", "cluster_features", "column_poc",
    "decide", "focus_error", "is_angled_wall", "outer_center", "poc", "polar_segments",
    "sanitize", "smooth",
]
