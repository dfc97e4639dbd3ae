"""The four VL53L5CX sensors of the deck: ray geometry, noise, validity.

Geometry. Each sensor sits ``offset`` metres from the body centre along its
own axis (yaw 0, 90, 180, 270 deg; thesis-notes section 1: 2-2.5 cm). A zone
is a square of the sensor's image plane: its sub-rays have the tangents of
their azimuth and elevation spread evenly over the zone (a flat SPAD array
behind a lens; a choice). Row 0 looks up, column 0 is leftmost (CCW-most),
as :mod:`catchme.policy.frames` fixes.

Reading. Closest-target mode: a zone reports the nearest sub-ray hit whose
target is within range. ``depth_mode`` picks what is reported: "perpendicular"
(the hit's depth along the sensor axis) or "slant" (distance along the ray).

Noise and validity (per zone, independent). Range noise is Gaussian with
sigma = ``noise_abs + noise_rel * d``. The range limit of a target scales with
the square root of its reflectance (the return signal falls as reflectance
/ d^2): ``limit = range_white * sqrt(rho / 0.88)``, 0.88 being the datasheet's
white target. Beyond ``limit`` a zone is invalid; approaching it, the valid
probability falls smoothly over ``limit_width``. Close to the sensor it
falls too (``near_drop`` at 0 m, linearly back to none at ``near_range``:
seen on the recorded panel, see docs/simulator.md). On top, every zone drops
out with probability ``p_dropout``. People: range limit and near-range loss
from the person of recording O16 (``person_reflectance``, ``person_near_drop``).

The noise and validity defaults are the fit to the real Approach recordings
(``catchme recordings validate-sensor``; docs/simulator.md), so the
tests in tests/test_sim_validate.py fail if either drifts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchme.policy.frames import FRAME_RATE, N_COLS, N_ROWS, SENSOR_ANGLES, ZONE_ANGLE
from catchme.eval.sim.world import NONE, PERSON, World, cast

WHITE = 0.88  # reflectance of the datasheet's white target


@dataclass(frozen=True)
class SensorParams:
    """Sensor-model parameters; each default's source is on its line."""

    rate: float = FRAME_RATE  # Hz, VL53L5CX 8x8 maximum (datasheet, thesis)
    latency: float = 0.085  # s, scene to policy: fitted stamp delay vs Vicon (docs/simulator.md)
    offset: float = 0.0225  # m, sensor from body centre (thesis-notes 1: 2-2.5 cm)
    subrays: int = 3  # sub-rays per zone side (3x3); choice
    depth_mode: str = "perpendicular"  # notes 1: several sources; see docs/recordings.md
    noise_abs: float = 0.0  # m, range noise floor: none in the still-drone fit (docs/simulator.md)
    noise_rel: float = 0.0061  # range noise per metre: still-drone frame-to-frame fit (docs/simulator.md)
    range_white: float = 3.5  # m, white target in the dark (datasheet via thesis-notes 1)
    limit_width: float = 0.55  # m, width of the validity fall-off before the limit; fitted
    p_dropout: float = 0.015  # probability a zone is invalid at random; fitted
    near_drop: float = 0.70  # invalid probability at 0 m of the near-range loss; fitted
    near_range: float = 0.95  # m, where the near-range loss ends; fitted
    min_range: float = 0.02  # m, nearer hits are invalid (datasheet minimum ranging)
    person_reflectance: float = 0.45  # range limit 2.5 m: person walking away in O16 (docs/simulator.md)
    person_near_drop: float = 0.0  # a person close up reads in nearly every zone (O16)
    person_mix_min: float = 0.0  # share of a zone a person part must fill to be reported; 0: off (body.py)
    incidence: str = "lambert"  # return ~ reflectance x cos(incidence) / d^2 ("lambert") or no angle ("none")
    trim_front_deg: float = 0.0  # deg, static deck tilt toward the front sensor (it looks down); none
    trim_left_deg: float = 0.0  # deg, static deck tilt toward the left sensor (it looks down); none


def zone_directions(subrays: int = 3) -> np.ndarray:
    """Unit sub-ray directions in one sensor's frame (x out, y left, z up).

    Parameters
    ----------
    subrays : int
        Sub-rays per zone side.

    Returns
    -------
    numpy.ndarray
        Shape (8, 8, subrays**2, 3); axis 0 row (0 top), axis 1 column (0 left).
    """
    half = np.tan(N_COLS / 2 * ZONE_ANGLE)
    # Tangent grid of the image plane: zone edges evenly spaced in tan().
    edges = np.linspace(half, -half, N_COLS + 1)
    frac = (np.arange(subrays) + 0.5) / subrays
    cen = edges[:-1, None] + (edges[1:, None] - edges[:-1, None]) * frac[None, :]
    ty = cen[None, :, None, :, None]  # column -> y tangent
    tz = cen[:, None, :, None, None]  # row -> z tangent
    ty, tz = np.broadcast_arrays(ty, tz)
    v = np.stack([np.ones_like(ty), ty, tz], axis=-1)[..., 0, :]
    v = v.reshape(N_ROWS, N_COLS, subrays * subrays, 3)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


