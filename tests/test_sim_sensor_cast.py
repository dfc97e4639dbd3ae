"""The deck's cast (ToFDeck.ideal_full, measure) against a reference: the
general caster catchme.eval.sim.world.cast over every ray of the four sensors,
then the zone reduction, as the deck did before it cast per sensor.

Every frame must be the same to the last bit: distances, range limits, person
masks and noisy frames, on randomised poses (tilts included) in rooms with
boxes, partial-height and dark faces, people as cylinders and as walkers,
several sub-ray, depth, incidence and mixing settings, and zones out of range.
"""
import zlib
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim.body import BodyParams, parts
from catchme.eval.sim.sensor import WHITE, SensorParams, ToFDeck, attitude_matrix, corrupt
from catchme.eval.sim.world import NONE, PERSON, World, box_faces, cast
from catchme.policy.frames import N_COLS, N_ROWS


def reference_ideal_full(deck, world, pose, people=None):
    """The frame of ``deck`` at ``pose``: world.cast over all rays, sub-ray major."""
    x, y, z, yaw, tx, ty = pose
    r = attitude_matrix(yaw, tx, ty)
    dirs = deck.rays @ r.T
    org4 = deck.body_origins @ r.T + (x, y, z)
    lambert = deck.p.incidence == "lambert"
    hit = cast(world, org4[deck.ray_sensor], dirs, people, reach=deck.reach, origin_points=org4,
               incidence=lambert)
    t, cls, refl = hit[:3]
    refl = np.where(cls == PERSON, deck.p.person_reflectance, refl)
    if lambert:
        refl = refl * hit[3]
    limit = deck.p.range_white * np.sqrt(np.where(cls == NONE, 0.0, refl) / WHITE)
    if deck.p.depth_mode == "perpendicular":
        t = t * deck.axis_cos
    shape = (deck.n_sub, 4 * N_ROWS * N_COLS)
    t, limit, cls = t.reshape(shape), limit.reshape(shape), cls.reshape(shape)
    t = np.where((t <= limit) & (t >= deck.p.min_range), t, np.inf)
    if deck.p.person_mix_min > 0:
        on = (cls == PERSON) & np.isfinite(t)
        t = np.where(on & (on.mean(axis=0) < deck.p.person_mix_min)[None, :], np.inf, t)
    k, cols = np.argmin(t, axis=0), np.arange(shape[1])
    dist = t[k, cols].reshape(4, N_ROWS, N_COLS)
    lim = limit[k, cols].reshape(4, N_ROWS, N_COLS)
    person = (cls[k, cols] == PERSON).reshape(4, N_ROWS, N_COLS)
    bad = ~np.isfinite(dist)
    dist[bad], lim[bad] = np.nan, np.inf
    return dist, lim, person & ~bad


