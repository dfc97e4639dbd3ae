"""The compiled cast (catchme.eval.sim.native, eval/sim/tofcast.c) against the
numpy path: the same frames to the last bit on the rooms, bodies and settings
of tests/test_sim_sensor_cast.py; the fallback to numpy where no compiler
works; the run's record and the harness's key saying which path ran."""
import zlib
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim import native
from catchme.eval.sim.sensor import SensorParams, ToFDeck, attitude_matrix
from catchme.eval.sim.world import World

from test_sim_sensor_cast import CASES, SETTINGS, people, poses, room


def _decks(params):
    return ToFDeck(params, native=True), ToFDeck(params, native=False)


@pytest.mark.parametrize("room_kind, body, setting", CASES)
def test_native_cast_equals_numpy(room_kind, body, setting):
    world, xs, ys = room(room_kind)
    fast, ref = _decks(replace(SensorParams(), **SETTINGS[setting]))
    assert (fast.cast_path, ref.cast_path) == ("native", "numpy")
    rng = np.random.default_rng(zlib.crc32(f"native/{room_kind}/{body}/{setting}".encode()))
    seen = {"valid": 0, "invalid": 0, "person": 0}
    for pose in poses(rng, xs, ys, 16):
        ppl = people(body, rng, pose)
        got, want = fast.ideal_full(world, pose, ppl), ref.ideal_full(world, pose, ppl)
        for name, g, w in zip(("dist", "limit", "person"), got, want):
            assert g.shape == w.shape and g.dtype == w.dtype, name
            assert np.array_equal(g, w, equal_nan=True), f"{name} differs at pose {pose}"
        noisy = fast.measure(world, pose, ppl, np.random.default_rng(3))
        assert np.array_equal(noisy, ref.measure(world, pose, ppl, np.random.default_rng(3)), equal_nan=True)
        seen["valid"] += int(np.isfinite(got[0]).sum())
        seen["invalid"] += int(np.isnan(got[0]).sum())
        seen["person"] += int(got[2].sum())
    assert seen["valid"] and seen["invalid"]
    assert (seen["person"] > 0) == (body != "none")


NOISE = {
    "defaults": {},
    "noisy, people drop near": {"noise_abs": 0.02, "noise_rel": 0.05, "person_near_drop": 0.4, "near_drop": 0.9},
    "sharp limit, many dropouts": {"limit_width": 1e-12, "p_dropout": 0.5, "min_range": 0.4, "near_range": 0.0},
}


@pytest.mark.parametrize("noise", NOISE)
def test_native_noise_equals_numpy(noise):
    """measure: the compiled half of corrupt gives numpy's noisy frames, draw for draw."""
    world, xs, ys = room("boxes")
    fast, ref = _decks(replace(SensorParams(), **NOISE[noise]))
    rng = np.random.default_rng(zlib.crc32(noise.encode()))
    r1, r2 = np.random.default_rng(11), np.random.default_rng(11)
    valid = 0
    for pose in poses(rng, xs, ys, 20):
        ppl = people("walker", rng, pose)
        got, want = fast.measure(world, pose, ppl, r1), ref.measure(world, pose, ppl, r2)
        assert got.shape == want.shape and got.dtype == want.dtype
        assert np.array_equal(got, want, equal_nan=True), f"noisy frame differs at pose {pose}"
        valid += int(np.isfinite(got).sum())
    assert valid and r1.random() == r2.random()  # the streams stay aligned


def test_native_comparison_can_fail():
    """A change far below any model effect shows: the compiled frame at a pose
    1e-9 m off is not the numpy one."""
    world, _, _ = room("boxes")
    fast, ref = _decks(SensorParams())
    pose = (2.9, 3.1, 0.8, 0.4, 0.05, -0.02)
    assert np.array_equal(fast.ideal_full(world, pose)[0], ref.ideal_full(world, pose)[0], equal_nan=True)
    moved = (2.9 + 1e-9, 3.1, 0.8, 0.4, 0.05, -0.02)
    assert not np.array_equal(fast.ideal_full(world, moved)[0], ref.ideal_full(world, pose)[0], equal_nan=True)


def test_face_at_its_reach_takes_pythons_test(monkeypatch):
    """A face within 1e-9 m of its reach: the compiled cast asks the numpy
    reach test (world.cast's arithmetic) and casts the faces it keeps."""
    pose = (1.0, 1.0, 0.7, 0.0, 0.0, 0.0)
    fast, ref = _decks(SensorParams())
    r = attitude_matrix(*pose[3:])
    org4 = fast.body_origins @ r.T + pose[:3]
    c = org4.mean(axis=0)
    spread = float(np.abs(org4[:, :2] - c[:2]).max())
    reach = float(fast.reach(0.6))
    x = c[0] + reach + spread  # a face across +x exactly at its reach from the centre
    seg = np.array([[[x, c[1] - 2.0], [x, c[1] + 2.0]], [[0.0, -1.0], [0.0, 3.0]]])
    world = World(seg=seg, zlo=np.zeros(2), zhi=np.full(2, 3.0), reflectance=np.full(2, 0.6))
    calls = []
    room_cls = type(fast._room(world))
    within = room_cls.within_reach

    def counted(self, origins):
        calls.append(1)
        return within(self, origins)

    monkeypatch.setattr(room_cls, "within_reach", counted)
    got = fast.ideal_full(world, pose)
    assert calls, "the compiled reach test did not hand the face at its limit to Python"
    want = ref.ideal_full(world, pose)
    for g, w in zip(got, want):
        assert np.array_equal(g, w, equal_nan=True)


