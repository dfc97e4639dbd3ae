"""Scenario files: the shipped ones load; malformed ones name the bad field."""
import copy
import glob
import os
import tomllib

import pytest

from catchme.eval.sim.scenario import SCENARIO_DIR, ScenarioError, load, parse

SHIPPED = sorted(glob.glob(os.path.join(SCENARIO_DIR, "*.toml")))
BASE = tomllib.loads((SCENARIO_DIR / "open-space.toml").read_text())


def test_the_thesis_setups_are_shipped():
    names = {os.path.basename(p)[:-5] for p in SHIPPED}
    assert {"open-space", "maze", "cage", "avoid-stop", "avoid-through", "avoid-wall",
            "detection", "focus"} <= names


@pytest.mark.parametrize("path", SHIPPED, ids=os.path.basename)
def test_shipped_load(path):
    sc = load(path)
    assert sc.duration > 0 and sc.people
    assert sc.world.seg.shape[1:] == (2, 2)


def test_load_by_name():
    assert load("cage").world.bounds == (0.0, 0.0, 3.0, 3.0)


def edit(path, value):
    d = copy.deepcopy(BASE)
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize("path, value, match", [
    (("people", 0, "mean_speed"), "fast", r'people\[0\]\.mean_speed: expected a number, got "fast"'),
    (("duration",), KeyError, r"duration: missing required field"),
    (("duration",), -3.0, r"duration: -3.0 is outside"),
    (("drone", "start"), [1.0], r"drone\.start: expected a list of 2 numbers"),
    (("drone", "start"), [50.0, 1.0], r"drone\.start: .* outside the room"),
    (("drone", "hight"), 1.0, r"drone\.hight: unknown field"),
    (("people", 0, "behaviour"), "dance", r"people\[0\]\.behaviour: expected one of chase, approach, circle"),
    (("room", "rectangle"), [0, 0, -1, 5], r"room\.rectangle: expected \[xmin"),
    (("room", "walls"), [[0, 0, 1]], r"room\.walls\[0\]: expected a list of 4"),
    (("sensor",), {"noise_rel": "big"}, r'sensor\.noise_rel: expected a number, got "big"'),
    (("sensor",), {"nois_rel": 0.1}, r"sensor\.nois_rel: unknown field"),
    (("flight",), {"kp": True}, r"flight\.kp: expected a number, got True"),
    (("randomise",), {"drag": [0.5, 0.1]}, r"randomise\.drag: low 0.5 above high 0.1"),
    (("randomise",), {"mass": [1, 2]}, r"randomise\.mass: unknown field"),
    (("variant",), "fast", r"variant: expected one of full, search, focus, avoid"),
    (("people",), {"behaviour": "chase"}, r"people: expected an array of tables"),
])
def test_bad_fields_are_named(path, value, match):
    with pytest.raises(ScenarioError, match=match):
        parse(edit(path, value))


def test_missing_person_field():
    d = copy.deepcopy(BASE)
    d["people"] = [{"behaviour": "circle"}]
    with pytest.raises(ScenarioError, match=r"people\[0\]\.circle_radius: missing required field"):
        parse(d)


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = = 3")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load(bad)
    with pytest.raises(ScenarioError, match="no such file or shipped scenario"):
        load(tmp_path / "nope.toml")


def test_ranges_and_overrides():
    d = edit(("randomise",), {"latency": [0.05, 0.05], "drag": 0.2})
    d["sensor"] = {"depth_mode": "slant", "subrays": 2}
    sc = parse(d)
    assert sc.latency_range == (0.05, 0.05) and sc.randomise["drag"] == (0.2, 0.2)
    assert sc.sensor.depth_mode == "slant" and sc.sensor.subrays == 2


def test_a_folder_named_like_a_shipped_scenario_is_not_read(tmp_path, monkeypatch):
    """`catchme reproduce --out detection` makes such a folder in the working directory."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "detection").mkdir()
    assert load("detection").name == "detection"  # the shipped file, not the folder
    with pytest.raises(ScenarioError, match="no such file or shipped scenario"):
        load(tmp_path)
