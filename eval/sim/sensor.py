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

import ctypes
import math
from dataclasses import dataclass

import numpy as np

from catchme.policy.frames import FRAME_RATE, N_COLS, N_ROWS, SENSOR_ANGLES, ZONE_ANGLE
from catchme.eval.sim import native as _native
from catchme.eval.sim.world import CEILING, FLOOR, NONE, PERSON, WALL, World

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
    native : bool or None
        Cast with the compiled library (:mod:`catchme.eval.sim.native`, the
        same frames to the last bit): True requires it, False casts with
        numpy, None (default) follows ``CATCHME_SIM_NATIVE`` (unset: compiled
        where a C compiler works). ``cast_path`` says which runs.
    """

    def __init__(self, params: SensorParams, native: bool | None = None):
        self.p = params
        if native is None:
            self.cast_path = _native.path()
        elif native:
            _native.library()  # NativeUnavailable (one line) when it cannot be built
            self.cast_path = _native.NATIVE
        else:
            self.cast_path = _native.NUMPY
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
        # Rays sub-ray major, (S * 4 * 8 * 8, 3), as the directions are rotated.
        self.rays = np.moveaxis(self.body_dirs, 3, 0).reshape(-1, 3)
        self.ray_sensor = np.tile(np.repeat(np.arange(4), N_ROWS * N_COLS), self.n_sub)
        # No target of reflectance <= 1 is seen beyond this (m).
        self.max_range = params.range_white * np.sqrt(1.0 / WHITE) + 0.1
        # Depth of every ray along its sensor's axis per metre of ray: rotations
        # keep dot products, so this is fixed in the body frame.
        self.axis_cos = np.einsum("ri,ri->r", self.rays, self.axes[self.ray_sensor])
        # The caster works sensor major, (4, S * 64): a sensor's rays are one row,
        # so a face, box top or body part is cast only against the sensors that
        # can see it. ``order`` takes the rotated rays into that layout.
        zones = N_ROWS * N_COLS
        self.order = (np.arange(self.n_sub)[None, :, None] * 4 * zones
                      + np.arange(4)[:, None, None] * zones + np.arange(zones)[None, None, :]).reshape(4, -1)
        self.axis_cos4 = self.axis_cos[self.order]
        self.zone_base = np.arange(4)[:, None] * self.order.shape[1] + np.arange(zones)[None, :]
        # Corners of each sensor's field of view (zone edges), body frame (4, 4, 3):
        # every ray's floor-plan direction lies within their angular hull.
        half = np.tan(N_COLS / 2 * ZONE_ANGLE)
        corner = np.array([[1.0, sy * half, sz * half] for sy in (1, -1) for sz in (1, -1)])
        self.fan_dirs = np.concatenate([self.axes, np.einsum("kij,cj->kci", rot, corner).reshape(-1, 3)])
        self._room_of = None

    def _room(self, world: World) -> "_Room":
        """The static part of ``world``'s cast for this deck (kept for the last world)."""
        if self._room_of is None or self._room_of[0] is not world:
            self._room_of = (world, _Room(world, self.reach))
        return self._room_of[1]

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
        if self.cast_path == _native.NATIVE:
            return self._ideal_native(world, pose, people)
        return self._ideal_numpy(world, pose, people)

    def _ideal_native(self, world: World, pose, people=None):
        """:meth:`_ideal_numpy` in C (tofcast.c): the rotation and the room's
        tables as numpy computes them, the rest compiled, operation for operation."""
        nat = self._cast_native(world, pose, people)
        return nat.dist.copy(), nat.lim.copy(), nat.person.copy()

    def _cast_native(self, world: World, pose, people) -> "_NativeRoom":
        """Cast into the compiled room's buffers (``dist``, ``lim``, ``person``)."""
        nat = self._room(world).native(self)
        x, y, z, yaw, tx, ty = pose
        if nat.pose_in_c:  # the products below, checked to the bit against them (_NativeRoom)
            nat.pose(math.cos(yaw), math.sin(yaw), math.cos(tx), math.sin(tx), math.cos(ty), math.sin(ty),
                     x, y, z, nat.a_rays, nat.n_rays, nat.a_body, nat.a_r, nat.a_dirs, nat.a_org4)
            org4 = nat.org4
        else:
            org4 = self._pose_numpy(nat, pose)
        if people is None or not len(people):
            pp, n_pp, cols = None, 0, 0
        else:
            pp = np.ascontiguousarray(people, dtype=float)
            n_pp, cols = pp.shape
            pp = pp.__array_interface__["data"][0]
        if nat.frame(nat.cfg, nat.a_dirs, nat.a_org4, nat.a_r, pp, n_pp, cols, None, 0, *nat.a_out):
            # a face within 1e-9 m of its reach: world.cast's own numpy arithmetic decides
            keep = np.ascontiguousarray(self._room(world).within_reach(org4), dtype=np.int64)
            nat.frame(nat.cfg, nat.a_dirs, nat.a_org4, nat.a_r, pp, n_pp, cols,
                      keep.__array_interface__["data"][0], len(keep), *nat.a_out)
        return nat

    def _pose_numpy(self, nat, pose):
        """The attitude matrix, the rays and the origins at ``pose`` into the
        compiled room's buffers, with numpy's products; the origins."""
        x, y, z, yaw, tx, ty = pose
        r = attitude_matrix(yaw, tx, ty)
        np.matmul(self.rays, r.T, out=nat.dirs)
        org4 = np.matmul(self.body_origins, r.T, out=nat.org4)
        xyz = nat.xyz
        xyz[0], xyz[1], xyz[2] = x, y, z
        org4 += xyz
        nat.r[...] = r
        return org4

    def _ideal_numpy(self, world: World, pose, people=None):
        """:meth:`ideal_full` with numpy: the reference of the compiled cast."""
        lambert = self.p.incidence == "lambert"
        # Reflectance of each ray's target (a person's: person_reflectance).
        t, cls, refl, cosi = self._cast(world, pose, people, lambert)
        if lambert:
            # A diffuse surface returns in proportion to the cosine of the
            # angle of incidence: the floor seen 20 deg below the horizon
            # returns a third of what it would face-on (docs/simulator.md).
            refl = refl * cosi
        elif self.p.incidence != "none":
            raise ValueError(f"sensor.incidence: expected 'lambert' or 'none', got {self.p.incidence!r}")
        limit = self.p.range_white * np.sqrt(refl / WHITE)
        if self.p.depth_mode == "perpendicular":
            t = t * self.axis_cos4
        elif self.p.depth_mode != "slant":
            raise ValueError(f"sensor.depth_mode: expected 'perpendicular' or 'slant', "
                             f"got {self.p.depth_mode!r}")
        t = np.where((t <= limit) & (t >= self.p.min_range), t, np.inf)
        shape = (4, self.n_sub, N_ROWS * N_COLS)  # sensor, sub-ray, zone
        t = t.reshape(shape)
        limit = limit.reshape(shape)
        cls = cls.reshape(shape)
        if self.p.person_mix_min > 0:
            # Zone mixing at a body's edge: a person part filling less than
            # person_mix_min of the zone (a leg, an arm, the torso's rim) gives
            # too little of the zone's signal to be reported; the zone reports
            # what its other sub-rays see, or nothing.
            on = (cls == PERSON) & np.isfinite(t)
            thin = on.mean(axis=1) < self.p.person_mix_min
            t = np.where(on & thin[:, None, :], np.inf, t)
        # The closest sub-ray of each zone, as a flat index.
        k = (np.argmin(t, axis=1) * (N_ROWS * N_COLS) + self.zone_base).ravel()
        dist = t.ravel()[k].reshape(4, N_ROWS, N_COLS)
        lim = limit.ravel()[k].reshape(4, N_ROWS, N_COLS)
        person = (cls.ravel()[k] == PERSON).reshape(4, N_ROWS, N_COLS)
        bad = dist == np.inf  # (no NaN here)
        dist[bad] = np.nan
        lim[bad] = np.inf
        person &= ~bad
        return dist, lim, person

    def _fan(self, r):
        """Each sensor's field of view in the floor plan at attitude ``r``, as
        the unit normals (4, 3, 2) of three half-planes through the sensor
        that hold every ray: inside its right and left edges, and in front.
        A sensor tilted so far that no half-plane holds its rays has zero
        normals (it culls nothing). Plain floats: only a bound, never a hit."""
        v = (self.fan_dirs @ r.T).tolist()  # the 4 axes, then the 4 x 4 corners
        normals = []
        for k in range(4):
            phi = math.atan2(v[k][1], v[k][0])
            half = max(abs((math.atan2(y, x) - phi + math.pi) % (2 * math.pi) - math.pi)
                       for x, y, _ in v[4 + 4 * k:8 + 4 * k]) + _MARGIN
            if half < 0.5 * math.pi - 1e-3:
                a, b = phi + 0.5 * math.pi - half, phi - 0.5 * math.pi + half
                normals.append(((math.cos(a), math.sin(a)), (math.cos(b), math.sin(b)),
                                (math.cos(phi), math.sin(phi))))
            else:
                normals.append(((0.0, 0.0),) * 3)
        return np.array(normals)

    def _cast(self, world: World, pose, people, incidence):
        """Closest hit of every ray: :func:`catchme.eval.sim.world.cast` for the
        four sensors at ``pose``, each face, box top and body part cast only
        against the sensors whose field of view holds it (the others cannot
        hit it), sensor major.

        Returns
        -------
        t, cls, refl, cosi : numpy.ndarray
            As :func:`~catchme.eval.sim.world.cast`'s, shape (4, S * 64), but a
            person's reflectance is ``person_reflectance``; ``cosi`` None
            without ``incidence``. Where ``t`` is inf the others are
            unspecified (a zone never reports such a ray).
        """
        x, y, z, yaw, tx, ty = pose
        r = attitude_matrix(yaw, tx, ty)
        dirs = self.rays @ r.T
        org4 = self.body_origins @ r.T + (x, y, z)
        room = self._room(world)
        dx, dy, dz = dirs.reshape(self.n_sub, 4, -1, 3).transpose(3, 1, 0, 2).reshape(3, 4, -1)
        oz = org4[:, 2:3]
        zs = org4[:, 2].tolist()
        zmin, zmax = min(zs), max(zs)
        pp = None if people is None or not len(people) else np.asarray(people, float)
        fan = None
        blocks = []  # (sensors, t, targets, cos) of the faces, box tops and parts cast
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            # Floor and ceiling planes, skipped where they are out of reach; a
            # ray can meet only one of them.
            floor = zmin - world.floor < room.floor_reach
            ceiling = world.ceiling is not None and world.ceiling - zmax < room.ceiling_reach
            down = dz < 0
            if floor or ceiling:
                t = np.where(down, world.floor - oz if floor else np.nan,
                             world.ceiling - oz if ceiling else np.nan) / dz
                # No hit along a level ray, nor at a plane out of reach (NaN).
                np.copyto(t, np.inf, where=(dz == 0) if floor and ceiling else np.isnan(t) | (dz == 0))
                win = np.where(down, 0, 1)  # the hit's row of the target tables
            else:
                t = np.full(dx.shape, np.inf)
                win = np.zeros(dx.shape, np.intp)
            cosi = np.abs(dz) if incidence else None  # floor, ceiling and box tops
            # Vertical faces: solve o + t d = p + s (q - p) in the floor plan,
            # for the faces within reach (the test world.cast makes) seen by each sensor.
            if room.n_walls:
                kw = room.within_reach(org4)
                if len(kw):
                    fan = self._fan(r)
                    wi, ki = np.nonzero(_segments_seen(room.seg[kw], org4, fan))
                    if len(wi):
                        j = kw[wi]
                        ddx, ddy = dx[ki], dy[ki]
                        ex, ey = room.ex[j, None], room.ey[j, None]
                        wx = (room.px[j] - org4[ki, 0])[:, None]
                        wy = (room.py[j] - org4[ki, 1])[:, None]
                        # In place where it keeps each operation's operands: fewer
                        # temporaries (the arithmetic is world.cast's, term by term).
                        den = ddx * ey
                        den -= ddy * ex
                        tw = (wx * ey - wy * ex) / den
                        sw = wx * ddy
                        sw -= wy * ddx
                        sw /= den
                        zw = tw * dz[ki]
                        zw += org4[ki, 2:3]
                        ok = tw > 1e-9
                        ok &= sw >= 0
                        ok &= sw <= 1
                        ok &= zw >= room.zlo[j, None]
                        ok &= zw <= room.zhi[j, None]
                        np.copyto(tw, np.inf, where=~ok)
                        # |cos| to the face's unit normal in the plan; rays are unit vectors
                        cw = np.abs(den, out=den) / room.el[j, None] if incidence else None
                        blocks.append((ki, tw, 2 + j, cw))
            # Box tops: horizontal rectangles, seen from above.
            if room.n_tops:
                if fan is None:
                    fan = self._fan(r)
                fx = org4[None, :, 0] - room.tops[:, 0:1]
                fy = org4[None, :, 1] - room.tops[:, 1:2]
                above = org4[None, :, 2] > room.tops[:, 5:6]
                ti, ki = np.nonzero(above & _circles_seen(fx, fy, room.top_radius[:, None], fan))
                if len(ti):
                    cx, cy, hx, hy, _, zt = (room.tops[ti, q, None] for q in range(6))
                    ddz = dz[ki]
                    tt = np.where(ddz < 0, (zt - org4[ki, 2:3]) / ddz, np.inf)
                    px = org4[ki, 0:1] + tt * dx[ki] - cx
                    py = org4[ki, 1:2] + tt * dy[ki] - cy
                    ct, st = room.top_cos[ti, None], room.top_sin[ti, None]
                    inside = (np.abs(ct * px + st * py) <= hx) & (np.abs(-st * px + ct * py) <= hy)
                    tt = np.where(inside & (tt > 0), tt, np.inf)
                    blocks.append((ki, tt, room.n_static - room.n_tops + ti, np.abs(ddz) if incidence else None))
            # People: vertical cylinders, hit from outside only (inside is a crash).
            if pp is not None:
                if fan is None:
                    fan = self._fan(r)
                fx = org4[None, :, 0] - pp[:, 0:1]  # (P, 4)
                fy = org4[None, :, 1] - pp[:, 1:2]
                c2 = fx * fx + fy * fy - pp[:, 2:3] ** 2
                pi, ki = np.nonzero((c2 > 0) & _circles_seen(fx, fy, pp[:, 2:3], fan))
                if len(pi):
                    ddx, ddy = dx[ki], dy[ki]
                    a = ddx ** 2 + ddy ** 2
                    fxm, fym = fx[pi, ki, None], fy[pi, ki, None]
                    b = fxm * ddx + fym * ddy
                    disc = b * b - a * c2[pi, ki, None]
                    tp = (-b - np.sqrt(disc)) / a  # NaN where the ray misses (disc < 0)
                    zp = org4[ki, 2:3] + tp * dz[ki]
                    lo, hi = (pp[pi, 3:4], pp[pi, 4:5]) if pp.shape[1] >= 5 else (world.floor, pp[pi, 3:4])
                    tp = np.where((tp > 0) & (zp >= lo) & (zp <= hi), tp, np.inf)
                    cp = None
                    if incidence:  # radial normal at the hit: (hit - axis) / radius, in the plan
                        rp = pp[pi, 2:3]
                        nx = (fxm + tp * ddx) / rp
                        ny = (fym + tp * ddy) / rp
                        cp = np.abs(nx * ddx + ny * ddy)
                    blocks.append((ki, tp, room.n_static + pi, cp))
            if blocks:
                _merge(t, win, cosi, blocks)
        cls, refl = room.tables(0 if pp is None else len(pp), self.p.person_reflectance)
        return t, cls[win], refl[win], cosi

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
        if self.cast_path == _native.NATIVE:
            return self._measure_native(world, pose, people, rng)
        d, lim, person = self.ideal_full(world, pose, people)
        return corrupt(d, lim, self.p, rng, person)

    def _measure_native(self, world: World, pose, people, rng: np.random.Generator):
        """:meth:`measure` with the compiled cast and :func:`corrupt`'s arithmetic
        in C around numpy's exp (the same draws, the same frame to the last bit)."""
        nat = self._cast_native(world, pose, people)
        # _noise_draws's draws, into the room's buffers (the same values: the generator fills them alike)
        rng.standard_normal(out=nat.noise)
        rng.random(out=nat.u)
        lib = nat.lib
        lib.tof_noise_arg(nat.k_arg, nat.a_out[0], nat.a_out[1], nat.a_exp, 4 * N_ROWS * N_COLS)
        np.exp(nat.exp, out=nat.exp)
        lib.tof_noise(nat.k_noise, *nat.a_out, nat.a_noise, nat.a_u, nat.a_exp, nat.a_noisy, 4 * N_ROWS * N_COLS)
        return nat.noisy.copy()

    def skip(self, rng: np.random.Generator):
        """Draw from ``rng`` what :meth:`measure` draws, for a frame nobody
        reads: the next frame's noise is then the same as if it had been measured."""
        _noise_draws(rng, (4, N_ROWS, N_COLS))


