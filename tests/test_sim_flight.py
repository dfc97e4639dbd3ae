"""Flight model of catchme.eval.sim.flight: step response, limits, yaw, watchdog."""
import math
from dataclasses import replace

import numpy as np
import pytest

from catchme.eval.sim.flight import G, FlightParams, initial_state, motors_stopped, sample_params, step


def fly(cmd, seconds, p=FlightParams(), s=None, fresh_every=1):
    s = s or initial_state(0, 0, 1)
    out = []
    for k in range(int(round(seconds / p.dt))):
        s = step(s, p, cmd, fresh=(k % fresh_every == 0))
        out.append(s)
    return out


@pytest.mark.parametrize("v", [0.5, 0.75, 1.0])
def test_velocity_step_response(v):
    """Thesis-notes 1: a 0.75 m/s step reaches its target in about 0.5 s."""
    p = replace(FlightParams(), drag=0.0)
    tr = fly((v, 0.0, 0.0), 3.0, p)
    vx = np.array([s.vx for s in tr])
    t90 = (np.argmax(vx >= 0.9 * v) + 1) * p.dt
    assert 0.3 <= t90 <= 0.7
    assert vx.max() <= 1.2 * v  # closed loop damping ~0.6: ~10 % overshoot
    assert vx[-1] == pytest.approx(v, rel=0.02)
    assert abs(tr[-1].y) < 1e-12


def test_tilt_and_acceleration_limits():
    p = FlightParams()
    tr = fly((5.0, 0.0, 0.0), 1.5, p)
    tilt = np.degrees([s.tx for s in tr])
    assert tilt.max() <= p.tilt_max + 1e-9
    assert tilt.max() > p.tilt_max - 0.5  # it does saturate
    acc = np.diff([0.0] + [s.vx for s in tr]) / p.dt
    assert acc.max() <= G * math.tan(math.radians(20)) + 1e-9


@pytest.mark.parametrize("yaw_deg, want", [(0, (1, 0)), (90, (0, 1)), (180, (-1, 0))])
def test_body_frame_setpoint(yaw_deg, want):
    s = initial_state(0, 0, 1, math.radians(yaw_deg))
    tr = fly((1.0, 0.0, 0.0), 2.0, s=s)
    d = np.array([tr[-1].x, tr[-1].y])
    np.testing.assert_allclose(d / np.linalg.norm(d), want, atol=1e-6)


def test_yaw_rate_tracking_and_lag():
    p = FlightParams()
    tr = fly((0, 0, math.radians(90)), 2.0, p)
    rate = np.array([s.yaw_rate for s in tr])
    assert rate[-1] == pytest.approx(math.radians(90), rel=0.01)
    # First-order lag: 63 % at about tau_yaw.
    k63 = np.argmax(rate >= 0.63 * math.radians(90)) * p.dt
    assert k63 == pytest.approx(p.tau_yaw, abs=0.05)


def test_yaw_reversal_is_slow():
    """A commanded reversal from +3 to -3 rad/s takes longer than 0.25 s."""
    p = FlightParams()
    s = fly((0, 0, 3.0), 1.0, p)[-1]
    tr = fly((0, 0, -3.0), 1.0, p, s=s)
    rate = np.array([x.yaw_rate for x in tr])
    t_rev = np.argmax(rate <= -2.7) * p.dt
    assert t_rev > 0.25
    assert np.abs(rate).max() <= p.yaw_rate_max + 1e-9


def test_watchdog_levels_then_stops():
    p = FlightParams()
    s = fly((1.0, 0.0, 0.5), 2.0, p)[-1]
    tr = fly((1.0, 0.0, 0.5), 2.5, p, s=s, fresh_every=10**9)  # one fresh step, then silence
    ages = np.array([x.age for x in tr])
    tilt = np.array([x.tx for x in tr])
    levelled = ages >= p.watchdog_level
    assert abs(tilt[levelled][-1]) < 1e-3  # levelled
    assert abs(tr[-1].yaw_rate) < 1e-3
    assert not motors_stopped(tr[int(1.9 / p.dt)], p)
    assert motors_stopped(tr[-1], p)


def test_held_setpoint_no_watchdog_below_half_second():
    p = FlightParams()
    tr = fly((1.0, 0.0, 0.0), 3.0, p, fresh_every=40)  # every 0.4 s
    assert tr[-1].vx == pytest.approx(1.0, rel=0.1)


def test_sample_params_in_ranges_and_deterministic():
    rng = np.random.default_rng(5)
    a = sample_params(FlightParams(), rng, {"tau_att": (0.1, 0.2), "drag": (0.3, 0.3)})
    b = sample_params(FlightParams(), np.random.default_rng(5), {"tau_att": (0.1, 0.2), "drag": (0.3, 0.3)})
    assert a == b and 0.1 <= a.tau_att <= 0.2 and a.drag == 0.3
