"""catchme.eval.studies.maze_plan: the plan's geometry on hand-made points, and
the shipped maze against the log it comes from."""
import numpy as np
import pytest

from catchme.eval.data import flights as F
from catchme.eval.sim import load
from catchme.eval.studies import maze_plan as M

needs_data = pytest.mark.skipif(F.data_root() is None, reason="the thesis's Vicon logs are absent "
                                "(shared/data/thesis-flights or CATCHME_SHARED)")

LEGS = {"west": -2.0, "east": 2.0, "south": -2.0, "north": 2.0}


def test_theta_plan_blocks_and_outer():
    p = M.theta_plan(LEGS, 0.0, 1.0)
    assert p["outer"] == (-2.5, -2.5, 2.5, 2.5)
    assert p["blocks"] == [(-1.5, -1.5, -0.5, 1.5), (0.5, -1.5, 1.5, 1.5)]


@pytest.mark.parametrize("xy, r, bad", [
    ((-2.0, 0.0), 0.1, 0),    # on the west leg
    ((0.0, 0.0), 0.1, 0),     # in the passage
    ((-1.0, 0.0), 0.1, 1),    # inside the west block
    ((-0.45, 0.0), 0.1, 1),   # within r of the west block's edge
    ((2.45, 0.0), 0.1, 1),    # within r of the outer wall
])
def test_violations(xy, r, bad):
    assert M.violations(M.theta_plan(LEGS, 0.0, 1.0), np.array([xy]), r) == bad


def test_segment_violations():
    walls = np.array([[0.0, 0.0, 1.0, 0.0]])
    pts = np.array([[0.5, 0.05], [0.5, 0.5], [1.05, 0.0], [-0.2, 0.0]])
    assert M.segment_violations(walls, pts, 0.1) == 2


def test_legs_are_medians_near_the_extremes():
    pts = np.array([[-2.0, 0.0], [-1.9, 1.0], [2.0, 0.1], [1.95, -0.5], [0.0, -2.0], [0.1, 2.0]])
    lg = M.legs(pts)
    assert lg["west"] == pytest.approx(-1.95) and lg["east"] == pytest.approx(1.975)


@needs_data
def test_shipped_maze_is_the_fit_and_holds_the_log():
    res = M.fit()
    rect, _, walls = M.walls_room_frame(res)
    sc = load("maze")
    assert list(map(float, sc.world.bounds)) == pytest.approx(rect, abs=0.006)
    seg = np.asarray(sc.world.seg, float).reshape(-1, 4)
    for w in walls:
        assert np.min(np.abs(seg - np.array(w)).max(axis=1)) < 0.006, w
    c = M.check_scenario("maze", res)
    assert c == {"drone": 0, "helmet": 0}
    assert res["width"] == pytest.approx(1.55) and res["corridor"] == M.CORRIDOR
    # the narrowest width: one step narrower puts a logged point in a wall
    D, H, _, _ = M.tracks()
    narrower = M.theta_plan(res["legs"], res["passage_x"], res["width"] - M.WIDTH_STEP)
    assert M.violations(narrower, D, M.DRONE_RADIUS) + M.violations(narrower, H, 0.21) > 0


def test_motion_loss_and_table():
    real = {"speed": {"p50": 0.5, "p90": 1.0}, "moving_share": 0.8}
    assert M.motion_loss(real, {("speed", "p50"): 0.5, ("speed", "p90"): 1.0, ("moving_share", None): 0.8}) == 0
    assert M.motion_loss(real, {("speed", "p50"): 0.6, ("speed", "p90"): 1.0,
                                ("moving_share", None): 0.8}) == pytest.approx(0.04)
    keys = ["speed/p50", "speed/p90", "moving_share", "separation/p5", "separation/p50", "separation/p90",
            "away_within_1m_p50", "close_share", "behind"]
    row = dict.fromkeys(keys, 0.5)
    sw = {"real": row, "widths": {1.6: {**row, "loss": 0.2}, 2.0: {**row, "loss": 0.1}}}
    assert M.sweep_table(sw)[-1].startswith("Least motion loss: 2.00 m")


@needs_data
def test_maze_windows_fly_in_the_plan():
    from catchme.eval.studies import replay_groups as rg

    room = rg.default_room("maze")
    assert len(room["walls"]) == 8
    assert rg.default_room("chase") == rg.default_room()  # the Vicon area
    res = M.fit()
    plan = {"outer": tuple(room["rectangle"]), "blocks": res["plan"]["blocks"]}
    D, H, _, _ = M.tracks()
    assert M.violations(plan, D, M.DRONE_RADIUS) == 0 and M.violations(plan, H, 0.21) == 0
