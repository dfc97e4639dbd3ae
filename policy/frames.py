"""Frame conventions of the four-sensor ToF deck.

A *frame set* is a float array of shape (4, 8, 8) in metres:

- axis 0, the sensor, in the order front, left, back, right (``SENSOR_ANGLES``:
  0, 90, 180, 270 deg, counter-clockwise from the drone's front);
- axis 1, the row: row 0 is the top row, row 7 the bottom row;
- axis 2, the column: column 0 is the leftmost as seen from the drone looking
  out through that sensor.

An invalid zone is NaN. Angles are in radians and counter-clockwise positive
(the body frame is x forward, y left, z up), so column 0 has the largest
(most counter-clockwise) angle: ``COLUMN_ANGLES[j] = (3.5 - j) * ZONE_ANGLE``.
Likewise row 0 looks up: ``ROW_ANGLES[i] = (3.5 - i) * ZONE_ANGLE`` is the
elevation of row ``i``.

This module is the one home of the deck's facts (frame rate, sensor yaws,
field of view): every other module, and the generated C, takes them from here.
"""
from __future__ import annotations

import numpy as np

N_SENSORS = 4
N_ROWS = 8
N_COLS = 8
FRAME_SHAPE = (N_SENSORS, N_ROWS, N_COLS)

#: Frame rate (Hz): the VL53L5CX's maximum at 8x8 (datasheet, thesis), every sensor.
FRAME_RATE = 15.0
#: Frame period (s), the heuristic's control period and the MPC's step.
FRAME_PERIOD = 1.0 / FRAME_RATE

FRONT, LEFT, BACK, RIGHT = range(N_SENSORS)
SENSOR_NAMES = ("front", "left", "back", "right")
#: Sensor yaw in the body frame (thesis Table 4.1), deg, CCW from the front.
SENSOR_ANGLES_DEG = (0.0, 90.0, 180.0, 270.0)
SENSOR_ANGLES = np.deg2rad(SENSOR_ANGLES_DEG)  # rad

#: Field of view of a sensor (deg; 8 columns of 5.625 deg), and in rad.
FOV_DEG = 45.0
FOV = np.deg2rad(FOV_DEG)
HALF_FOV = FOV / 2  # rad, 22.5 deg either side of a sensor's axis
ZONE_ANGLE = FOV / N_COLS  # 5.625 deg
# Column azimuth within a sensor, rad; column 0 is leftmost (CCW-most).
COLUMN_ANGLES = (3.5 - np.arange(N_COLS)) * ZONE_ANGLE
# Row elevation within a sensor, rad; row 0 looks up.
ROW_ANGLES = (3.5 - np.arange(N_ROWS)) * ZONE_ANGLE

# Azimuth of every one of the 32 columns in the body frame, shape (4, 8), rad in [0, 2 pi).
BODY_COLUMN_ANGLES = np.mod(SENSOR_ANGLES[:, None] + COLUMN_ANGLES[None, :], 2 * np.pi)


def sanitize(frames, max_range: float = 4.0, zero_is_valid: bool = False) -> np.ndarray:
    """Return a clean (4, 8, 8) float array: every zone that is not a finite
    distance in ``(0, max_range]`` becomes NaN.

    Accepts anything: ``None``, wrong shapes, -1 markers (the thesis's invalid
    value), infinities, strings. A missing or malformed frame set becomes an
    all-invalid one, so the policy never sees garbage and never crashes on it.

    Parameters
    ----------
    frames : array_like or None
        Candidate frame set of shape (4, 8, 8) in metres.
    max_range : float
        Readings beyond this are treated as invalid (m).
    zero_is_valid : bool
        Keep readings of exactly 0 m (the C app keeps every status-5/9
        reading, 0 mm included; ``HeuristicSettings.inputs.zero_is_valid``).

    Returns
    -------
    numpy.ndarray
        Shape (4, 8, 8), float64, NaN where invalid.
    """
    if frames is None:
        return np.full(FRAME_SHAPE, np.nan)
    try:
        arr = np.asarray(frames, dtype=float)
    except (TypeError, ValueError):
        return np.full(FRAME_SHAPE, np.nan)
    if arr.shape != FRAME_SHAPE:
        return np.full(FRAME_SHAPE, np.nan)
    # NaN fails every comparison; +-inf fail one of them unless max_range is inf
    ok = ((arr >= 0.0) if zero_is_valid else (arr > 0.0)) & (arr <= max_range)
    if not np.isfinite(max_range):
        ok &= np.isfinite(arr)
    return np.where(ok, arr, np.nan)