def room(kind):
    """Rooms of the table: (world, x range, y range)."""
    rect = np.array([[[0, 0], [7, 0]], [[7, 0], [7, 7]], [[7, 7], [0, 7]], [[0, 7], [0, 0]]], float)
    if kind == "open":  # the open space: 7 x 7 m, ceiling 3 m
        return World(seg=rect, zlo=np.zeros(4), zhi=np.full(4, 3.0), reflectance=np.full(4, 0.6),
                     bounds=(0, 0, 7, 7)), (0.2, 6.8), (0.2, 6.8)
    if kind == "no-ceiling":  # small room, mixed reflectances, a dark face that hides the floor,
        # two faces twice with another reflectance (exact ties: the first face counts)
        seg = np.concatenate([rect, rect[[2, 0]]]) * 0.4
        return World(seg=seg, zlo=np.zeros(6), zhi=np.full(6, 3.0),
                     reflectance=np.array([0.9, 0.05, 0.3, 0.6, 0.1, 0.2]),
                     ceiling=None, bounds=(0, 0, 2.8, 2.8)), (0.1, 2.7), (0.1, 2.7)
    if kind == "boxes":  # rotated boxes with tops, a low wall, a hanging panel
        segs, tops = [rect], []
        for c, size, yaw in (((2.0, 2.0), (0.6, 0.4, 0.5), 0.3), ((4.5, 3.0), (0.5, 0.5, 1.2), 0.0),
                             ((3.0, 5.0), (1.0, 0.3, 0.8), -0.7), ((5.5, 5.5), (0.3, 0.3, 2.0), 1.1)):
            s, top = box_faces(c, size, yaw)
            segs.append(s)
            tops.append(top)
        segs.append(np.array([[[1.0, 4.0], [2.5, 4.0]]]))  # low wall
        segs.append(np.array([[[5.0, 1.0], [5.0, 2.5]]]))  # hanging panel 1.5-2.5 m
        seg = np.concatenate(segs)
        n = len(seg)
        zlo, zhi = np.zeros(n), np.full(n, 3.0)
        for i, (c, size, yaw) in enumerate([(0, (0.6, 0.4, 0.5), 0), (0, (0.5, 0.5, 1.2), 0),
                                            (0, (1.0, 0.3, 0.8), 0), (0, (0.3, 0.3, 2.0), 0)]):
            zhi[4 + 4 * i:8 + 4 * i] = size[2]
        zhi[-2], zlo[-1], zhi[-1] = 0.6, 1.5, 2.5
        refl = np.linspace(0.1, 0.9, n)
        return World(seg=seg, zlo=zlo, zhi=zhi, reflectance=refl, tops=np.array(tops),
                     top_reflectance=np.array([0.3, 0.8, 0.5, 0.2]), ceiling=2.6, ceiling_reflectance=0.9,
                     floor_reflectance=0.5, bounds=(0, 0, 7, 7)), (0.2, 6.8), (0.2, 6.8)
    raise ValueError(kind)


def people(kind, rng, pose):
    """Bodies of the table near the drone at ``pose``: none, cylinders or walkers."""
    if kind == "none":
        return None
    x, y = pose[0], pose[1]
    out = []
    for _ in range(rng.integers(1, 4)):
        a, d = rng.uniform(-np.pi, np.pi), rng.uniform(0.05, 3.0)  # some close, one may enclose a sensor
        px, py = x + d * np.cos(a), y + d * np.sin(a)
        if kind == "cylinder":
            out.append([[px, py, rng.uniform(0.1, 0.3), rng.uniform(1.2, 1.9)]])
        else:
            out.append(parts(px, py, rng.uniform(-np.pi, np.pi), rng.uniform(0, 2 * np.pi), 0.25, 1.75,
                             BodyParams()))
    return np.concatenate(out)


def poses(rng, xs, ys, n):
    """Random poses: tilts to 0.6 rad, heights from near the floor to above the boxes."""
    out = []
    for _ in range(n):
        tilt = rng.uniform(0, 0.6) if rng.random() < 0.7 else 0.0
        out.append((rng.uniform(*xs), rng.uniform(*ys), rng.uniform(0.05, 2.5), rng.uniform(-4, 4),
                    tilt * rng.uniform(-1, 1), tilt * rng.uniform(-1, 1)))
    out.append((3.5, 3.5, 0.72, 0.0, 0.0, 0.0))  # axis-aligned: rays parallel to the faces
    out.append((1.5, 1.2, 1.0, 0.3, 1.4, 0.3))  # tilted so far that two fans cull nothing
    out.append((3.5, 3.5, 0.72, np.pi / 2, 0.0, 0.0))
    return out


SETTINGS = {
    "defaults": {},
    "one sub-ray, slant": {"subrays": 1, "depth_mode": "slant"},
    "2 sub-rays, no incidence": {"subrays": 2, "incidence": "none"},
    "4 sub-rays, mixing": {"subrays": 4, "person_mix_min": 0.4},
    "trimmed deck, far reach": {"trim_front_deg": 6.0, "trim_left_deg": -4.0, "range_white": 6.0},
    "short reach, offset": {"range_white": 1.5, "offset": 0.05, "min_range": 0.3},
}

