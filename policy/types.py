"""Data types shared by the heuristic, the MPC and the evaluation."""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Command:
    """A hover setpoint: body-frame planar velocity and yaw rate.

    Attributes
    ----------
    vx, vy : float
        Body-frame velocity (m/s), x forward, y left.
    yaw_rate : float
        Yaw rate (rad/s), counter-clockwise positive.
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.yaw_rate])


HOVER = Command(0.0, 0.0, 0.0)


class State(enum.Enum):
    """The heuristic's state machine (thesis Figure 4.1)."""

    SEARCH = "search"
    FOCUS = "focus"


class Variant(enum.Enum):
    """Policy variants the thesis tested (thesis-notes section 3)."""

    FULL = "full"  # SEARCH/FOCUS + basic avoidance (open-space test)
    SEARCH_ONLY = "search"  # detection test: rotate, switch to FOCUS, no motion
    FOCUS_ONLY = "focus"  # focus test: SEARCH/FOCUS with the yaw PID, no translation
    AVOID_ONLY = "avoid"  # avoidance tests, maze, cage: basic avoidance alone


@dataclass(frozen=True)
class TrackedObject:
    """The moving object the policy focuses on, as seen at one frame.

    Attributes
    ----------
    sensor : int
        Index of the moving-object sensor (0 front, 1 left, 2 back, 3 right).
    bearing : float
        Body-frame azimuth of the object's centre column (rad, CCW).
    distance : float
        Distance to the object (m): the cluster's minimum reading.
    position : numpy.ndarray
        Body-frame position (x, y) in metres, shape (2,).
    velocity : numpy.ndarray
        Body-frame velocity estimate (vx, vy) in m/s, shape (2,), yaw-compensated
        finite difference of consecutive positions (zero when unknown).
    centre_col : int
        The object's centre column in its sensor (thesis outward rounding).
    """

    sensor: int
    bearing: float
    distance: float
    position: np.ndarray
    velocity: np.ndarray
    centre_col: int


@dataclass(frozen=True)
class Perception:
    """What the perception stages make of one frame set; the heuristic's
    decision and the MPC both start from it.

    Attributes
    ----------
    frames : numpy.ndarray
        Sanitised frame set, shape (4, 8, 8), NaN invalid.
    column_min, column_mean : numpy.ndarray
        Per-column minimum and mean valid distance, shape (4, 8), NaN if none.
    column_poc : numpy.ndarray
        Column PoC (eq. 4.10/4.12, 80/20 weighting), shape (4, 8).
    segments : numpy.ndarray
        Raw 32-segment polar PoC array (blind segments at ``blind_poc``), shape (32,).
    smoothed : numpy.ndarray
        Smoothed polar PoC array, shape (32,).
    free_distance : numpy.ndarray
        Per segment, the smallest valid column-minimum distance mapped to it
        (m), shape (32,); ``inf`` where nothing was seen and NaN for blind segments.
    blind : numpy.ndarray
        Boolean mask of blind segments, shape (32,).
    tracked : TrackedObject or None
        The moving object in focus, if any.
    """

    frames: np.ndarray
    column_min: np.ndarray
    column_mean: np.ndarray
    column_poc: np.ndarray
    segments: np.ndarray
    smoothed: np.ndarray
    free_distance: np.ndarray
    blind: np.ndarray
    tracked: TrackedObject | None = None