#: Slack (rad) of the field-of-view tests: a face or part is cast against a
#: sensor unless it lies this far outside the sensor's fan of rays.
_MARGIN = 1e-6


def _merge(t, win, cosi, blocks):
    """Keep, in place, the nearest hit of each ray among the current one
    (floor or ceiling) and the blocks' (rows of ``t`` cast against a face,
    box top or body part, in target order); ties keep the earlier target, as
    :func:`catchme.eval.sim.world.cast` does. The blocks' rows go in layers,
    a sensor's n-th row in layer n."""
    count, ranks = [0, 0, 0, 0], []
    for b in blocks:
        rank = []
        for k in b[0].tolist():
            rank.append(count[k])
            count[k] += 1
        ranks.append(rank)
    layers = max(count)
    lt = np.full((layers,) + t.shape, np.inf)
    li = np.zeros((layers, t.shape[0], 1), np.intp)
    lc = None if cosi is None else np.empty_like(lt)
    for (ks, tb, items, cb), rank in zip(blocks, ranks):
        lt[rank, ks] = tb
        li[rank, ks, 0] = items
        if cosi is not None:
            lc[rank, ks] = cb
    for n in range(layers):
        better = lt[n] < t
        np.minimum(t, lt[n], out=t)  # the same as taking the better ones: no NaN, no signed zero tie
        win[...] = np.where(better, li[n], win)
        if cosi is not None:
            cosi[...] = np.where(better, lc[n], cosi)


