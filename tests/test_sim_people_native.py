"""The people stepped in C (eval/sim/peoplestep.c, catchme.eval.sim.people_native)
against their Python steps (the reference): the same trajectory to the last
bit on the shipped rooms (chasers, walkers, circlers) and on rooms that use
every option (two chasers sharing one generator, the planner, fixed and drawn
reaches, stand and pass, circle and stand hold-offs, lunges; walkers that
stop, ramp, brake, re-aim, run in or walk through; circlers that wander,
follow and walk in; walker bodies); CPython's hypot; the compiled pose of
the deck's rays; and which steps run where."""
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.cli.sim import make_policy
from catchme.eval.sim import load, native, run_episode
from catchme.eval.sim.body import BodyKind, BodyParams

from test_sim_flight_native import ARRAYS, FIELDS, _same

try:
    native.people_library()
    HAVE = True
except native.NativeUnavailable:  # no compiler, or another Python's hypot
    HAVE = False

needs_lib = pytest.mark.skipif(not HAVE, reason="peoplestep.c does not build or its hypot is not this Python's")


def _both(sc, seed, policy="heuristic", stop_on_crash=True):
    out = []
    for people in (True, False):
        out.append(run_episode(sc, make_policy(policy, sc.variant), seed, stop_on_crash=stop_on_crash,
                               native_loop=True, native_people=people))
    return out


def _assert_same(fast, ref):
    assert (fast.people_loop, ref.people_loop) == ("native", "python")
    for name in ARRAYS + FIELDS:
        assert _same(getattr(fast, name), getattr(ref, name)), f"{name} differs"


def _walkers(sc):
    return replace(sc, people=tuple(replace(p, params=replace(p.params, body=BodyParams(kind=BodyKind.WALKER)))
                                    for p in sc.people))


@needs_lib
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("scenario", ["open-space", "maze", "cage"])
def test_the_shipped_chases_fly_the_reference(scenario, seed):
    sc = load(scenario)
    sc = replace(sc, duration=min(40.0, sc.duration))
    fast, ref = _both(sc, seed, policy="thesis-c" if seed == 2 else "heuristic")
    _assert_same(fast, ref)
    assert np.ptp(fast.people[..., 0]) > 0.3  # somebody walked


def _room(path, name, duration, rect, walls, start, people) -> object:
    """A scenario file with the drone hovering ``hold`` 1 s at ``start`` and
    ``people`` (their [[people]] tables), loaded."""
    path.write_text(f"""name = "{name}"
variant = "full"
duration = {duration}
[room]
rectangle = {rect}
ceiling = 3.0
walls = {walls}
[drone]
start = {start}
yaw_deg = [0.0, 360.0]
height = 0.72
hold = 1.0
{people}""")
    return load(path)


MAZE_WALLS = ("[[2.0, 2.0, 2.38, 2.0], [2.38, 2.0, 2.38, 5.6], [2.38, 5.6, 2.0, 5.6], [2.0, 5.6, 2.0, 2.0], "
              "[4.38, 2.0, 5.46, 2.0], [5.46, 2.0, 5.46, 5.6], [5.46, 5.6, 4.38, 5.6], [4.38, 5.6, 4.38, 2.0]]")

CHASERS = """[[people]]
behaviour = "chase"
start = [2.70, 1.42]
mean_speed = 1.2
peak_speed = 1.8
speed_period = 1.5
t_start = [0.5, 1.5]
{first}
[[people]]
behaviour = "chase"
start = [6.5, 6.8]
mean_speed = 0.9
peak_speed = 1.1
reaction = 0.45
{second}
"""

OPTIONS = {
    "pass, circle; stand, fixed reach": ('reach = [0.6, 0.95]\nat_reach = "pass"\nhold_off = "circle"\nstandoff = 1.5',
                                         'reach = [0.7, 0.7]\ncommit_distance = 1.2'),
    "lunges, standoff": ("commit_distance = 1.0\nstandoff = 2.0", 'standoff = 1.6\nhold_off = "circle"'),
    "pure pursuers": ("commit_distance = 0.0", "commit_distance = 0.0"),
}


@needs_lib
@pytest.mark.parametrize("walkers", [False, True])
@pytest.mark.parametrize("options", sorted(OPTIONS))
@pytest.mark.parametrize("seed", [0, 3])
def test_every_option_flies_the_reference(tmp_path, options, walkers, seed):
    first, second = OPTIONS[options]
    sc = _room(tmp_path / "room.toml", "two-chasers", 40.0, "[0.0, 0.0, 7.46, 7.6]", MAZE_WALLS, "[3.28, 4.62]",
               CHASERS.format(first=first, second=second))
    if walkers:
        sc = _walkers(sc)
    for stop in (True, False):
        fast, ref = _both(sc, seed, stop_on_crash=stop)
        _assert_same(fast, ref)