class ToFDeck:
    """The four sensors, precomputed for fast casting.

    Parameters
    ----------
    params : SensorParams
        Sensor-model parameters.
    """

    def __init__(self, params: SensorParams):
        self.p = params
        local = zone_directions(params.subrays)  # (8, 8, S, 3)
        c, s = np.cos(SENSOR_ANGLES), np.sin(SENSOR_ANGLES)
        rot = np.zeros((4, 3, 3))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1
        if params.trim_front_deg or params.trim_left_deg:
            # A static hover tilt of the deck (the flight model's body stays level):
            # z toward the front sensor by trim_front, then toward the left one.
            a, b = np.radians(params.trim_front_deg), np.radians(params.trim_left_deg)
            ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
            rx = np.array([[1, 0, 0], [0, np.cos(b), np.sin(b)], [0, -np.sin(b), np.cos(b)]])
            rot = np.einsum("ij,kjl->kil", ry @ rx, rot)
        self.body_dirs = np.einsum("kij,rcsj->krcsi", rot, local)  # (4, 8, 8, S, 3)
        self.axes = rot[:, :, 0]  # sensor boresights in the body frame, (4, 3)
        self.body_origins = self.axes * params.offset  # (4, 3)
        self.n_sub = local.shape[2]
        # Rays sub-ray major, (S, 4 * 8 * 8): the closest-hit reduction then runs
        # over the first axis (numpy is slow at many tiny reductions).
        self.rays = np.moveaxis(self.body_dirs, 3, 0).reshape(-1, 3)
        self.ray_sensor = np.tile(np.repeat(np.arange(4), N_ROWS * N_COLS), self.n_sub)
        # No target of reflectance <= 1 is seen beyond this (m).
        self.max_range = params.range_white * np.sqrt(1.0 / WHITE) + 0.1
        # Depth of every ray along its sensor's axis per metre of ray: rotations
        # keep dot products, so this is fixed in the body frame.
        self.axis_cos = np.einsum("ri,ri->r", self.rays, self.axes[self.ray_sensor])

    def reach(self, reflectance):
        """Farthest slant distance (m) at which a surface of ``reflectance`` can
        be reported: its range limit over the smallest depth per metre of ray."""
        lim = self.p.range_white * np.sqrt(np.asarray(reflectance, float) / WHITE)
        if self.p.depth_mode == "perpendicular":
            lim = lim / self.axis_cos.min()
        return lim + 0.05

    def ideal(self, world: World, pose, people=None):
        """Noise-free frame set: closest in-range sub-ray hit per zone.

        Parameters
        ----------
        world : World
            Static geometry.
        pose : sequence of float
            (x, y, z, yaw, tilt_x, tilt_y): position (m), yaw (rad), and the
            tilts (rad) toward +x and +y world that the flight model reports.
        people : numpy.ndarray or None
            Cylinders (x, y, radius, z_top), shape (P, 4), or body parts
            (x, y, radius, z_bottom, z_top), shape (P, 5).

        Returns
        -------
        dist : numpy.ndarray
            Reported distance per zone (m), NaN when no in-range target, (4, 8, 8).
        limit : numpy.ndarray
            Range limit of the reported target (m), (4, 8, 8); ``inf`` where NaN.
        """
        dist, lim, _ = self.ideal_full(world, pose, people)
        return dist, lim

    def ideal_full(self, world: World, pose, people=None):
        """As :meth:`ideal`, plus a (4, 8, 8) mask of zones reporting a person."""
        x, y, z, yaw, tx, ty = pose
        r = attitude_matrix(yaw, tx, ty)
        dirs = self.rays @ r.T
        org4 = self.body_origins @ r.T + (x, y, z)
        org = org4[self.ray_sensor]
        lambert = self.p.incidence == "lambert"
        hit = cast(world, org, dirs, people, reach=self.reach, origin_points=org4, incidence=lambert)
        t, cls, refl = hit[:3]
        refl = np.where(cls == PERSON, self.p.person_reflectance, refl)
        if lambert:
            # A diffuse surface returns in proportion to the cosine of the
            # angle of incidence: the floor seen 20 deg below the horizon
            # returns a third of what it would face-on (docs/simulator.md).
            refl = refl * hit[3]
        elif self.p.incidence != "none":
            raise ValueError(f"sensor.incidence: expected 'lambert' or 'none', got {self.p.incidence!r}")
        limit = self.p.range_white * np.sqrt(np.where(cls == NONE, 0.0, refl) / WHITE)
        if self.p.depth_mode == "perpendicular":
            t = t * self.axis_cos
        elif self.p.depth_mode != "slant":
            raise ValueError(f"sensor.depth_mode: expected 'perpendicular' or 'slant', "
                             f"got {self.p.depth_mode!r}")
        shape = (self.n_sub, 4 * N_ROWS * N_COLS)
        t = t.reshape(shape)
        limit = limit.reshape(shape)
        t = np.where((t <= limit) & (t >= self.p.min_range), t, np.inf)
        cls = cls.reshape(shape)
        cols = np.arange(shape[1])
        if self.p.person_mix_min > 0:
            # Zone mixing at a body's edge: a person part filling less than
            # person_mix_min of the zone (a leg, an arm, the torso's rim) gives
            # too little of the zone's signal to be reported; the zone reports
            # what its other sub-rays see, or nothing.
            on = (cls == PERSON) & np.isfinite(t)
            thin = on.mean(axis=0) < self.p.person_mix_min
            t = np.where(on & thin[None, :], np.inf, t)
        k = np.argmin(t, axis=0)
        dist = t[k, cols].reshape(4, N_ROWS, N_COLS)
        lim = limit[k, cols].reshape(4, N_ROWS, N_COLS)
        person = (cls[k, cols] == PERSON).reshape(4, N_ROWS, N_COLS)
        bad = ~np.isfinite(dist)
        dist[bad] = np.nan
        lim[bad] = np.inf
        person &= ~bad
        return dist, lim, person

    def measure(self, world: World, pose, people, rng: np.random.Generator):
        """One noisy frame set, NaN invalid (see module docstring).

        Parameters
        ----------
        world, pose, people
            As for :meth:`ideal`.
        rng : numpy.random.Generator
            Source of the noise.

        Returns
        -------
        numpy.ndarray
            Shape (4, 8, 8), m.
        """
        d, lim, person = self.ideal_full(world, pose, people)
        return corrupt(d, lim, self.p, rng, person)