def _segments_seen(seg, org4, normals):
    """Whether any ray of each sensor can meet each floor-plan segment, (W, 4):
    no half-plane of the sensor's fan (:meth:`ToFDeck._fan`) leaves both
    ends outside."""
    q = seg[:, :, None, :] - org4[None, None, :, :2]  # (W, 2 ends, 4, 2)
    side = q[..., None, 0] * normals[..., 0] + q[..., None, 1] * normals[..., 1]  # (W, 2, 4, 3)
    return ~(side < -1e-9).all(axis=1).any(axis=-1)


def _circles_seen(fx, fy, radius, normals):
    """Whether any ray of each sensor can meet each floor-plan circle, (N, 4);
    ``fx, fy`` are the sensors' offsets from the centres, (N, 4), ``radius``
    (N, 1): no half-plane of the fan leaves the whole circle outside."""
    side = fx[..., None] * normals[..., 0] + fy[..., None] * normals[..., 1]  # (N, 4, 3)
    return ~(side > radius[..., None] + 1e-9).any(axis=-1)


class _Room:
    """The static part of a world's cast for one deck: faces, box tops, the
    reach tests' limits, and the target tables whose rows are the floor, the
    ceiling, the faces, the box tops, then (per frame) the body parts, and
    last "none"."""

    def __init__(self, world: World, reach):
        self.world_planes = (world.floor, world.ceiling)
        self.floor_reach = reach(world.floor_reflectance)
        self.ceiling_reach = None if world.ceiling is None else reach(world.ceiling_reflectance)
        seg = np.asarray(world.seg, float).reshape(-1, 2, 2)
        self.seg, self.n_walls = seg, len(seg)
        self.p = seg[:, 0]
        self.e = seg[:, 1] - self.p
        self.ee = np.maximum((self.e * self.e).sum(axis=1), 1e-12)
        self.px, self.py = self.p[:, 0].copy(), self.p[:, 1].copy()
        self.ex, self.ey = self.e[:, 0].copy(), self.e[:, 1].copy()
        self.zlo, self.zhi = np.asarray(world.zlo, float), np.asarray(world.zhi, float)
        wr = np.asarray(world.reflectance, float)
        self.wall_reach = reach(wr) if len(seg) else np.zeros(0)
        self._reach_rows = list(zip(*(a.tolist() for a in (self.px, self.py, self.ex, self.ey, self.ee,
                                                              self.wall_reach))))
        el = np.hypot(self.ex, self.ey)
        self.el = np.where(el > 0, el, 1.0)
        tops = np.asarray(world.tops, float).reshape(-1, 6)
        self.tops, self.n_tops = tops, len(tops)
        self.top_cos = np.array([np.cos(yaw) for yaw in tops[:, 4]])
        self.top_sin = np.array([np.sin(yaw) for yaw in tops[:, 4]])
        self.top_radius = np.hypot(tops[:, 2], tops[:, 3]) * (1 + 1e-9) + 1e-9
        self.n_static = 2 + len(seg) + len(tops)
        self.cls = np.array([FLOOR, CEILING] + [WALL] * (len(seg) + len(tops)) + [NONE])
        self.refl = np.concatenate([[world.floor_reflectance, world.ceiling_reflectance], wr,
                                    np.asarray(world.top_reflectance, float).reshape(-1), [np.nan]])
        self._tables = {}
        self._native = None

    def native(self, deck: "ToFDeck") -> "_NativeRoom":
        """This room's configuration of the compiled cast for ``deck`` (made once)."""
        if self._native is None:
            self._native = _NativeRoom(self, deck)
        return self._native

    def within_reach(self, origins):
        """Indices of the faces that :func:`catchme.eval.sim.world.cast` keeps
        for the four sensors at ``origins`` (4, 3): its reach test, worked in
        floats; a face within 1e-9 m of the limit takes world.cast's own numpy
        arithmetic, so the choice is the same to the last bit."""
        o = origins.tolist()
        cx, cy = (o[0][0] + o[1][0] + o[2][0] + o[3][0]) / 4, (o[0][1] + o[1][1] + o[2][1] + o[3][1]) / 4
        spread = max(max(abs(q[0] - cx), abs(q[1] - cy)) for q in o)
        keep = []
        for i, (px, py, ex, ey, ee, lim) in enumerate(self._reach_rows):
            wx, wy = cx - px, cy - py
            s = (wx * ex + wy * ey) / ee
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            d, limit = math.hypot(wx - s * ex, wy - s * ey), lim + spread
            if d <= limit - 1e-9:
                keep.append(i)
            elif d <= limit + 1e-9:  # world.cast's own arithmetic
                c = origins.mean(axis=0)
                spread = float(np.abs(origins[:, :2] - c[:2]).max())
                w = c[:2] - self.p
                s = np.clip((w * self.e).sum(axis=1) / self.ee, 0.0, 1.0)
                r = w - s[:, None] * self.e
                return np.flatnonzero(np.hypot(r[:, 0], r[:, 1]) <= self.wall_reach + spread)
        return np.array(keep, np.intp)

    def tables(self, n_parts: int, person_reflectance: float):
        """Class and reflectance per target row with ``n_parts`` body parts."""
        key = (n_parts, person_reflectance)
        if key not in self._tables:
            self._tables[key] = (
                np.concatenate([self.cls[:-1], np.full(n_parts, PERSON), self.cls[-1:]]),
                np.concatenate([self.refl[:-1], np.full(n_parts, float(person_reflectance)), self.refl[-1:]]))
        return self._tables[key]