WALKERS = """[[people]]
behaviour = "approach"
start = [0.6, 3.0]
speed = 1.4
t_start = [1.0, 3.0]
{first}
[[people]]
behaviour = "approach"
start = [5.5, 5.5]
target = [0.5, 0.5]
speed = 1.0
{second}
"""

WALKER_OPTIONS = {
    "stop, ramp, brake; through": ("ramp_time = 1.0\nbrake_time = 0.8\nstop_offset = 0.3\nstop_sd = 0.2\n"
                                   "stop_slope = 0.1\naim_until = 2.0", "through = true"),
    "run-in, margin; stop short": ("run_in = [2.0, 0.5]\nramp_time = 1.5\npeak_margin = 0.5",
                                   "stop_offset = -0.5\nt_start = 4.0"),
}

CIRCLER = """[[people]]
behaviour = "circle"
circle_radius = 1.5
speed = 1.1
reversal_interval = 2.0
{first}
[[people]]
behaviour = "approach"
start = [0.5, 0.5]
speed = 0.6
t_start = 20.0
"""

CIRCLER_OPTIONS = {"wander, follow, walk in": "radius_sd_frac = 0.15\nradius_tau = 1.0\nstart_offset = 1.0\nfollow = true",
                   "fixed": "radius_sd_frac = 0.0", "wander, fixed centre": "radius_sd_frac = 0.3\ncentre = [3.0, 3.2]"}


@needs_lib
@pytest.mark.parametrize("walkers", [False, True])
@pytest.mark.parametrize("room, options", [("w", k) for k in sorted(WALKER_OPTIONS)] +
                         [("c", k) for k in sorted(CIRCLER_OPTIONS)])
@pytest.mark.parametrize("seed", [1, 4])
def test_walkers_and_circlers_fly_the_reference(tmp_path, room, options, walkers, seed):
    path = tmp_path / "room.toml"
    if room == "w":
        first, second = WALKER_OPTIONS[options]
        sc = _room(path, "walkers", 30.0, "[0.0, 0.0, 6.0, 6.0]", "[[3.5, 0.5, 3.5, 1.5]]", "[3.0, 3.0]",
                   WALKERS.format(first=first, second=second))
    else:
        sc = _room(path, "circler", 40.0, "[0.0, 0.0, 7.0, 7.0]", "[]", "[3.5, 3.5]",
                   CIRCLER.format(first=CIRCLER_OPTIONS[options]))
    if walkers:
        sc = _walkers(sc)
    for stop in (True, False):
        fast, ref = _both(sc, seed, stop_on_crash=stop)
        _assert_same(fast, ref)


@needs_lib
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("scenario", ["focus", "avoid-stop", "avoid-through", "avoid-wall", "detection"])
def test_the_shipped_walkers_and_circlers_fly_the_reference(scenario, seed):
    sc = load(scenario)
    fast, ref = _both(sc, seed, policy="thesis-c" if seed else "heuristic")
    _assert_same(fast, ref)


@needs_lib
def test_a_catch_and_a_crash_end_as_the_reference():
    class Still:
        def step(self, frames, yaw, t):
            return (0.0, 0.0, 0.0)

    class Into:
        def step(self, frames, yaw, t):
            return (0.8, 0.0, 0.0)

    sc = replace(load("cage"), duration=60.0)
    for pol, want in ((Still, "caught"), (Into, "crash_wall")):
        for stop in (True, False):
            fast, ref = [run_episode(sc, pol(), 1, stop_on_crash=stop, native_loop=True, native_people=p)
                         for p in (True, False)]
            _assert_same(fast, ref)
            assert fast.outcome == want


@needs_lib
def test_hypot_is_this_pythons():
    """peoplestep.c's hypot is math.hypot, bit for bit, on pairs of every
    magnitude the simulator meets and far beyond (above 1e-300; below, the
    subnormal range, it is not checked: room coordinates' differences never
    fall there)."""
    lib = native.people_library()
    rng = np.random.default_rng(7)
    n = 200_000
    sets = [rng.uniform(-10, 10, (2, n)), rng.uniform(-1e-6, 1e-6, (2, n)),
            rng.standard_normal((2, n)) * 10.0 ** rng.integers(-300, 300, (2, n)),
            np.stack([rng.uniform(-10, 10, n), np.zeros(n)])]
    for a, b in sets:
        a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
        out = np.empty(n)
        lib.pp_hypot(a.ctypes.data, b.ctypes.data, out.ctypes.data, n)
        ref = np.array([math.hypot(x, y) for x, y in zip(a.tolist(), b.tolist())])
        assert (out.view(np.int64) == ref.view(np.int64)).all()


