"""The rule for a may-be-wrong answer of the MPC step's solver, tested on the
host with the solver stubbed (``cmqp_solve_params`` returns a chosen status
and x): the C step (catchme_mpc.c) flies the heuristic decision's velocity
with zero yaw rate when the status has CMQP_RESET or CMQP_NOT_OPTIMAL or x
is not finite (status bit 64), and otherwise the solver's command, bounded
to the MPC's speed and yaw-rate limits; CMQP_INPUT_FIXED, CMQP_BOUNDS_CROSSED,
CMQP_NOT_CONVERGED and CMQP_COLD_START fly (and are reported in status bits
16-21, logged by the app as catchme.status)."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from catchme.codegen import build, step

STUB = r"""
#include <math.h>
#include "cmqp.h"
int stub_status;
float stub_x[3];
void cmqp_reset(void) {}
int cmqp_solve_params(const float *p, float *x) {
  (void)p;
  for (int i = 0; i < CMQP_N; i++) x[i] = 0.0f;
  x[0] = stub_x[0]; x[1] = stub_x[1]; x[2] = stub_x[2];
  return stub_status;
}
"""
RESET, NOT_OPTIMAL = 8, 16
FLAGS = {"ok": 0, "input fixed": 1, "bounds crossed": 2, "not converged": 4, "reset": 8, "not optimal": 16,
         "cold start": 32, "not converged + cold": 36}


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    from catchme.mpc import MpcSettings
    d = tmp_path_factory.mktemp("maybe")
    mpc = MpcSettings()
    step.write_sources(d, step.mpc_heuristic_settings(mpc), "full", mpc)
    (d / "stub.c").write_text(STUB)
    srcs = [s for s in step.sources("mpc") if not s.startswith("cmqp")] + ["stub.c"]
    flags = [f for f in build.firmware_flags("-O1", arm=False) if f != "-Wmissing-prototypes"]
    so = d / "libmaybe.so"
    build.run(["gcc", *flags, "-shared", "-fPIC", "-o", so, *srcs, "-lm"], cwd=d)
    lib = ctypes.CDLL(str(so))
    lib.catchme_step.restype = step._Cmd
    lib.catchme_step.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.c_float, ctypes.c_float]
    return lib, mpc


def _fly(lib, status, x):
    dll, _ = lib
    dll.catchme_reset()
    ctypes.c_int.in_dll(dll, "stub_status").value = status
    arr = (ctypes.c_float * 3).in_dll(dll, "stub_x")
    arr[0], arr[1], arr[2] = x
    frames = np.full((4, 8, 8), 3.5, np.float32)  # open space: no decision to avoid, no safety action
    c = None
    for k in range(3):
        c = dll.catchme_step(frames.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), 0.0, 0.1 + k / 15)
    return c


@pytest.mark.parametrize("name", list(FLAGS))
def test_may_be_wrong_rule(lib, name):
    status = FLAGS[name]
    c = _fly(lib, status, (0.3, -0.2, 0.4))
    assert (c.status >> step.SOLVER_SHIFT) & 0x3F == status
    fallback = bool(status & (RESET | NOT_OPTIMAL))
    assert bool(c.status & 64) == fallback
    assert not c.status & 128  # the safety layer did not act: what flew is the rule's
    if fallback:  # the heuristic decision's velocity (hover in open space), zero yaw rate
        assert (c.vx, c.vy, c.yaw_rate) == (0.0, 0.0, 0.0)
    else:
        assert (c.vx, c.vy, c.yaw_rate) == pytest.approx((0.3, -0.2, 0.4), abs=1e-6)


@pytest.mark.parametrize("x", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf)])
def test_non_finite_answer_falls_back(lib, x):
    c = _fly(lib, 0, x)
    assert c.status & 64 and (c.vx, c.vy, c.yaw_rate) == (0.0, 0.0, 0.0)


def test_an_answer_beyond_the_limits_is_bounded(lib):
    _, mpc = lib
    c = _fly(lib, 4, (5.0, 5.0, 50.0))
    assert not c.status & 64
    # scaled to max_speed with its direction kept (then the safety layer may slow it further: bit 128)
    assert math.hypot(c.vx, c.vy) <= mpc.model.max_speed * (1 + 1e-6)
    if not c.status & 128:
        assert math.hypot(c.vx, c.vy) == pytest.approx(mpc.model.max_speed, rel=1e-5) and c.vx == pytest.approx(c.vy)
    assert abs(c.yaw_rate) <= mpc.model.max_yaw_rate * (1 + 1e-6)
    if not c.status & 128:
        assert c.yaw_rate == pytest.approx(mpc.model.max_yaw_rate, rel=1e-5)
