"""Sensor geometry and noise of catchme.eval.sim.sensor (noise-free readings checked
against closed-form geometry)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim.sensor import SensorParams, ToFDeck, attitude_matrix, corrupt, zone_directions
from catchme.eval.sim.world import World
from catchme.policy.frames import COLUMN_ANGLES, ROW_ANGLES


def wall_world(segs, refl=0.8, ceiling=None):
    seg = np.array(segs, float)
    n = len(seg)
    return World(seg=seg, zlo=np.zeros(n), zhi=np.full(n, 3.0), reflectance=np.full(n, refl),
                 ceiling=ceiling, floor=-100.0, bounds=(-10, -10, 10, 10))


def plane_reading(normal_angle, D, offset, mode, sensor_yaw=0.0):
    """Closed form: zone-centre rays (1 sub-ray) against the vertical plane
    x cos(a) + y sin(a) = D, from a sensor at ``offset`` along its axis."""
    dirs = zone_directions(1)[:, :, 0, :]  # (8, 8, 3) sensor frame
    c, s = math.cos(sensor_yaw), math.sin(sensor_yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    u = dirs @ rot.T
    n = np.array([math.cos(normal_angle), math.sin(normal_angle), 0.0])
    o = rot[:, 0] * offset
    t = (D - o @ n) / (u @ n)
    return t * (u @ rot[:, 0]) if mode == "perpendicular" else t


@pytest.mark.parametrize("mode", ["perpendicular", "slant"])
@pytest.mark.parametrize("D, angle_deg", [(1.0, 0.0), (2.0, 0.0), (1.5, 20.0), (1.2, -30.0)])
def test_front_wall_matches_geometry(mode, D, angle_deg):
    a = math.radians(angle_deg)
    # A long wall whose normal points at angle a, at distance D from the origin.
    n, tng = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    seg = [[n * D - 8 * tng, n * D + 8 * tng]]
    deck = ToFDeck(SensorParams(subrays=1, depth_mode=mode, range_white=50.0))
    dist, _ = deck.ideal(wall_world(seg), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(dist[0], plane_reading(a, D, deck.p.offset, mode), rtol=1e-9)


def test_perpendicular_wall_constant_depth_with_subrays():
    deck = ToFDeck(SensorParams(subrays=3))
    dist, _ = deck.ideal(wall_world([[[2, -9], [2, 9]]]), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(dist[0], 2.0 - deck.p.offset, atol=1e-12)
    assert np.isnan(dist[2]).all()  # back sensor: nothing (no floor in reach)


def test_slant_closest_subray():
    """Slant mode: the closest of the 3x3 sub-rays; for a perpendicular wall
    that is the sub-ray nearest the axis."""
    deck = ToFDeck(SensorParams(subrays=3, depth_mode="slant"))
    dist, _ = deck.ideal(wall_world([[[2, -9], [2, 9]]]), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    dirs = zone_directions(3)
    want = (2.0 - deck.p.offset) / dirs[..., 0].max(axis=-1)
    np.testing.assert_allclose(dist[0], want, rtol=1e-12)


@pytest.mark.parametrize("sensor, wall", [
    (0, [[2, -9], [2, 9]]), (1, [[-9, 2], [9, 2]]),
    (2, [[-2, -9], [-2, 9]]), (3, [[-9, -2], [9, -2]])])
def test_sensor_order_front_left_back_right(sensor, wall):
    deck = ToFDeck(SensorParams(subrays=1))
    dist, _ = deck.ideal(wall_world([wall]), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    seen = ~np.isnan(dist).all(axis=(1, 2))
    assert seen.tolist() == [k == sensor for k in range(4)]


def test_column_zero_is_left_and_row_zero_is_up():
    # A wall only on the left half of the front view (y > 0.2 at x = 2).
    deck = ToFDeck(SensorParams(subrays=1))
    dist, _ = deck.ideal(wall_world([[[2, 0.2], [2, 9]]]), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    cols = ~np.isnan(dist[0]).all(axis=0)
    assert cols[0] and not cols[-1]
    np.testing.assert_allclose(np.degrees(COLUMN_ANGLES[0]), 19.6875)
    # A low box in front: only the bottom rows see it.
    seg = np.array([[[1, -5], [1, 5]]], float)
    w = World(seg=seg, zlo=np.zeros(1), zhi=np.full(1, 0.9), reflectance=np.full(1, 0.8),
              ceiling=None, floor=-100.0, bounds=(-5, -5, 5, 5))
    dist, _ = deck.ideal(w, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    rows = ~np.isnan(dist[0]).all(axis=1)
    assert rows[-1] and not rows[0]
    assert ROW_ANGLES[0] > 0


def test_floor_seen_by_bottom_rows_when_low():
    deck = ToFDeck(SensorParams(subrays=1, depth_mode="slant"))
    w = World(seg=np.zeros((0, 2, 2)), zlo=np.zeros(0), zhi=np.zeros(0), reflectance=np.zeros(0),
              ceiling=None, floor=0.0, floor_reflectance=0.88)
    dist, _ = deck.ideal(w, (0.0, 0.0, 0.5, 0.0, 0.0, 0.0))
    el = -np.arctan(zone_directions(1)[:, 0, 0, 2] / zone_directions(1)[:, 0, 0, 0])
    want = 0.5 / np.sin(el[-1]) / np.cos(COLUMN_ANGLES)  # roughly, per column
    assert np.isnan(dist[0, 0]).all() and np.isfinite(dist[0, -1]).all()
    np.testing.assert_allclose(dist[0, -1], 0.5 / -zone_directions(1)[-1, :, 0, 2], rtol=1e-9)
    assert want.shape == (8,)


def test_pitch_forward_lowers_front_view():
    r = attitude_matrix(0.0, math.radians(20), 0.0)
    np.testing.assert_allclose(r @ [1, 0, 0], [math.cos(0.349066), 0, -math.sin(0.349066)], atol=1e-6)


def test_person_cylinder_and_reflectance_limit():
    deck = ToFDeck(SensorParams(subrays=3, incidence="none"))
    w = wall_world([[[9, -9], [9, 9]]])
    person = np.array([[2.0, 0.0, 0.2, 1.75]])
    dist, lim = deck.ideal(w, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), person)
    assert np.nanmin(dist[0]) == pytest.approx(1.8 - deck.p.offset, abs=0.01)
    want = deck.p.range_white * math.sqrt(deck.p.person_reflectance / 0.88)
    assert lim[0, 3, 3] == pytest.approx(want)
    # Beyond its range limit the person vanishes.
    far = np.array([[want + 0.5, 0.0, 0.2, 1.75]])
    dist, _ = deck.ideal(w, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), far)
    assert np.isnan(dist[0, 3:5, 3:5]).all()


@pytest.mark.parametrize("d", [0.5, 1.0, 2.0])
def test_noise_grows_with_distance(d):
    p = SensorParams(p_dropout=0.0)
    rng = np.random.default_rng(0)
    x = corrupt(np.full((200, 64), d), np.full((200, 64), 10.0), p, rng)
    assert np.nanstd(x) == pytest.approx(p.noise_abs + p.noise_rel * d, rel=0.05)
    assert abs(np.nanmean(x) - d) < 0.005


def test_dropout_and_soft_limit():
    p = SensorParams(p_dropout=0.1, limit_width=0.2)
    rng = np.random.default_rng(1)
    near = corrupt(np.full(20000, 1.0), np.full(20000, 3.0), p, rng)
    assert np.isnan(near).mean() == pytest.approx(0.1, abs=0.01)
    beyond = corrupt(np.full(2000, 3.05), np.full(2000, 3.0), p, rng)
    assert np.isnan(beyond).mean() > 0.99


def test_depth_mode_validated():
    deck = ToFDeck(replace(SensorParams(), depth_mode="oblique"))
    with pytest.raises(ValueError, match="depth_mode"):
        deck.ideal(wall_world([[[2, -9], [2, 9]]]), (0, 0, 1, 0, 0, 0))


@pytest.mark.parametrize("front, left, sensor, down", [
    (3.0, 0.0, 0, True), (3.0, 0.0, 2, False), (0.0, 3.0, 1, True), (0.0, 3.0, 3, False), (-3.0, 0.0, 0, False),
])
def test_trim_tilts_the_deck(front, left, sensor, down):
    """trim_front_deg / trim_left_deg: a static hover tilt; the sensor it leans toward looks down."""
    from catchme.eval.sim.sensor import SensorParams, ToFDeck
    axes = ToFDeck(SensorParams(trim_front_deg=front, trim_left_deg=left)).axes
    assert (axes[sensor, 2] < 0) == down
    assert abs(axes[sensor, 2]) == pytest.approx(math.sin(math.radians(3.0)), abs=1e-9)
    assert np.array_equal(ToFDeck(SensorParams()).axes, ToFDeck(SensorParams(trim_front_deg=0.0)).axes)


def test_lambert_incidence_dims_the_grazing_floor_not_a_facing_wall():
    """The return scales with cos(incidence): a wall faced head-on keeps its
    range limit, the floor seen ~20 deg below the horizon loses most of it
    (the recordings: the bottom row reads the floor at 0.38 m hover height,
    almost never above 0.55 m; docs/simulator.md)."""
    w = wall_world([[[2.0, -9], [2.0, 9]]])
    lam = ToFDeck(SensorParams(subrays=3))
    flat = ToFDeck(SensorParams(subrays=3, incidence="none"))
    pose = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    _, lim_lam = lam.ideal(w, pose)
    _, lim_flat = flat.ideal(w, pose)
    # Centre zones face the wall: cos ~ 1.
    assert lim_lam[0, 3:5, 3:5] == pytest.approx(lim_flat[0, 3:5, 3:5], rel=0.01)
    # The floor in the bottom row at 0.72 m: visible without the law, not with it.
    open_world = World(seg=np.array([[[9.0, -9], [9, 9]]]), zlo=np.zeros(1), zhi=np.full(1, 3.0),
                       reflectance=np.full(1, 0.8), floor=0.0, bounds=(-10, -10, 10, 10))
    low = (0.0, 0.0, 0.72, 0.0, 0.0, 0.0)
    d_flat, _ = flat.ideal(open_world, low)
    d_lam, _ = lam.ideal(open_world, low)
    assert np.isfinite(d_flat[0, 7]).all()
    assert np.isnan(d_lam[0, 7]).all()
    # Low hover (0.38 m): the floor is near enough to be read with the law too.
    d_low, _ = lam.ideal(open_world, (0.0, 0.0, 0.38, 0.0, 0.0, 0.0))
    assert np.isfinite(d_low[0, 7]).all()


def test_incidence_setting_is_checked():
    deck = ToFDeck(SensorParams(incidence="phong"))
    with pytest.raises(ValueError, match="sensor.incidence"):
        deck.ideal(wall_world([[[2.0, -9], [2.0, 9]]]), (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("key, value", [("incidence", "phong"), ("depth_mode", "radial")])
def test_scenario_names_a_bad_sensor_mode(key, value):
    import tomllib

    from catchme.eval.sim.scenario import ScenarioError, parse

    text = f'name = "x"\nduration = 5.0\n[room]\nrectangle = [0.0, 0.0, 4.0, 4.0]\n[drone]\nstart = [2.0, 2.0]\n[sensor]\n{key} = "{value}"\n'
    with pytest.raises(ScenarioError, match=rf"\[sensor\] {key}: expected one of"):
        parse(tomllib.loads(text), "x")