def test_depths_at_their_range_limit_agree():
    """Rays whose depth is their range limit to the last bits (the compiled
    cast decides far-off depths by bounds and these by numpy's arithmetic):
    range_white is set so that a face's ray lands on its limit, then nudged
    by an ulp either way."""
    world, _, _ = room("open")
    pose = (2.0, 3.0, 1.1, 0.3, 0.04, -0.03)
    base = SensorParams()
    probe = ToFDeck(base, native=False)
    t, cls, refl, cosi = probe._cast(world, pose, None, True)
    depth = t * probe.axis_cos4
    k = np.flatnonzero((cls.ravel() == 0) & np.isfinite(depth.ravel()))  # rays on a face (WALL)
    assert len(k) > 10
    decided = 0
    for i in k[:: max(1, len(k) // 6)]:
        rw = float(depth.ravel()[i] / np.sqrt(refl.ravel()[i] * cosi.ravel()[i] / 0.88))
        for r in (np.nextafter(rw, 0), rw, np.nextafter(rw, 10)):
            fast, ref = _decks(replace(base, range_white=float(r)))
            got, want = fast.ideal_full(world, pose), ref.ideal_full(world, pose)
            for g, w in zip(got, want):
                assert np.array_equal(g, w, equal_nan=True), f"range_white {r!r}"
            decided += int(np.isfinite(got[0]).sum())
    assert decided


def test_without_a_compiler_the_numpy_path_runs(no_compiler):
    assert native.path() == "numpy"
    assert ToFDeck(SensorParams()).cast_path == "numpy"
    assert native.describe() == {"path": "numpy"}
    with pytest.raises(native.NativeUnavailable, match="no-such-cc"):
        ToFDeck(SensorParams(), native=True)


def test_a_failing_compiler_falls_back(monkeypatch, failing_compiler):
    assert native.path() == "numpy"
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "1")
    with pytest.raises(native.NativeUnavailable, match="false failed"):
        native.path()
    assert not list(failing_compiler.glob("*.so"))


def test_an_unwritable_cache_falls_back(monkeypatch, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("CATCHME_SIM_CACHE", str(blocker / "cache"))
    monkeypatch.delenv("CATCHME_SIM_NATIVE", raising=False)
    assert native.path() == "numpy"
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "1")
    with pytest.raises(native.NativeUnavailable, match="build cache"):
        native.path()


def test_the_setting_forces_the_path(monkeypatch):
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "0")
    assert native.path() == "numpy" and ToFDeck(SensorParams()).cast_path == "numpy"
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "1")
    assert native.path() == "native" and ToFDeck(SensorParams()).cast_path == "native"
    monkeypatch.setenv("CATCHME_SIM_NATIVE", "maybe")
    with pytest.raises(native.NativeUnavailable, match="CATCHME_SIM_NATIVE"):
        native.path()


def test_builds_are_cached_by_source_compiler_and_flags(monkeypatch, tmp_path):
    cc = native.compiler()
    lib = native.build(cc, tmp_path)
    assert lib.name == f"tofcast-{native.digest(cc)}.so" and lib.is_file()
    stamp = lib.stat().st_mtime_ns
    assert native.build(cc, tmp_path) == lib and lib.stat().st_mtime_ns == stamp  # not built again
    assert native.digest([*cc, "-DX"]) != native.digest(cc)
    assert "-ffp-contract=off" in native.FLAGS
    monkeypatch.setattr(native, "FLAGS", native.FLAGS + ("-O0",))
    assert native.digest(cc) != lib.name[len("tofcast-"):-3]


def test_the_record_and_the_rows_say_which_cast_ran(monkeypatch):
    """Both paths fly the same episode; the trajectory names its path, and the
    harness's tree of a cell differs between the paths (no row reused across)."""
    from catchme.eval.cli.sim import make_policy
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import all_cells
    from catchme.eval.sim import load, run_episode

    sc = replace(load("open-space"), duration=4.0)
    cell = all_cells(["open-space"])[0]
    fly = {}
    deps = {}
    for flag in ("1", "0"):
        monkeypatch.setenv("CATCHME_SIM_NATIVE", flag)
        fly[flag] = run_episode(sc, make_policy("heuristic", sc.variant), 0, stop_on_crash=False)
        deps[flag] = simhook.dependencies(cell)["sensor_cast"]
    assert fly["1"].sensor_cast == "native" and fly["0"].sensor_cast == "numpy"
    assert fly["1"].summary()["sensor_cast"] == "native"
    assert np.array_equal(fly["1"].frames, fly["0"].frames, equal_nan=True)
    assert np.array_equal(fly["1"].pose, fly["0"].pose)
    assert deps["1"]["path"] == "native" and deps["0"] == {"path": "numpy"}
    assert deps["1"]["source"] and "-ffp-contract=off" in deps["1"]["flags"]


def test_editing_the_c_source_changes_the_rows_tree(monkeypatch, tmp_path):
    """tofcast.c is no Python module of the run's import closure: its digest
    reaches each cell's tree through the sensor_cast entry."""
    from catchme.eval.harness import simhook
    from catchme.eval.harness.protocols import all_cells
    from catchme.eval.harness.runner import cell_tree

    monkeypatch.setenv("CATCHME_SIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("CATCHME_SIM_NATIVE", raising=False)
    cell = all_cells(["open-space"])[0]
    before = simhook.dependencies(cell)
    edited = tmp_path / "tofcast.c"
    edited.write_text(native.SOURCE.read_text() + "\n/* an edit */\n")
    monkeypatch.setattr(native, "SOURCE", edited)
    after = simhook.dependencies(cell)
    assert before["sensor_cast"]["path"] == after["sensor_cast"]["path"] == "native"
    assert before["sensor_cast"]["source"] != after["sensor_cast"]["source"]
    assert cell_tree(cell, before, {}, "sim") != cell_tree(cell, after, {}, "sim")
