"""MpcPolicy: interface, bad inputs, fallback, and the focus scene."""
import math

import numpy as np
import pytest

from catchme.eval.studies.scenes import focus_scene, in_view_fraction
from catchme.mpc import MpcPolicy, MpcSettings, pack
from catchme.policy import HeuristicPolicy, HeuristicSettings
from catchme.policy.avoidance import BLIND
from catchme.policy.frames import FRAME_PERIOD

S = MpcSettings()


def _bounded(cmd):
    a = cmd.as_array()
    return (np.all(np.isfinite(a)) and abs(a[0]) <= S.model.max_speed + 1e-9 and abs(a[1]) <= S.model.max_speed + 1e-9
            and abs(a[2]) <= S.model.max_yaw_rate + 1e-9)


def test_interface():
    for variant in ("full", "avoid"):
        pol = MpcPolicy(variant=variant)
        cmd = pol.step(np.full((4, 8, 8), 2.0), 0.0, 0.0)
        assert _bounded(cmd)
        d = pol.diagnostics()
        for key in ("state", "solve_status", "solve_iterations", "solve_time", "fallbacks"):
            assert key in d
        assert d["solve_status"] == "solved" and d["fallbacks"] == 0
        pol.reset()
    for bad in ("qrqp", "c"):  # "c" is no longer resolved here: mpc never imports codegen
        with pytest.raises(ValueError, match="unknown solver"):
            MpcPolicy(solver=bad)
    with pytest.raises(ValueError):
        MpcPolicy(variant="search")


def test_search_rotation_in_open_space():
    pol = MpcPolicy()
    rates = [pol.step(np.full((4, 8, 8), np.nan), 0.0, k * FRAME_PERIOD).yaw_rate for k in range(30)]
    assert abs(rates[-1] - math.radians(25.0)) < 0.02
    assert MpcPolicy(variant="avoid").step(np.full((4, 8, 8), np.nan), 0.0, 0.0).yaw_rate == pytest.approx(0, abs=1e-4)


@pytest.mark.parametrize("frames", [None, "junk", np.full((4, 8, 8), np.nan), np.full((4, 8, 8), np.inf),
                                    np.full((4, 8, 8), -1.0), np.full((4, 8, 8), 0.05), np.zeros((3, 8))])
def test_bad_frames_give_bounded_commands(frames):
    pol = MpcPolicy()
    for k in range(5):
        assert _bounded(pol.step(frames, [math.nan, math.inf, None, 0.0, "x"][k], [0.0, math.nan, -1.0, None, 5][k]))


def test_bad_parameters_pack_finite():
    nan32 = np.full(32, np.nan)
    for sm, free, pos, vel in [(nan32, nan32, None, None), (np.full(32, np.inf), np.full(32, np.inf), [np.nan, 1], [np.inf, 0]),
                               (np.full(32, -5.0), np.full(32, -1.0), [0.0, 0.0], [1e9, -1e9]), (np.ones(5), np.ones(7), None, None)]:
        p = pack(S, [np.nan, np.inf], np.nan, [np.inf, -np.inf, np.nan], sm, BLIND, free, pos, vel, True, np.nan, np.inf)
        assert np.all(np.isfinite(p))
        pol = MpcPolicy()
        r = pol.solver.solve(p)
        assert r.ok and np.all(np.isfinite(r.z))


def test_solver_failure_falls_back_and_counts(monkeypatch):
    pol = MpcPolicy()
    frames = np.full((4, 8, 8), np.nan)
    frames[0] = 0.5  # something close in front

    def broken(p):
        from catchme.mpc.solver import SolveResult
        return SolveResult(np.full(32, np.nan), np.full(98, np.nan), "error: test", False, 0, 0.0)

    monkeypatch.setattr(pol.solver, "solve", broken)
    cmd = pol.step(frames, 0.0, 0.0)
    assert _bounded(cmd) and cmd.vx < 0  # the heuristic's avoidance: away from the front
    assert pol.diagnostics()["fallbacks"] == 1 and pol.diagnostics()["fallback"]


@pytest.mark.parametrize("radius", [0.75, 1.0])
def test_mpc_keeps_circling_object_in_view_better_than_yaw_pid(radius):
    """Pure focus (no translation), ideal yaw follower, 2 m/s with reversals:
    the yaw plan against the yaw PID, both on the prose perception (the as-flown
    one never detects the person in this synthetic scene, for either policy:
    ``test_as_flown_perception_never_detects_in_the_synthetic_focus_scene``).

    At 0.75 m only "not worse": the bearing filter is tuned in the simulator
    (docs/mpc.md, "Why these values"), where it keeps 1 m in view on
    every dev seed; in this latency-free scene it gains little at 0.75 m.
    """
    h = in_view_fraction(focus_scene(HeuristicPolicy(variant="focus"), radius))
    # the focus variant, like for like with the heuristic's (the full variant's
    # u_prev, norm-bounded since issue 13, moved it at 1 m from 0.68 to 0.64)
    m = in_view_fraction(focus_scene(MpcPolicy(variant="focus", perception="as_written"), radius))
    if radius >= 1.0:
        assert m > h + 0.15, (m, h)
        assert m >= 0.65, m
    else:
        assert m >= h, (m, h)


@pytest.mark.parametrize("radius", [0.75, 1.0])
def test_as_flown_perception_never_detects_in_the_synthetic_focus_scene(radius):
    """Measured, not wished: with the C app's perception neither policy enters
    FOCUS in ``catchme.eval.studies.scenes.focus_scene`` (the prose reading does)."""
    from catchme.policy.settings import HeuristicSettings
    for pol in (HeuristicPolicy(HeuristicSettings.as_flown(), variant="focus"), MpcPolicy(variant="focus")):
        assert not np.any(focus_scene(pol, radius)["focus"])
    assert np.any(focus_scene(MpcPolicy(variant="focus", perception="as_written"), radius)["focus"])


@pytest.mark.parametrize("perception, exit_rule", [("as_flown", "quiet"), ("as_python_controller", "quiet"),
                                                   ("as_written", "lost")])
def test_perception_readings(perception, exit_rule):
    pol = MpcPolicy(perception=perception)
    assert pol.heuristic_settings.machine.focus_exit.value == exit_rule
    assert pol.heuristic_settings.histogram.rows == pol.settings.perception_rows
    want = getattr(HeuristicSettings, perception)(histogram={"rows": tuple(pol.settings.perception_rows)})
    assert pol.heuristic_settings == want
    with pytest.raises(ValueError, match="perception must be one of"):
        MpcPolicy(perception="as_guessed")