CASES = [(r, b, s) for r in ("open", "no-ceiling", "boxes") for b in ("none", "cylinder", "walker")
         for s in SETTINGS]


@pytest.mark.parametrize("room_kind, body, setting", CASES)
def test_cast_equals_reference(room_kind, body, setting):
    world, xs, ys = room(room_kind)
    deck = ToFDeck(replace(SensorParams(), **SETTINGS[setting]))
    rng = np.random.default_rng(zlib.crc32(f"{room_kind}/{body}/{setting}".encode()))
    seen = {"valid": 0, "invalid": 0, "person": 0}
    for pose in poses(rng, xs, ys, 12):
        ppl = people(body, rng, pose)
        got = deck.ideal_full(world, pose, ppl)
        want = reference_ideal_full(deck, world, pose, ppl)
        for name, g, w in zip(("dist", "limit", "person"), got, want):
            assert g.shape == w.shape and g.dtype == w.dtype, name
            assert np.array_equal(g, w, equal_nan=True), f"{name} differs at pose {pose}"
        r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
        noisy = deck.measure(world, pose, ppl, r1)
        assert np.array_equal(noisy, corrupt(*want[:2], deck.p, r2, want[2]), equal_nan=True)
        seen["valid"] += int(np.isfinite(got[0]).sum())
        seen["invalid"] += int(np.isnan(got[0]).sum())
        seen["person"] += int(got[2].sum())
    # The table exercises what it claims: readings and invalid zones, people seen.
    assert seen["valid"] and seen["invalid"]
    assert (seen["person"] > 0) == (body != "none")


def test_reference_comparison_can_fail():
    """The comparison sees a change far smaller than any model effect."""
    world, _, _ = room("boxes")
    deck = ToFDeck(SensorParams())
    pose = (2.9, 3.1, 0.8, 0.4, 0.05, -0.02)
    moved = (2.9 + 1e-9, 3.1, 0.8, 0.4, 0.05, -0.02)
    a = deck.ideal_full(world, pose)[0]
    b = reference_ideal_full(deck, world, moved)[0]
    assert not np.array_equal(a, b, equal_nan=True)


def test_deck_follows_a_new_world():
    """The deck keeps one room's static part; another world is cast as itself."""
    deck = ToFDeck(SensorParams())
    pose = (1.0, 1.0, 0.7, 0.2, 0.0, 0.0)
    for kind in ("open", "no-ceiling", "open", "boxes"):
        world = room(kind)[0]
        assert np.array_equal(deck.ideal_full(world, pose)[0], reference_ideal_full(deck, world, pose)[0],
                              equal_nan=True)


@pytest.mark.parametrize("scenario, seed", [("open-space", 0), ("open-space", 3), ("pillars", 1), ("doorway", 2)])
def test_episodes_fly_the_same_with_the_reference(monkeypatch, scenario, seed):
    """Whole runs (heuristic as flown) are the same, pose for pose and frame for frame."""
    from catchme.eval.cli.sim import make_policy
    from catchme.eval.sim import load, run_episode

    sc = replace(load(scenario), duration=8.0)

    def fly():
        return run_episode(sc, make_policy("heuristic", sc.variant, "as_flown"), seed, log_frames=True,
                           stop_on_crash=False)

    fast = fly()
    monkeypatch.setattr(ToFDeck, "ideal_full", reference_ideal_full)
    ref = fly()
    assert fast.outcome == ref.outcome and fast.flight_time == ref.flight_time
    assert np.array_equal(fast.frames, ref.frames, equal_nan=True)
    assert np.array_equal(fast.pose, ref.pose) and np.array_equal(fast.commands, ref.commands, equal_nan=True)
    assert np.isfinite(fast.frames).any()