#: Whether tof_pose is numpy's products here, per deck geometry (_NativeRoom._pose_agrees).
_POSE_AGREES: dict = {}


class _NativeRoom:
    """The compiled cast's configuration (tofcast.c ``tof_cfg``) for one room
    and deck, its buffers, and their addresses (the arrays stay alive here)."""

    def __init__(self, room: _Room, deck: ToFDeck):
        p = deck.p
        if p.incidence not in ("lambert", "none"):
            raise ValueError(f"sensor.incidence: expected 'lambert' or 'none', got {p.incidence!r}")
        if p.depth_mode not in ("perpendicular", "slant"):
            raise ValueError(f"sensor.depth_mode: expected 'perpendicular' or 'slant', got {p.depth_mode!r}")
        self.lib = lib = _native.library()
        self.frame = lib.tof_frame
        c64 = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
        n_rays = deck.n_sub * N_ROWS * N_COLS
        self.keep_alive = arrays = {
            "axis_cos4": c64(deck.axis_cos4), "fan_dirs": c64(deck.fan_dirs), "seg": c64(room.seg),
            "px": c64(room.px), "py": c64(room.py), "ex": c64(room.ex), "ey": c64(room.ey), "ee": c64(room.ee),
            "wall_reach": c64(room.wall_reach), "zlo": c64(room.zlo), "zhi": c64(room.zhi), "el": c64(room.el),
            "inv_el": c64(1.0 / room.el),
            "tops": c64(room.tops), "top_cos": c64(room.top_cos), "top_sin": c64(room.top_sin),
            "top_radius": c64(room.top_radius), "refl": c64(room.refl[:-1]),
            "t": np.empty(n_rays), "cosi": np.empty(n_rays), "dx": np.empty(n_rays), "dy": np.empty(n_rays),
            "dz": np.empty(n_rays), "win": np.empty(n_rays, np.int32),
            "keep": np.empty(max(room.n_walls, 1), np.int64)}
        world_floor, world_ceiling = room.world_planes
        cfg = _native.Config(
            n_sub=deck.n_sub, lambert=int(p.incidence == "lambert"), perpendicular=int(p.depth_mode == "perpendicular"),
            has_ceiling=int(world_ceiling is not None), n_walls=room.n_walls, n_tops=room.n_tops,
            n_static=room.n_static, pad=0, range_white=float(p.range_white), min_range=float(p.min_range),
            person_mix_min=float(p.person_mix_min), person_reflectance=float(p.person_reflectance),
            floor=float(world_floor), ceiling=float(world_ceiling) if world_ceiling is not None else 0.0,
            floor_reach=float(room.floor_reach),
            ceiling_reach=float(room.ceiling_reach) if room.ceiling_reach is not None else 0.0,
            # above every range limit: the largest reflectance, a cosine a little above 1, rounding
            far=float(p.range_white) * math.sqrt(max(1.0, float(np.nanmax(room.refl[:-1], initial=0.0)),
                                                     float(p.person_reflectance)) * 1.001 / WHITE) * 1.001 + 1e-6,
            **{k: v.__array_interface__["data"][0] for k, v in arrays.items()})
        self.cfg = ctypes.byref(cfg)
        self._cfg = cfg
        self.dirs = np.empty_like(deck.rays)
        self.org4 = np.empty((4, 3))
        self.xyz = np.empty(3)
        self.r = np.empty((3, 3))
        self.dist = np.empty((4, N_ROWS, N_COLS))
        self.lim = np.empty((4, N_ROWS, N_COLS))
        self.person = np.empty((4, N_ROWS, N_COLS), bool)
        addr = lambda a: a.__array_interface__["data"][0]  # noqa: E731
        self.a_dirs, self.a_org4, self.a_r = addr(self.dirs), addr(self.org4), addr(self.r)
        self.rays, self.body = np.ascontiguousarray(deck.rays, float), np.ascontiguousarray(deck.body_origins, float)
        self.a_rays, self.a_body, self.n_rays = addr(self.rays), addr(self.body), len(self.rays)
        self.pose = lib.tof_pose
        key = (self.rays.shape, hash(self.rays.tobytes()), hash(self.body.tobytes()))
        if key not in _POSE_AGREES:  # once per deck geometry and process
            _POSE_AGREES[key] = self._pose_agrees(deck)
        self.pose_in_c = _POSE_AGREES[key]
        self.a_out = (addr(self.dist), addr(self.lim), addr(self.person))
        # corrupt's constants, as it computes them (tofcast.c tof_noise_arg, tof_noise)
        self.k = (np.array([0.5 * p.limit_width, max(p.limit_width / 4, 1e-9)]),
                  np.array([p.noise_abs, p.noise_rel, p.near_drop, p.person_near_drop, p.near_range,
                            max(p.near_range, 1e-9), 1 - p.p_dropout, p.min_range], float))
        self.k_arg, self.k_noise = addr(self.k[0]), addr(self.k[1])
        self.exp = np.empty((4, N_ROWS, N_COLS))
        self.noise, self.u, self.noisy = (np.empty((4, N_ROWS, N_COLS)) for _ in range(3))
        self.a_exp, self.a_noise, self.a_u, self.a_noisy = (addr(a) for a in (self.exp, self.noise, self.u,
                                                                                self.noisy))

    def _pose_agrees(self, deck) -> bool:
        """Whether tof_pose gives numpy's attitude matrix, rays and origins to the
        bit here (its products are this machine's BLAS's, its cosines math's) on
        64 poses of a fixed draw, the level and the right angles among them
        (the yaw unwrapped as a flight turns it: a 120 s search spins 52 rad)."""
        rng = np.random.default_rng(20261224)
        poses = [(1.0, 2.0, 0.7, 0.0, 0.0, 0.0), (-3.0, 0.5, 1.2, math.pi / 2, 0.0, 0.0),
                 (0.0, 0.0, 0.0, -math.pi, 0.1, -0.1)]
        poses += [tuple(rng.uniform(-10, 10, 3)) + (rng.uniform(-80, 80),) + tuple(rng.uniform(-0.6, 0.6, 2))
                  for _ in range(61)]
        for pose in poses:
            deck._pose_numpy(self, pose)
            want = (self.r.tobytes(), self.dirs.tobytes(), self.org4.tobytes())
            x, y, z, yaw, tx, ty = map(float, pose)
            self.pose(math.cos(yaw), math.sin(yaw), math.cos(tx), math.sin(tx), math.cos(ty), math.sin(ty),
                      x, y, z, self.a_rays, self.n_rays, self.a_body, self.a_r, self.a_dirs, self.a_org4)
            if (self.r.tobytes(), self.dirs.tobytes(), self.org4.tobytes()) != want:
                return False
        return True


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
    noise, u = _noise_draws(rng, d.shape)
    with np.errstate(invalid="ignore", over="ignore"):
        # A zone without a finite target is invalid whatever its noise: NaN
        # passes through the noise unharmed.
        out = d + noise * (p.noise_abs + p.noise_rel * d)
        near = p.near_drop if person is None else np.where(person, p.person_near_drop, p.near_drop)
        p_valid = valid_probability(d, limit, p.p_dropout, p.limit_width, near, p.near_range)
        ok = np.isfinite(d) & (u < p_valid) & (out > p.min_range)
    return np.where(ok, out, np.nan)


def _noise_draws(rng: np.random.Generator, shape):
    """The random draws of one frame set: range noise, then the validity draw."""
    return rng.standard_normal(shape), rng.random(shape)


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
        far = 1 / (1 + np.exp(-np.minimum(np.maximum(z, -50.0), 50.0)))  # np.clip, without its overhead
        near = near_drop * np.minimum(np.maximum((near_range - d) / max(near_range, 1e-9), 0.0), 1.0)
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
    ca, sa = np.cos(tilt_x), np.sin(tilt_x)
    cb, sb = np.cos(tilt_y), np.sin(tilt_y)
    # Filled in place (cheaper than building each from nested lists; the same values)
    rz, ry, rx = _EYE3.copy(), _EYE3.copy(), _EYE3.copy()
    rz[0, 0], rz[0, 1], rz[1, 0], rz[1, 1] = cy, -sy, sy, cy
    ry[0, 0], ry[0, 2], ry[2, 0], ry[2, 2] = ca, sa, -sa, ca  # z toward +x
    rx[1, 1], rx[1, 2], rx[2, 1], rx[2, 2] = cb, sb, -sb, cb  # z toward +y
    return ry @ rx @ rz


_EYE3 = np.eye(3)
