"""The thesis's heuristic control policy (thesis chapter 4), stage by stage."""
from policy.frames import (
    BODY_COLUMN_ANGLES, COLUMN_ANGLES, FRAME_SHAPE, ROW_ANGLES, SENSOR_ANGLES,
    SENSOR_NAMES, ZONE_ANGLE, sanitize,
)
from policy.types import HOVER, Command, Perception, State, TrackedObject, Variant
