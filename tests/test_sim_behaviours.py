"""Person behaviours: the registry, plug-ins named "module:Class", entry points."""
import hashlib
import importlib.metadata
import math
import multiprocessing
import pickle
import tomllib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import plugin_behaviours
from catchme.eval.sim import calibration
from catchme.eval.registry import LoadError, Registry, RegistryError, UnknownNameError
from catchme.eval.sources import source_files
from catchme.eval.sim import BEHAVIOURS, ScenarioError, behaviour_sources, load, parse, register_behaviour, run_episode
from catchme.eval.sim.behaviours import behaviour_class
from catchme.eval.sim.people import Approach, Chaser, Circle
from catchme.eval.sim.runner import build_people

HERE = Path(__file__).resolve().parent
GROUP = "catchme.behaviours"


class Hover:
    def step(self, frames, yaw, t):
        return (0.0, 0.0, 0.0)


ROOM = """
duration = 3.0
[room]
rectangle = [0.0, 0.0, 8.0, 4.0]
[drone]
start = [1.0, 2.0]
"""
WALK = ROOM + """
[[people]]
behaviour = "plugin_behaviours:Walker"
start = [2.0, 1.0]
speed = 0.8
t_start = [0.5, 1.0]
[[people]]
behaviour = "plugin_behaviours:Standing"
start = [6.0, 3.0]
"""


def person(behaviour, **fields):
    """A scenario document with one person."""
    d = tomllib.loads(ROOM)
    d["people"] = [{"behaviour": behaviour, **fields}]
    return d


# --- the generic registry ------------------------------------------------------------

def test_registry_register_get_names_in_order():
    r = Registry("widget", "catchme.test-none")
    assert r.register("b", 2) == 2 and r.register("a", 1) == 1
    assert r.names() == ["b", "a"] and list(r) == ["b", "a"] and len(r) == 2
    assert "a" in r and "c" not in r and r.get("a") == 1 and r.resolve("b") == 2
    r.register("a", 10, replace=True)
    assert r.get("a") == 10


@pytest.mark.parametrize("name, match", [
    ("b", r"widget 'b' is already registered; pick another name or pass replace=True"),
    ("", r"expected a non-empty string without ':'"),
    ("x:y", r"expected a non-empty string without ':'"),
])
def test_registry_refuses_bad_or_taken_names(name, match):
    r = Registry("widget", "catchme.test-none")
    r.register("b", 2)
    with pytest.raises(ValueError, match=match):
        r.register(name, 3)
    assert r.get("b") == 2


def test_registry_unknown_name_lists_known_ones_in_one_line():
    r = Registry("widget", "catchme.test-none")
    r.register("b", 2), r.register("a", 1)
    with pytest.raises(UnknownNameError) as e:
        r.get("c")
    assert isinstance(e.value, KeyError) and isinstance(e.value, RegistryError)
    assert str(e.value) == "unknown widget 'c'; known: b, a (or \"module:Attr\")"


@pytest.mark.parametrize("ref, want", [
    ("json:JSONDecoder", __import__("json").JSONDecoder),
    ("json:decoder.JSONDecoder", __import__("json").decoder.JSONDecoder),
    ("os.path:join", __import__("os").path.join),
])
def test_resolve_imports_module_attr(ref, want):
    assert Registry("widget", "catchme.test-none").resolve(ref) is want