def corrupt(d, limit, p: SensorParams, rng: np.random.Generator, person=None):
    """Apply range noise, the soft range limit and random dropouts.

    Parameters
    ----------
    d : numpy.ndarray
        Ideal distances (m), NaN where no target.
    limit : numpy.ndarray
        Range limit of each zone's target (m).
    p : SensorParams
        Noise and validity parameters.
    rng : numpy.random.Generator
        Random source; always draws the same number of values for a shape,
        so the stream stays aligned whatever the scene.
    person : numpy.ndarray or None
        Mask of zones whose target is a person (their near-range loss is
        ``person_near_drop``); None: no person.

    Returns
    -------
    numpy.ndarray
        Noisy distances, NaN invalid, same shape as ``d``.
    """
    noise = rng.standard_normal(d.shape)
    u = rng.random(d.shape)
    out = d + noise * (p.noise_abs + p.noise_rel * np.nan_to_num(d))
    with np.errstate(invalid="ignore", over="ignore"):
        near = p.near_drop if person is None else np.where(person, p.person_near_drop, p.near_drop)
        p_valid = valid_probability(d, limit, p.p_dropout, p.limit_width, near, p.near_range)
        ok = np.isfinite(d) & (u < p_valid) & (out > p.min_range)
    return np.where(ok, out, np.nan)


def valid_probability(d, limit, p_dropout, width, near_drop, near_range):
    """Probability that a zone with a target at ``d`` (m) reports it.

    Parameters
    ----------
    d, limit : array_like
        Target distance and its range limit (m).
    p_dropout : float
        Random loss on the plateau.
    width : float
        Width of the logistic fall-off, centred half a width before ``limit`` (m).
    near_drop, near_range : float
        Near-range loss: ``near_drop`` at 0 m, falling linearly to 0 at ``near_range`` (m).

    Returns
    -------
    numpy.ndarray
    """
    d = np.asarray(d, float)
    with np.errstate(invalid="ignore", over="ignore"):
        z = (limit - 0.5 * width - d) / max(width / 4, 1e-9)
        far = 1 / (1 + np.exp(-np.clip(z, -50, 50)))
        near = near_drop * np.clip((near_range - d) / max(near_range, 1e-9), 0, 1)
        return np.where(d <= limit, (1 - p_dropout) * (1 - near) * far, 0.0)


def attitude_matrix(yaw, tilt_x, tilt_y):
    """Body-to-world rotation: yaw about z, then the thrust tilt.

    Parameters
    ----------
    yaw : float
        Heading (rad, CCW).
    tilt_x, tilt_y : float
        World-frame tilt (rad) of the thrust axis toward +x and +y; a drone
        accelerating forward pitches nose down, so the front sensors look
        down (why the tilt matters for the floor readings).

    Returns
    -------
    numpy.ndarray
        Shape (3, 3).
    """
    cy, sy = np.cos(yaw), np.sin(yaw)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ca, sa = np.cos(tilt_x), np.sin(tilt_x)
    ry = np.array([[ca, 0, sa], [0, 1, 0], [-sa, 0, ca]])  # z toward +x
    cb, sb = np.cos(tilt_y), np.sin(tilt_y)
    rx = np.array([[1, 0, 0], [0, cb, sb], [0, -sb, cb]])  # z toward +y
    return ry @ rx @ rz