@needs_lib
def test_a_planner_error_is_raised_not_swallowed(monkeypatch):
    from catchme.eval.sim.planner import GridPlanner

    def boom(self, start, goal):
        raise RuntimeError("planner broke")

    monkeypatch.setattr(GridPlanner, "waypoint", boom)
    sc = replace(load("maze"), duration=60.0)
    with pytest.raises(RuntimeError, match="planner broke"):
        for seed in range(4):  # the planner is asked once the drone is out of sight
            run_episode(sc, make_policy("heuristic", sc.variant), seed, native_loop=True, native_people=True)


def test_which_steps_run(monkeypatch):
    sc = replace(load("open-space"), duration=5.0)
    pol = lambda: make_policy("heuristic", sc.variant)  # noqa: E731
    assert run_episode(sc, pol(), 0, native_loop=False).people_loop == "python"
    assert run_episode(sc, pol(), 0, native_loop=True, native_people=False).people_loop == "python"
    monkeypatch.setenv(native.ENV, "0")
    assert run_episode(sc, pol(), 0).people_loop == "python"
    if HAVE:
        monkeypatch.delenv(native.ENV)
        tr = run_episode(sc, pol(), 0)
        assert tr.people_loop == "native" and tr.summary()["people_loop"] == "native"
        lead = replace(load("doorway"), duration=5.0)  # a plug-in among the people: Python steps
        assert run_episode(lead, make_policy("heuristic", lead.variant), 0).people_loop == "python"
        for name in ("focus", "avoid-stop", "maze"):
            s = replace(load(name), duration=5.0)
            assert run_episode(s, make_policy("heuristic", s.variant), 0).people_loop == "native"


def test_mixes_whose_draws_would_interleave_step_in_python():
    from catchme.eval.sim.people import Approach, Chaser, Circle
    from catchme.eval.sim.people_native import eligible

    def fake(cls):
        p = object.__new__(cls)
        p.segs = []
        return p

    assert eligible([fake(Chaser), fake(Approach), fake(Chaser)])
    assert eligible([fake(Circle), fake(Approach)])
    assert not eligible([fake(Circle), fake(Chaser)])  # a chaser's draws follow the drone, a circler's the clock
    assert not eligible([fake(Circle), fake(Circle)])
    assert not eligible([])

    class Sub(Chaser):
        pass

    assert not eligible([fake(Sub)])


def test_a_python_with_another_hypot_steps_in_python(monkeypatch):
    monkeypatch.setattr(native, "_hypot_agrees", lambda lib: False)
    native._load_people.cache_clear()
    try:
        with pytest.raises(native.NativeUnavailable, match="hypot"):
            native.people_library()
        assert native.people_path() == native.PYTHON
        sc = replace(load("open-space"), duration=5.0)
        assert run_episode(sc, make_policy("heuristic", sc.variant), 0).people_loop == "python"
    finally:
        native._load_people.cache_clear()


def test_the_compiled_pose_is_numpys_or_not_used():
    """The deck's rays rotated in C (tofcast.c tof_pose) are numpy's to the bit
    where they are used, and with numpy's products forced the frames are the same."""
    from catchme.eval.sim.sensor import ToFDeck

    try:
        native.library()
    except native.NativeUnavailable:
        pytest.skip("the compiled cast does not build here")
    sc = load("open-space")
    deck = ToFDeck(sc.sensor)
    nat = deck._room(sc.world).native(deck)
    if not nat.pose_in_c:
        pytest.skip("here tof_pose is not numpy's products: numpy's run (the check at the deck's set-up)")
    rng = np.random.default_rng(3)
    people = np.array([[4.5, 3.6, 0.21, 0.0, 1.75]])
    for _ in range(50):
        pose = tuple(rng.uniform(1, 6, 2)) + (rng.uniform(0.3, 1.5), rng.uniform(-60, 60)) + \
            tuple(rng.uniform(-0.5, 0.5, 2))
        out = []
        for in_c in (True, False):
            nat.pose_in_c = in_c
            cast = deck._cast_native(sc.world, pose, people)
            out.append([x.tobytes() for x in (cast.dist, cast.lim, cast.person, nat.dirs, nat.org4, nat.r)])
        assert out[0] == out[1]


def test_a_pose_check_that_fails_leaves_numpys_products(monkeypatch):
    from catchme.eval.sim import sensor as sensor_mod
    from catchme.eval.sim.sensor import ToFDeck

    try:
        native.library()
    except native.NativeUnavailable:
        pytest.skip("the compiled cast does not build here")
    monkeypatch.setattr(sensor_mod, "_POSE_AGREES", {})
    monkeypatch.setattr(sensor_mod._NativeRoom, "_pose_agrees", lambda self, deck: False)
    sc = load("open-space")
    deck = ToFDeck(sc.sensor)
    assert deck._room(sc.world).native(deck).pose_in_c is False