@pytest.mark.parametrize("ref, match", [
    ("nosuchmodule_q7:X", r"^nosuchmodule_q7:X: no module named 'nosuchmodule_q7' \(install it or put"),
    ("json:Nope", r"^json:Nope: json has no attribute 'Nope'$"),
    ("json:", r'^json:: expected "module:Attr"$'),
    (":X", r'^:X: expected "module:Attr"$'),
    ("broken_mod_q7:X", r"^broken_mod_q7:X: importing broken_mod_q7 failed: ZeroDivisionError: division by zero$"),
])
def test_resolve_failures_are_one_line_naming_the_ref(ref, match, tmp_path, monkeypatch):
    (tmp_path / "broken_mod_q7.py").write_text("X = 1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(LoadError, match=match) as e:
        Registry("widget", "catchme.test-none").resolve(ref)
    assert "\n" not in str(e.value)


def fake_entry_points(monkeypatch, *eps):
    calls = []

    def entry_points(group=None, **kw):
        calls.append(group)
        return [importlib.metadata.EntryPoint(n, v, GROUP) for n, v in eps] if group == GROUP else []

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    return calls


def test_entry_points_scanned_once_on_first_lookup_and_loaded_on_use(monkeypatch):
    calls = fake_entry_points(monkeypatch, ("walker", "plugin_behaviours:Walker"),
                              ("broken", "nosuchmodule_q7:Walker"))
    r = Registry("person behaviour", GROUP)
    r.register("stand", plugin_behaviours.Standing)
    assert calls == []  # registering is cheap: no metadata scan
    assert r.get("stand") is plugin_behaviours.Standing  # unrelated lookups do not load plug-ins
    assert r.names() == ["stand", "walker", "broken"] and calls == [GROUP]
    assert r.get("walker") is plugin_behaviours.Walker
    with pytest.raises(LoadError, match=r"person behaviour plug-in 'broken' \(nosuchmodule_q7:Walker, "
                                        r"entry point group catchme.behaviours\) failed to load"):
        r.get("broken")
    with pytest.warns(UserWarning, match=r"plug-in 'broken'"):
        assert [n for n, _ in r.items()] == ["stand", "walker"]
    assert calls == [GROUP]


def test_entry_point_cannot_take_a_registered_name(monkeypatch):
    fake_entry_points(monkeypatch, ("stand", "plugin_behaviours:Walker"))
    r = Registry("person behaviour", GROUP)
    r.register("stand", plugin_behaviours.Standing)
    with pytest.warns(UserWarning, match=r"plug-in 'stand' \(plugin_behaviours:Walker\) ignored"):
        assert r.get("stand") is plugin_behaviours.Standing


def test_entry_point_behaviour_runs_from_a_scenario(monkeypatch):
    fake_entry_points(monkeypatch, ("walker", "plugin_behaviours:Walker"))
    monkeypatch.setattr(BEHAVIOURS, "_objs", dict(BEHAVIOURS._objs))
    monkeypatch.setattr(BEHAVIOURS, "_pending", {})
    monkeypatch.setattr(BEHAVIOURS, "_scanned", False)
    sc = parse(person("walker", start=[2.0, 1.0], speed=0.5))
    assert BEHAVIOURS.names() == ["chase", "approach", "circle", "replay", "lead-chase", "walker"]
    tr = run_episode(sc, Hover(), seed=1, log_frames=False)
    assert tr.people[-1, 0, 0] > 3.0 and tr.people[-1, 0, 1] == 1.0


@pytest.mark.parametrize("obj, want", [
    (plugin_behaviours.Walker, [HERE / "plugin_behaviours.py"]),
    (plugin_behaviours, [HERE / "plugin_behaviours.py"]),
])
def test_source_files_of_a_top_level_module(obj, want):
    assert source_files(obj) == want


def test_source_files_of_a_shipped_behaviour_are_what_it_executes():
    files = source_files(Chaser)
    root = Path(__file__).resolve().parent.parent / "eval"
    assert files == sorted(files)
    assert {root / "sim" / "people.py", root / "sim" / "planner.py", root / "sim" / "world.py"} <= set(files)
    assert not any("studies" in f.parts or "cli" in f.parts for f in files)


# --- the shipped behaviours go through the registry -----------------------------------

@pytest.mark.parametrize("name, cls", [("chase", Chaser), ("approach", Approach), ("circle", Circle)])
def test_shipped_behaviours_are_registered(name, cls):
    assert BEHAVIOURS.get(name) is cls and behaviour_class(name) is cls
    with pytest.raises(ValueError, match=rf"person behaviour '{name}' is already registered"):
        register_behaviour(name, plugin_behaviours.Walker)
    assert BEHAVIOURS.get(name) is cls


@pytest.mark.parametrize("name, cls", [("open-space", Chaser), ("maze", Chaser), ("focus", Circle),
                                       ("avoid-stop", Approach)])
def test_shipped_scenarios_build_registered_classes(name, cls):
    sc = load(name)
    assert [type(p) for p in build_people(sc, np.random.default_rng(0))] == [cls]
    assert behaviour_sources(sc) == []


CAL = {"chaser_reaction": 0.8, "chaser_commit_distance": 2.0, "circle_lateral_accel": 1.0,
       "circle_reversal_interval": 2.0}
CROWD = """
duration = 10.0
[room]
rectangle = [0.0, 0.0, 6.0, 6.0]
walls = [[3.0, 1.0, 3.0, 5.0]]
[drone]
start = [4.5, 3.0]
[[people]]
behaviour = "chase"
start = [1.0, 3.0]
t_start = [0.0, 1.0]
radius = 0.25
[[people]]
behaviour = "chase"
start = [1.0, 1.0]
radius = 0.15
[[people]]
behaviour = "circle"
circle_radius = 1.0
[[people]]
behaviour = "approach"
start = [5.5, 5.5]
t_start = [0.5, 2.0]
through = true
"""


def people_digest(sc, seed, steps=600):
    """People stepped against a scripted drone path, with the run's people generator."""
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    ppl = build_people(sc, rng)
    h = hashlib.sha256()
    for k in range(steps):
        t = k * 0.01
        d = (sc.start[0] + 0.5 * math.sin(0.7 * t), sc.start[1] + 0.4 * math.cos(0.5 * t))
        for p in ppl:
            p.step(t, 0.01, d)
            h.update(np.array([p.x, p.y, p.heading, p.speed]).tobytes())
    return h.hexdigest()[:16]


# Computed with the if-chain build_people of commit 4288f05 (before the registry):
# the registry must not change a single draw or float.
@pytest.mark.parametrize("name, calibrated, digest", [
    # open space and maze: the chase logs' speeds in the files (general1, maze1)
    # open space: the person 2.4 m away, setting off at 5.9-7.9 s (the chase logs' start),
    # so within the 6 s stepped here calibrated and not give one trajectory
    ("open-space", False, "3da0dcc21a859b69"),
    ("open-space", True, "3da0dcc21a859b69"),
    # maze: the plan its log allows (eval/studies/maze_plan.py), both starts maze1's
    ("maze", False, "068f965117f70623"),
    # cage: the chaser comes no nearer than arm's length (reach, fitted to the
    # chase logs) and walks on past (at_reach "pass"), holding off it circles
    ("cage", False, "8295760d66f4552a"),
    ("cage", True, "358aeb9d2c7cfffe"),
    # avoid-* and focus fitted to the thesis's flights (issue 12: approach profile;
    # speed, wander, walk-in); the crowd rows still pin the default behaviours.
    # avoid-*: the speed is the thesis's run-in measure (run_in), avoid-stop and
    # avoid-wall stop at a speed-dependent, per-run farthest point (stop_slope, stop_sd);
    # all three walk at the drone where it is until 2 m away (aim_until).
    ("avoid-stop", False, "314410593b8a529c"),
    ("avoid-through", False, "4b1b8c52b692886e"),
    # avoid-wall: drone and person 0.2 m further from the wall (1.0 m, eval/studies/wall_hold.py)
    ("avoid-wall", False, "405fe1b22ee4ec45"),
    # focus: the walker circles the drone where it is (follow), the digest's drone path moves
    ("focus", False, "27c1793ba7914f60"),
    ("focus", True, "66bfc0ca40e4cf5d"),
    ("detection", False, "624ea33ddfcae9c6"),
    ("crowd", False, "2c462d96aea34428"),
    ("crowd", True, "414c0ba5b256fbea"),
])
def test_shipped_behaviours_trajectories_unchanged(name, calibrated, digest):
    sc = parse(tomllib.loads(CROWD), "crowd") if name == "crowd" else load(name)
    if calibrated:
        sc = calibration.apply(sc, CAL)
    assert people_digest(sc, 7) == digest


# --- a user's behaviour named "module:Class" in a scenario file -----------------------

def test_plugin_behaviour_end_to_end_deterministic(tmp_path):
    path = tmp_path / "walk.toml"
    path.write_text(WALK)
    sc = load(path)
    assert [p.behaviour for p in sc.people] == ["plugin_behaviours:Walker", "plugin_behaviours:Standing"]
    assert sc.people[0].options == {"start": (2.0, 1.0), "heading_deg": 0.0, "speed": 0.8,
                                    "t_start": (0.5, 1.0)}
    a, b = (run_episode(sc, Hover(), seed=5) for _ in range(2))
    for x, y in ((a.pose, b.pose), (a.people, b.people), (a.frames, b.frames)):
        assert np.array_equal(x, y, equal_nan=True)
    walker, standing = a.people[:, 0], a.people[:, 1]
    assert np.all(standing == (6.0, 3.0)) and np.all(walker[:, 1] == 1.0)
    t0 = a.t[np.argmax(walker[:, 0] > 2.0)] - 0.01  # the start time drawn from the run's rng
    assert 0.5 <= t0 <= 1.0
    # 0.8 m/s from t0, minus the 3 m/s^2 ramp's lag of v^2 / 2a.
    assert walker[-1, 0] - 2.0 == pytest.approx(0.8 * (3.0 - t0) - 0.8 ** 2 / 6.0, abs=0.02)
    c = run_episode(sc, Hover(), seed=6)
    assert not np.array_equal(c.people[:, 0], walker)  # another seed, another start time


def test_shared_dict_lives_for_one_build():
    sc = parse(person("plugin_behaviours:Walker", start=[2.0, 1.0]) | {"people": [
        {"behaviour": "plugin_behaviours:Walker", "start": [2.0, y]} for y in (1.0, 2.0, 3.0)]})
    for _ in range(2):
        assert [p.index for p in build_people(sc, np.random.default_rng(0))] == [1, 2, 3]


def test_plugin_behaviour_sources_and_pickle():
    sc = parse(tomllib.loads(WALK))
    assert behaviour_sources(sc) == [HERE / "plugin_behaviours.py"]
    back = pickle.loads(pickle.dumps(sc))
    assert back.people == sc.people
    assert [type(p) for p in build_people(back, np.random.default_rng(0))] == [
        plugin_behaviours.Walker, plugin_behaviours.Standing]


@pytest.mark.slow
def test_plugin_behaviour_in_a_worker_process():
    sc = parse(tomllib.loads(WALK))
    ctx = multiprocessing.get_context("forkserver")  # what catchme.eval.harness.executors uses
    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
        remote = pool.submit(run_episode, sc, Hover(), 5, log_frames=False).result(timeout=120)
    assert np.array_equal(remote.people, run_episode(sc, Hover(), 5, log_frames=False).people)


@pytest.mark.parametrize("behaviour, fields, match", [
    # a plug-in's options are checked exactly like the shipped ones'
    ("plugin_behaviours:Walker", {"start": [2.0, 1.0], "sped": 1.0}, r"^people\[0\]\.sped: unknown field$"),
    ("plugin_behaviours:Walker", {"start": [2.0, 1.0], "speed": "fast"},
     r'^people\[0\]\.speed: expected a number, got "fast"$'),
    ("plugin_behaviours:Walker", {"start": [2.0, 1.0], "speed": -1.0}, r"^people\[0\]\.speed: -1.0 is outside"),
    ("plugin_behaviours:Walker", {"start": [2.0, 1.0], "heading_deg": "north"},
     r'^people\[0\]\.heading_deg: expected a number, got "north"$'),
    ("plugin_behaviours:Walker", {"start": [2.0, 1.0], "t_start": [2.0, 1.0]},
     r"^people\[0\]\.t_start: low 2.0 above high 1.0$"),
    ("plugin_behaviours:Walker", {"start": [2.0]}, r"^people\[0\]\.start: expected a list of 2 numbers"),
    ("plugin_behaviours:Walker", {"speed": 1.0}, r"^people\[0\]\.start: missing required field$"),
    ("plugin_behaviours:Walker", {"start": [2.0, 1.0], "radius": "wide"},
     r'^people\[0\]\.radius: expected a number, got "wide"$'),
    ("plugin_behaviours:Standing", {"start": [2.0, 1.0], "speed": 1.0}, r"^people\[0\]\.speed: unknown field$"),
    ("approach", {"start": [2.0, 1.0], "through": 1}, r"^people\[0\]\.through: expected true or false, got 1$"),
    ("chase", {"start": [2.0, 1.0], "heading_deg": 0.0}, r"^people\[0\]\.heading_deg: unknown field$"),
    # names and references that do not resolve
    ("dance", {}, r'^people\[0\]\.behaviour: expected one of chase, approach, circle, replay, lead-chase or "module:Class", '
                  r'got "dance"$'),
    ("nosuchmodule_q7:Walker", {}, r"^people\[0\]\.behaviour: nosuchmodule_q7:Walker: no module named "
                                   r"'nosuchmodule_q7'"),
    ("plugin_behaviours:Runner", {}, r"^people\[0\]\.behaviour: plugin_behaviours:Runner: plugin_behaviours "
                                     r"has no attribute 'Runner'$"),
    ("plugin_behaviours:NoOptions", {}, r"^people\[0\]\.behaviour: person behaviour "
                                        r"plugin_behaviours:NoOptions: needs OPTIONS and DEFAULTS"),
    ("math:pi", {}, r"^people\[0\]\.behaviour: person behaviour math:pi: needs OPTIONS"),
    (3, {}, r"^people\[0\]\.behaviour: expected a string, got 3$"),
])
def test_person_table_errors_name_field_and_value(behaviour, fields, match):
    with pytest.raises(ScenarioError, match=match) as e:
        parse(person(behaviour, **fields))
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("cls_body, match", [
    ({"OPTIONS": {"speed": "fast"}}, r"option kinds \{'speed': 'fast'\} not in num, real, range, vec2, bool"),
    ({"OPTIONS": {"radius": "num"}}, r"options \['radius'\] are reserved for every person"),
    ({"OPTIONS": {"a": "num"}, "DEFAULTS": {"b": 1.0}}, r"DEFAULTS \['b'\] are not in OPTIONS"),
    ({"OPTIONS": {"a": "num"}}, r"needs a build\(options, params, scenario, rng, shared\) classmethod"),
])
def test_register_behaviour_checks_the_class(cls_body, match):
    with pytest.raises(TypeError, match=match):
        register_behaviour("bad-one", type("Bad", (), cls_body))
    assert "bad-one" not in BEHAVIOURS


def test_register_behaviour_by_name(monkeypatch):
    monkeypatch.setattr(BEHAVIOURS, "_objs", dict(BEHAVIOURS._objs))
    assert register_behaviour("stand", plugin_behaviours.Standing) is plugin_behaviours.Standing
    with pytest.raises(ValueError, match=r"'stand' is already registered"):
        register_behaviour("stand", plugin_behaviours.Walker)
    sc = parse(person("stand", start=[5.0, 2.0]))
    assert sc.people[0].behaviour == "stand"
    assert np.all(run_episode(sc, Hover(), seed=0, log_frames=False).people == (5.0, 2.0))


def test_registry_import_is_light():
    import subprocess
    import sys
    code = "import sys, catchme.eval.registry; print(sorted({'numpy', 'importlib.metadata'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
