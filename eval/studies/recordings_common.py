"""What the checks on the real recordings share: the cached run loader, the
Vicon pose at the ToF frames' times, the person frames of the O16 runs, and
the Poisson interval of a detection rate."""
from __future__ import annotations

import functools

import numpy as np

from catchme.eval.data import recordings
from catchme.eval.data.recordings import quat_to_matrix


SENSOR_OFFSET = 0.02  # m, forward sensor ahead of the Vicon body origin (notes: 2-2.5 cm)


@functools.lru_cache(maxsize=None)
def _load(name: str, root: str | None):
    return recordings.load_run(name, root)


def load_run(name: str, root=None):
    """``catchme.eval.data.recordings.load_run``, once per (run, folder): recordings are
    immutable (read-only arrays)."""
    return _load(name, None if root is None else str(root))


def quat_yaw(q: np.ndarray) -> np.ndarray:
    """Yaw (rad, CCW about z up) of quaternions (..., 4) w, x, y, z."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def pose_at(track, t: np.ndarray):
    """Vicon position (N, 3) and rotation (N, 3, 3) interpolated at ``t``.

    Nearest sample for the rotation (Vicon runs at 50 Hz, 20 ms apart).
    """
    pos = np.stack([np.interp(t, track.t, track.pos[:, k]) for k in range(3)], -1)
    idx = np.clip(np.searchsorted(track.t, t), 0, len(track.t) - 1)
    return pos, quat_to_matrix(track.quat[idx])


def poisson_interval(k, minutes):
    """Exact (Garwood) 95 % interval of a Poisson rate, per minute."""
    from scipy.stats import chi2
    lo = chi2.ppf(0.025, 2 * k) / 2 if k > 0 else 0.0
    return lo / minutes, chi2.ppf(0.975, 2 * k + 2) / 2 / minutes


def person_frames(rec, near=2.5, still=0.1, max_yaw_rate_deg=10.0, h=0.6):
    """O16: frames where something is closer than ``near`` m while the drone
    hovers still (Vicon speed < ``still`` m/s, |yaw rate| < 10 deg/s, above
    ``h`` m, high enough that the floor reads beyond ``near``). Vicon tracks only the drone in O16, so the person is inferred:
    the hovering drone does not move, so a near object there is the person
    (the static background is at about 2.8 m)."""
    d = rec.vicon["Drone"]
    pos, _ = pose_at(d, rec.t)
    speed = np.hypot(*np.gradient(pos[:, :2], rec.t, axis=0).T)
    yaw_rate = np.rad2deg(np.gradient(rec.yaw_at(rec.t), rec.t))
    closest = np.nanmin(np.nan_to_num(rec.frames, nan=np.inf).reshape(len(rec.t), -1), axis=1)
    return (pos[:, 2] > h) & (speed < still) & (np.abs(yaw_rate) < max_yaw_rate_deg) & (closest < near)


def near_in_time(t_hits, t_ref, window=1.0):
    """Which of ``t_hits`` lie within ``window`` s of any of ``t_ref``."""
    if len(t_ref) == 0:
        return np.zeros(len(t_hits), bool)
    j = np.clip(np.searchsorted(t_ref, t_hits), 1, len(t_ref) - 1)
    gap = np.minimum(np.abs(t_hits - t_ref[j - 1]), np.abs(t_hits - t_ref[j]))
    return gap <= window
