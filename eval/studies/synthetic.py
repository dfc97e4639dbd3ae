"""A minimal, noise-free synthetic scene for the demo and the policy's tests:
a rectangular room, vertical cylinders for people, one ray per zone centre;
and random frame sequences for the detector (``random_sequences``).

The full sensor model (sub-rays, noise, range limits, latency) is the
simulator's (``catchme.eval.sim``); this one only has to be exact and small.
"""
from __future__ import annotations

import numpy as np

from catchme.policy.frames import COLUMN_ANGLES, ROW_ANGLES, SENSOR_ANGLES

MAX_RANGE = 4.0


def _ray_cylinder(o, d, c, r):
    """Distance along unit 2-D rays d (n, 2) from o to a circle (c, r); inf if missed."""
    oc = o - c
    b = d @ oc
    disc = b * b - (oc @ oc - r * r)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def render(drone_xy, yaw, room=(7.0, 7.0), people=(), hover=1.0, ceiling=3.0, max_range=MAX_RANGE):
    """Slant ranges of every zone's centre ray, shape (4, 8, 8), NaN beyond range.

    Parameters
    ----------
    drone_xy : (2,) array_like
        Drone position (m); the room spans ``[0, w] x [0, h]``.
    yaw : float
        Drone yaw (rad, CCW).
    room : (float, float)
        Room width and depth (m).
    people : sequence of (x, y, radius)
        Vertical cylinders, floor to above the drone.
    hover, ceiling : float
        Drone height and ceiling height (m).
    """
    o = np.asarray(drone_xy, float)
    az = yaw + SENSOR_ANGLES[:, None] + COLUMN_ANGLES[None, :]  # (4, 8)
    d = np.stack([np.cos(az), np.sin(az)], axis=-1).reshape(-1, 2)  # (32, 2)
    w, h = room
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(d[:, 0] > 0, (w - o[0]) / d[:, 0], np.where(d[:, 0] < 0, -o[0] / d[:, 0], np.inf))
        ty = np.where(d[:, 1] > 0, (h - o[1]) / d[:, 1], np.where(d[:, 1] < 0, -o[1] / d[:, 1], np.inf))
    horiz = np.minimum(tx, ty)
    for x, y, r in people:
        horiz = np.minimum(horiz, _ray_cylinder(o, d, np.array([x, y]), r))
    horiz = horiz.reshape(4, 1, 8)
    el = ROW_ANGLES[None, :, None]
    cos_el, sin_el = np.cos(el), np.sin(el)
    with np.errstate(divide="ignore"):
        slant_wall = horiz / cos_el
        slant_vert = np.where(sin_el < 0, hover / -sin_el, (ceiling - hover) / np.maximum(sin_el, 1e-12))
    slant = np.minimum(slant_wall, slant_vert)
    return np.where(slant <= max_range, slant, np.nan)


def _blob_frame(rng, d: float, size: int, background: float | None) -> np.ndarray:
    """An (8, 8) frame: a size x size blob at distance d over a background
    (None: invalid zones)."""
    f = np.full((8, 8), np.nan if background is None else background)
    if background is not None:
        f = f + rng.normal(0, 0.01, (8, 8))
    if size > 0:
        r, c = rng.integers(0, 9 - size, 2)
        f[r:r + size, c:c + size] = d + rng.normal(0, 0.005, (size, size))
    return f


def random_sequences(rng: np.random.Generator, n_frames: int) -> list[np.ndarray]:
    """Random four-sensor frame sequences for the detector.

    Per sensor a static, a drifting or a walking object (0-3 m/s at 15 Hz), an
    object that flickers out (gated away: too small, floor, or nothing), or two
    objects at different distances taking turns. The inputs of the
    differential tests against the thesis's C app (tests/test_policy_thesis_c.py)
    and of the C step's equivalence (``catchme.eval.studies.step_equivalence``).

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of randomness (the same seed gives the same sequences).
    n_frames : int
        The sequences hold at least this many frame sets in all.

    Returns
    -------
    list of numpy.ndarray
        Sequences of 20 to 89 frame sets, each of shape (L, 4, 8, 8): distances
        in (0.01, 3.99) m, NaN for invalid zones, float32 values held as float64.
    """
    out, total = [], 0
    while total < n_frames:
        length = int(rng.integers(20, 90))
        seq = np.empty((length, 4, 8, 8))
        for s in range(4):
            kind = rng.integers(0, 5)
            d = rng.uniform(0.3, 2.8)
            v = rng.uniform(0.0, 3.0) / 15 * rng.choice([-1, 1])
            size = int(rng.integers(3, 7))
            bg = None if rng.random() < 0.4 else rng.uniform(3.2, 3.99)
            p_gone = rng.choice([0.0, 0.05, 0.3]) if kind != 0 else 0.0
            d2 = d + rng.uniform(0.3, 1.5)
            for t in range(length):
                if kind == 1:  # walking, bouncing inside the range
                    d += v
                    if not 0.2 < d < 2.95:
                        v, d = -v, float(np.clip(d, 0.2, 2.95))
                elif kind == 2:  # drifting slowly with noise
                    d = float(np.clip(d + rng.normal(0, 0.03), 0.2, 2.95))
                elif kind == 3:  # two objects taking turns
                    d, d2 = (d2, d) if rng.random() < 0.3 else (d, d2)
                if rng.random() < p_gone:
                    seq[t, s] = _blob_frame(rng, d, int(rng.choice([0, 2])), bg)
                else:
                    seq[t, s] = _blob_frame(rng, min(d, 2.95), size, bg)
            if kind == 4:  # a sensor without objects: background or nothing
                seq[:, s] = rng.uniform(3.0, 3.99) if rng.random() < 0.5 else np.nan
        seq = np.clip(seq, 0.01, 3.99)
        if rng.random() < 0.5:
            seq = np.round(seq * 1000) / 1000
        out.append(np.asarray(seq, dtype=np.float32).astype(np.float64))  # float32 values, as the drone's
        total += length
    return out
