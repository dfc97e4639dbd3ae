"""``catchme codegen app``: the Crazyflie app's files, its flight phases on the
host, its sources under the firmware's flags against stub headers, and (with
CATCHME_CF_FIRMWARE=/path/to/crazyflie-firmware) the real firmware build."""
from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from catchme.codegen import app, build, uld
from catchme.policy.frames import FRAME_PERIOD

HAVE_ARM = shutil.which(build.ARM_CC) is not None
needs_arm = pytest.mark.skipif(not HAVE_ARM, reason=f"{build.ARM_CC} not installed (apt-get install gcc-arm-none-eabi)")

# a local clone of the ULD's repository: CATCHME_ULD_SOURCE, or the offline mirror of this machine
_MIRROR = Path("/work/.mirror/STMicroelectronics+x-cube-tof1/repo")
ULD_SOURCE = os.environ.get("CATCHME_ULD_SOURCE") or (str(_MIRROR) if _MIRROR.is_dir() else None)
needs_uld = pytest.mark.skipif(ULD_SOURCE is None, reason="no local clone of STMicroelectronics/x-cube-tof1 "
                               "(set CATCHME_ULD_SOURCE)")



# Minimal stand-ins for the firmware APIs the app uses, with the firmware's
# signatures and types (crazyflie-firmware 2a18fc29: src/modules/interface/
# app.h, commander.h, stabilizer_types.h, log.h, param.h, src/hal/interface/
# usec_time.h, src/config/FreeRTOSConfig.h, FreeRTOS-Kernel task.h). The log
# and param macros build tables that take the variables' addresses, as the
# firmware's do, so a wrong name or address fails to compile (here with
# external linkage: the host harness below reaches the parameters through them).
STUBS = {
    "app.h": "#pragma once\nvoid appInit();\nvoid appMain();\n",
    "FreeRTOS.h": """#pragma once
#include <stdint.h>
typedef long BaseType_t;
typedef unsigned long UBaseType_t;
typedef uint32_t TickType_t;
typedef uint32_t StackType_t;
#define pdTRUE ((BaseType_t)1)
#define M2T(X) ((unsigned int)(X))
#define T2M(X) ((unsigned int)(X))
""",
    "task.h": """#pragma once
#include "FreeRTOS.h"
typedef void *TaskHandle_t;
TickType_t xTaskGetTickCount(void);
TaskHandle_t xTaskGetCurrentTaskHandle(void);
uint32_t ulTaskNotifyTake(BaseType_t xClearCountOnExit, TickType_t xTicksToWait);
BaseType_t xTaskGenericNotify(TaskHandle_t xTaskToNotify, UBaseType_t uxIndexToNotify, uint32_t ulValue,
                              int eAction, uint32_t *pulPreviousNotificationValue);
#define xTaskNotifyGive(t) xTaskGenericNotify((t), 0, 0, 2, NULL)
UBaseType_t uxTaskGetStackHighWaterMark(TaskHandle_t xTask);
void vPortEnterCritical(void);
void vPortExitCritical(void);
#define taskENTER_CRITICAL() vPortEnterCritical()
#define taskEXIT_CRITICAL() vPortExitCritical()
typedef void (*TaskFunction_t)(void *);
typedef struct { void *pxDummy1; uint8_t ucDummy[96]; } StaticTask_t;
void vTaskDelay(const TickType_t xTicksToDelay);
TaskHandle_t xTaskCreateStatic(TaskFunction_t pxTaskCode, const char *const pcName, const uint32_t ulStackDepth,
                               void *const pvParameters, UBaseType_t uxPriority, StackType_t *const puxStackBuffer,
                               StaticTask_t *const pxTaskBuffer);
""",
    "stabilizer_types.h": """#pragma once
#include <stdbool.h>
#include <stdint.h>
typedef struct { uint32_t timestamp; float roll; float pitch; float yaw; } attitude_t;
typedef struct { uint32_t timestamp; float x; float y; float z; float w; } quaternion_t;
typedef struct { uint32_t timestamp; float x; float y; float z; } point_t;
typedef point_t velocity_t;
typedef point_t acc_t;
typedef point_t jerk_t;
typedef enum mode_e { modeDisable = 0, modeAbs, modeVelocity } stab_mode_t;
typedef struct { stab_mode_t x, y, z, roll, pitch, yaw, quat; } setpoint_mode_t;
typedef struct setpoint_s {
  uint32_t timestamp; attitude_t attitude; attitude_t attitudeRate; quaternion_t attitudeQuaternion;
  float thrust; point_t position; velocity_t velocity; acc_t acceleration; jerk_t jerk;
  bool velocity_body; setpoint_mode_t mode;
} setpoint_t;
""",
    "commander.h": """#pragma once
#include "stabilizer_types.h"
#define COMMANDER_PRIORITY_DISABLE 0
#define COMMANDER_PRIORITY_LOWEST 1
#define COMMANDER_PRIORITY_HIGHLEVEL 1
#define COMMANDER_PRIORITY_CRTP 2
#define COMMANDER_PRIORITY_EXTRX 3
void commanderSetSetpoint(setpoint_t *setpoint, int priority);
int commanderGetActivePriority(void);
""",
    "log.h": """#pragma once
#include <stdbool.h>
#include <stdint.h>
typedef uint16_t logVarId_t;
logVarId_t logGetVarId(const char *group, const char *name);
static inline bool logVarIdIsValid(logVarId_t varId) { return varId != 0xffffu; }
float logGetFloat(logVarId_t varid);
#define LOG_UINT8 1
#define LOG_UINT16 2
#define LOG_UINT32 3
#define LOG_FLOAT 7
struct log_s { uint8_t type; const char *name; const void *address; };
#define LOG_GROUP_START(NAME) \\
  const struct log_s __logs_##NAME[] __attribute__((section(".log." #NAME), used)) = { {0, #NAME, 0},
#define LOG_ADD(TYPE, NAME, ADDRESS) {TYPE, #NAME, (const void *)(ADDRESS)},
#define LOG_GROUP_STOP(NAME) {0, "stop_" #NAME, 0} };
""",
    "param.h": """#pragma once
#include <stdint.h>
#define PARAM_UINT8 0x08
#define PARAM_FLOAT 0x06
typedef struct paramVarId_s { uint16_t id; uint16_t index; } __attribute__((packed)) paramVarId_t;
paramVarId_t paramGetVarId(const char* group, const char* name);
#define PARAM_VARID_IS_VALID(varId) (varId.id != 0xffffu)
unsigned int paramGetUint(paramVarId_t varid);
struct param_s { uint8_t type; const char *name; void *address; };
#define PARAM_GROUP_START(NAME) \\
  const struct param_s __params_##NAME[] __attribute__((section(".param." #NAME), used)) = { {0, #NAME, 0},
#define PARAM_ADD(TYPE, NAME, ADDRESS) {TYPE, #NAME, (void *)(ADDRESS)},
#define PARAM_GROUP_STOP(NAME) {0, "stop_" #NAME, 0} };
""",
    "usec_time.h": "#pragma once\n#include <stdint.h>\nuint64_t usecTimestamp(void);\n",
    "i2cdev.h": """#pragma once
#include <stdbool.h>
#include <stdint.h>
typedef struct _I2cDrv { int bus; } I2cDrv;
typedef I2cDrv I2C_Dev;
extern I2cDrv deckBus;
#define I2C1_DEV &deckBus
bool i2cdevReadReg16(I2C_Dev *dev, uint8_t devAddress, uint16_t memAddress, uint16_t len, uint8_t *data);
bool i2cdevWriteReg16(I2C_Dev *dev, uint8_t devAddress, uint16_t memAddress, uint16_t len, const uint8_t *data);
bool i2cdevWriteByte(I2C_Dev *dev, uint8_t devAddress, uint8_t memAddress, uint8_t data);
""",
    "static_mem.h": """#pragma once
#include "FreeRTOS.h"
#include "task.h"
#define NO_DMA_CCM_SAFE_ZERO_INIT
#define STATIC_MEM_TASK_ALLOC(NAME, STACK_DEPTH) \\
  static const int osSys_ ## NAME ## StackDepth = (STACK_DEPTH); \\
  static StackType_t osSys_ ## NAME ## StackBuffer[(STACK_DEPTH)]; \\
  NO_DMA_CCM_SAFE_ZERO_INIT static StaticTask_t osSys_ ## NAME ## TaskBuffer;
#define STATIC_MEM_TASK_CREATE(NAME, FUNCTION, TASK_NAME, PARAMETERS, PRIORITY) xTaskCreateStatic((FUNCTION), \\
  (TASK_NAME), osSys_ ## NAME ## StackDepth, (PARAMETERS), (PRIORITY), osSys_ ## NAME ## StackBuffer, \\
  &osSys_ ## NAME ## TaskBuffer)
""",
    "supervisor.h": """#pragma once
#include <stdbool.h>
#include "stabilizer_types.h"
bool supervisorCanFly(void);
bool supervisorIsFlying(void);
bool supervisorIsTumbled(void);
""",
    "crtp_commander_high_level.h": """#pragma once
#include <stdbool.h>
#include "stabilizer_types.h"
bool crtpCommanderHighLevelIsStopped();
""",
}


@pytest.fixture(scope="module", params=app.BACKENDS)
def app_dir(tmp_path_factory, request):
    """The app with each back-end (mpc: the step's MPC back-end and the generated solver)."""
    if not HAVE_ARM:
        pytest.skip(f"{build.ARM_CC} not installed")
    out = tmp_path_factory.mktemp(f"app_{request.param}") / "catchme"
    meta = app.write_app(out, request.param)
    return out, meta


@pytest.mark.slow
@needs_arm
def test_layout(app_dir):
    out, meta = app_dir
    assert re.search(r"^CRAZYFLIE_BASE \?= ", (out / "Makefile").read_text(), re.M)
    assert "include $(CRAZYFLIE_BASE)/tools/make/oot.mk" in (out / "Makefile").read_text()
    assert (out / "Kbuild").read_text() == "obj-y += src/\n"
    cfg = (out / "app-config").read_text()
    assert "CONFIG_APP_ENABLE=y" in cfg
    assert f"CONFIG_APP_STACKSIZE={meta['stack']['words']}\n" in cfg
    kbuild = (out / "src" / "Kbuild").read_text().split("\n")
    for s in meta["sources"]:
        assert f"obj-y += {Path(s).stem}.o" in kbuild
        assert (out / "src" / s).is_file()
    assert f"#define CATCHME_STACK_WORDS {meta['stack']['words']}" in (out / "src" / "catchme_app_config.h").read_text()


@needs_arm
def test_stack_words_cover_the_parts(app_dir):
    st = app_dir[1]["stack"]
    deepest = max(max(st["chains"].values()), st["budget"]["firmware_calls"])
    need = st["budget"]["app_frames"] + deepest + st["budget"]["context"]
    assert st["chains"]["catchme_step"] > 0
    assert st["words"] * 4 >= need * st["margin"] > need


def _stub_dir(tmp_path: Path) -> Path:
    d = tmp_path / "stubs"
    d.mkdir()
    for name, text in STUBS.items():
        (d / name).write_text(text)
    return d


@pytest.mark.slow
@needs_arm
@pytest.mark.parametrize("opt", ["-Os", "-O2"])
def test_sources_compile_with_firmware_flags(app_dir, tmp_path, opt):
    out, meta = app_dir
    stubs = _stub_dir(tmp_path)
    for s in meta["sources"]:
        o = tmp_path / (Path(s).stem + ".o")
        build.run([build.ARM_CC, *build.firmware_flags(opt), f"-I{stubs}", "-fstack-usage",
                   "-c", out / "src" / s, "-o", o], cwd=tmp_path)
        undefined = build.run(["arm-none-eabi-nm", "-u", o], cwd=tmp_path)
        assert not re.search(r"__aeabi_d|__aeabi_[if]2d|__aeabi_d2", undefined), f"{s}: software double"
    su = (tmp_path / "catchme_app.su").read_text()
    frames = {m.group(1): int(m.group(2)) for m in re.finditer(r":(\w+)\t(\d+)\t(\w+)", su)}
    assert "appMain" in frames
    # appMain plus send() (inlined or not): the budget the stack size assumes
    assert frames["appMain"] + frames.get("send", 0) <= app.STACK_BUDGET["app_frames"]


@needs_arm
def test_compile_fails_on_a_wrong_api(app_dir, tmp_path):
    """The stubs are strict enough to catch a misspelt setpoint field."""
    out, _ = app_dir
    stubs = _stub_dir(tmp_path)
    bad = tmp_path / "bad.c"
    bad.write_text((out / "src" / "catchme_app.c").read_text().replace("s.velocity_body", "s.velocityBody"))
    shutil.copytree(out / "src", tmp_path / "src")
    with pytest.raises(RuntimeError, match="velocityBody"):
        build.run([build.ARM_CC, *build.firmware_flags(), f"-I{stubs}", f"-I{tmp_path / 'src'}", "-c", bad,
                   "-o", tmp_path / "bad.o"], cwd=tmp_path)


# ---- the flight phases (catchme_guard.c) on the host -----------------------

BOOLS = ("armed", "use_policy", "inputs_ok", "overridden", "can_fly", "tumbled", "is_flying", "positioning",
         "hl_idle", "stop")


class In(ctypes.Structure):  # catchme_guard_in_t
    _fields_ = [("now_ms", ctypes.c_uint32), ("frame_age_ms", ctypes.c_uint32),
                *[(b, ctypes.c_bool) for b in BOOLS],
                ("height", ctypes.c_float), ("z", ctypes.c_float), ("vx", ctypes.c_float),
                ("vy", ctypes.c_float), ("yaw_rate", ctypes.c_float)]


class Sp(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_uint8), ("flown", ctypes.c_uint8), ("vx", ctypes.c_float), ("vy", ctypes.c_float),
                ("yaw_rate_dps", ctypes.c_float), ("z", ctypes.c_float)]


class Guard(ctypes.Structure):
    _fields_ = [("phase", ctypes.c_uint8), ("flew", ctypes.c_uint8), ("z_target", ctypes.c_float),
                ("last_ms", ctypes.c_uint32), ("phase_ms", ctypes.c_uint32)]


IDLE, TAKEOFF, RUN, HOLD, LAND, DONE, YIELDED, STOPPED = range(8)
NONE, HOVER, STOP = range(3)
S = app.AppSettings()


@pytest.fixture(scope="module")
def guard_lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("guard")
    for f in ("catchme_guard.c", "catchme_guard.h"):
        shutil.copy(app.APP_DIR / f, d / f)
    (d / "catchme_app_config.h").write_text(S.header("thesis", 0))
    lib = ctypes.CDLL(str(build.host_library(d, ["catchme_guard.c"], d / "libguard.so")))
    lib.catchme_guard.restype = Sp
    lib.catchme_guard.argtypes = [ctypes.POINTER(Guard), ctypes.POINTER(In)]
    lib.catchme_guard_blockers.restype = ctypes.c_uint32
    lib.catchme_guard_blockers.argtypes = [ctypes.POINTER(In)]
    lib.catchme_guard_step_reset.restype = ctypes.c_int
    lib.catchme_guard_step_reset.argtypes = [ctypes.POINTER(Guard), ctypes.POINTER(In)]
    return lib


class Flight:
    """Drive the guard every ``dt`` ms; the drone's height follows the setpoint."""

    def __init__(self, lib):
        self.lib, self.g, self.t, self.z, self.last_frame = lib, Guard(), 0, 0.0, None
        lib.catchme_guard_reset(ctypes.byref(self.g), ctypes.c_uint32(0))

    def inputs(self, dt=S.wait_ms, frames=True, **kw):
        self.t += dt
        if frames:
            self.last_frame = self.t
        age = 0xFFFFFFFF if self.last_frame is None else self.t - self.last_frame
        args = dict(armed=True, use_policy=True, inputs_ok=True, overridden=False, can_fly=True, tumbled=False,
                    is_flying=self.z > 0.05, positioning=True, hl_idle=True, stop=False, height=0.7, z=self.z,
                    vx=0.4, vy=-0.2, yaw_rate=0.5)
        args.update(kw)
        return In(self.t, age, **args)

    def tick(self, dt=S.wait_ms, frames=True, **kw):
        inp = self.inputs(dt, frames, **kw)
        self.reset = self.lib.catchme_guard_step_reset(ctypes.byref(self.g), ctypes.byref(inp))
        sp = self.lib.catchme_guard(ctypes.byref(self.g), ctypes.byref(inp))
        if sp.kind == HOVER:
            self.z = sp.z
        return sp

    def fly_to_run(self):
        for _ in range(200):
            if self.tick().kind == HOVER and self.g.phase == RUN:
                return
        raise AssertionError("never reached RUN")


@pytest.mark.parametrize("kw, frames, phase, kind", [
    ({"armed": False}, True, IDLE, NONE),
    ({}, False, IDLE, NONE),  # no frame ever: no take-off
    ({"inputs_ok": False}, True, IDLE, NONE),
    ({"overridden": True}, True, IDLE, NONE),
    ({}, True, TAKEOFF, HOVER),
])
def test_take_off_only_when_ready(guard_lib, kw, frames, phase, kind):
    f = Flight(guard_lib)
    sp = f.tick(frames=frames, **kw)
    assert (f.g.phase, sp.kind) == (phase, kind)


def test_climb_rate_and_height(guard_lib):
    f = Flight(guard_lib)
    f.tick()
    f.tick(dt=1000)  # a late wake-up climbs at most CATCHME_DT_MAX_S
    assert f.z == pytest.approx(2 * S.frame_period_s * S.climb_speed, rel=1e-5)
    f.fly_to_run()
    assert f.z == pytest.approx(0.7)


@pytest.mark.parametrize("kw, want", [
    ({}, (0.4, -0.2, math.degrees(0.5))),
    ({"use_policy": False}, (0.0, 0.0, 0.0)),
    ({"vx": float("nan")}, (0.0, 0.0, 0.0)),
    ({"yaw_rate": float("inf")}, (0.0, 0.0, 0.0)),
])
def test_run_sends_the_step_or_hover(guard_lib, kw, want):
    f = Flight(guard_lib)
    f.fly_to_run()
    sp = f.tick(**kw)
    assert (sp.kind, f.g.phase) == (HOVER, RUN)
    assert (sp.vx, sp.vy, sp.yaw_rate_dps) == pytest.approx(want, rel=1e-5)
    assert sp.z == pytest.approx(0.7)


@pytest.mark.parametrize("height, want", [(5.0, S.max_height), (0.0, S.min_height), (float("nan"), S.min_height)])
def test_height_is_clamped(guard_lib, height, want):
    f = Flight(guard_lib)
    for _ in range(400):
        sp = f.tick(height=height)
    assert f.g.phase == RUN and sp.z == pytest.approx(want)


def test_stale_frames_hover_then_land_then_stop(guard_lib):
    f = Flight(guard_lib)
    f.fly_to_run()
    t_stale = f.t
    kinds = []
    while f.g.phase != DONE and f.t < t_stale + 20000:
        sp = f.tick(frames=False)
        kinds.append(sp.kind)
        if f.g.phase == HOLD:
            assert (sp.vx, sp.vy, sp.yaw_rate_dps, sp.z) == pytest.approx((0, 0, 0, 0.7))
    assert f.g.phase == DONE and kinds[-1] == STOP and NONE not in kinds  # the watchdog was fed throughout
    # HOLD began once the frames were older than CATCHME_STALE_MS, LAND CATCHME_LAND_AFTER_MS later,
    # and the ramp took height / land_speed
    land_time = f.t - t_stale
    want = S.stale_ms + S.land_after_s * 1000 + 0.7 / S.land_speed * 1000
    assert abs(land_time - want) <= 3 * S.wait_ms
    sp = f.tick(frames=False, dt=int(S.stop_hold_s * 1000) + 1)
    assert sp.kind == NONE  # silent after the stop setpoints; re-arming needs arm 0 first
    assert f.tick().kind == NONE and f.g.phase == DONE
    f.tick(armed=False)
    assert f.g.phase == IDLE


def test_frames_back_in_hold_resume(guard_lib):
    f = Flight(guard_lib)
    f.fly_to_run()
    for _ in range(5):
        f.tick(frames=False)
    assert f.g.phase == HOLD
    f.tick()
    assert f.g.phase == RUN


@pytest.mark.parametrize("kw, phase", [({"armed": False}, LAND), ({"inputs_ok": False}, LAND),
                                       ({"overridden": True}, YIELDED)])
def test_abort_from_run(guard_lib, kw, phase):
    f = Flight(guard_lib)
    f.fly_to_run()
    sp = f.tick(**kw)
    assert f.g.phase == phase
    assert sp.kind == (NONE if phase == YIELDED else HOVER)


# ---- every transition of the state diagram (docs/onboard.md, "Phases") ----------

def _reach(lib, phase) -> "Flight":
    """A guard driven to ``phase`` the way a flight gets there."""
    f = Flight(lib)
    if phase == IDLE:
        return f
    if phase == TAKEOFF:
        for _ in range(5):  # some height: 0.1 m
            f.tick()
    elif phase == RUN:
        f.fly_to_run()
    elif phase == HOLD:
        f.fly_to_run()
        while f.g.phase != HOLD:
            f.tick(frames=False)
    elif phase == LAND:
        f.fly_to_run()
        f.tick(armed=False)
    elif phase == DONE:
        f.fly_to_run()
        while f.g.phase != DONE:
            f.tick(armed=False)
    elif phase == YIELDED:
        f.fly_to_run()
        f.tick(overridden=True)
    elif phase == STOPPED:
        f.fly_to_run()
        f.tick(stop=True)
    assert f.g.phase == phase
    return f


BLOCKERS = [  # (input, value, CATCHME_BLK_* bit)
    ("armed", False, 1), ("frames", False, 2), ("inputs_ok", False, 4), ("positioning", False, 8),
    ("can_fly", False, 16), ("tumbled", True, 16), ("overridden", True, 32), ("hl_idle", False, 64),
]


@pytest.mark.parametrize("name, value, bit", BLOCKERS)
def test_idle_stays_silent_while_a_take_off_condition_fails(guard_lib, name, value, bit):
    f = Flight(guard_lib)
    kw = {name: value}
    inp = f.inputs(**kw)
    assert guard_lib.catchme_guard_blockers(ctypes.byref(inp)) == bit
    f.t -= S.wait_ms
    sp = f.tick(**kw)
    assert (f.g.phase, sp.kind) == (IDLE, NONE)
    assert (f.tick().kind, f.g.phase) == (HOVER, TAKEOFF)  # the condition back: take-off
    assert f.reset  # the step is reset at take-off


FLYING = (TAKEOFF, RUN, HOLD, LAND)
# (inputs, phases it applies in, the phase after, the setpoint kind)
FLIGHT_EXITS = [
    ({"stop": True}, (*FLYING, IDLE, DONE, YIELDED), STOPPED, STOP),
    ({"overridden": True}, FLYING, YIELDED, NONE),
    ({"can_fly": False}, FLYING, STOPPED, STOP),  # the supervisor locked, crashed, reset or in free fall
    ({"tumbled": True}, FLYING, STOPPED, STOP),
    ({"armed": False}, (TAKEOFF, RUN, HOLD), LAND, HOVER),
    ({"inputs_ok": False}, (TAKEOFF, RUN, HOLD), LAND, HOVER),
    ({"positioning": False}, (TAKEOFF, RUN, HOLD), LAND, HOVER),
    ({"armed": False}, (LAND,), LAND, HOVER),  # already landing: go on
    ({"positioning": False}, (LAND,), LAND, HOVER),
]


@pytest.mark.parametrize("kw, phases, after, kind",
                         [pytest.param(kw, (ph,), a, k, id=f"{ph}-{'-'.join(kw)}")
                          for kw, phs, a, k in FLIGHT_EXITS for ph in phs])
def test_flight_exits(guard_lib, kw, phases, after, kind):
    f = _reach(guard_lib, phases[0])
    sp = f.tick(**kw)
    assert (f.g.phase, sp.kind) == (after, kind)
    if after == LAND:
        z = sp.z
        assert f.tick(**kw).z < z  # descending
    if kind == STOP:  # the stop setpoint for CATCHME_STOP_HOLD_MS, then silence
        sp = f.tick(dt=int(S.stop_hold_s * 1000), **kw)
        assert (f.g.phase, sp.kind) == (after, NONE)


@pytest.mark.parametrize("kw, phase", [({}, STOPPED), ({"stop": False}, STOPPED), ({"armed": False}, STOPPED),
                                       ({"stop": False, "armed": False}, IDLE)])
def test_stopped_needs_stop_and_arm_cleared(guard_lib, kw, phase):
    f = _reach(guard_lib, STOPPED)
    args = {"stop": True, **kw}
    f.tick(**args)
    assert f.g.phase == phase


def test_yielded_waits_while_the_pc_holds_priority(guard_lib):
    f = _reach(guard_lib, YIELDED)
    for _ in range(30):
        assert f.tick(overridden=True).kind == NONE
    assert f.g.phase == YIELDED


def test_yielded_handed_back_in_the_air_takes_over(guard_lib):
    f = _reach(guard_lib, YIELDED)
    f.z = 0.5  # where the PC left the drone
    sp = f.tick()  # priority relaxed, still armed, flying
    assert (f.g.phase, sp.kind) == (TAKEOFF, HOVER) and f.reset
    assert sp.z == pytest.approx(0.5)  # from where it is, then the climb to catchme.height
    f.fly_to_run()


@pytest.mark.parametrize("kw", [{"is_flying": False}, {"frames": False, "dt": S.stale_ms + 1},
                                {"positioning": False}])
def test_yielded_handed_back_not_ready_waits_for_disarm(guard_lib, kw):
    f = _reach(guard_lib, YIELDED)
    assert f.tick(**kw).kind == NONE and f.g.phase == YIELDED
    kw.pop("dt", None)
    f.tick(armed=False, **kw)
    assert f.g.phase == IDLE


def test_yielded_disarmed_goes_idle(guard_lib):
    f = _reach(guard_lib, YIELDED)
    f.tick(armed=False, overridden=True)
    assert f.g.phase == IDLE


@pytest.mark.parametrize("phase", [DONE, STOPPED])
def test_no_second_take_off_without_disarming(guard_lib, phase):
    f = _reach(guard_lib, phase)
    for _ in range(40):
        assert f.tick().kind != HOVER
    assert f.g.phase == phase


# ---- when the step is reset (catchme_guard_step_reset) ---------------------

def test_step_reset_at_take_off_and_first_flown_command(guard_lib):
    f = Flight(guard_lib)
    f.tick(armed=False)
    assert not f.reset
    f.tick(use_policy=False)
    assert f.reset and f.g.phase == TAKEOFF  # take-off
    resets = []
    for _ in range(60):  # climb and a dry run: the command does not fly
        sp = f.tick(use_policy=False)
        resets.append(f.reset)
        assert not sp.flown
    assert f.g.phase == RUN and not any(resets)
    sp = f.tick()  # the dry run ends: the first command that flies
    assert f.reset and sp.flown
    for _ in range(10):
        assert f.tick().flown and not f.reset  # flying on: no reset
    for _ in range(5):
        f.tick(frames=False)  # HOLD: not flown
    assert f.g.phase == HOLD and not f.reset
    sp = f.tick()
    assert f.g.phase == RUN and not sp.flown  # back from HOLD: one hover setpoint
    sp = f.tick()
    assert sp.flown and f.reset  # then the first flown command, from a reset step


def test_step_reset_is_pure(guard_lib):
    f = _reach(guard_lib, RUN)
    before = bytes(f.g)
    inp = f.inputs(use_policy=False)
    guard_lib.catchme_guard_step_reset(ctypes.byref(f.g), ctypes.byref(inp))
    assert bytes(f.g) == before


def test_landing_times_out_without_a_height_estimate(guard_lib):
    f = Flight(guard_lib)
    f.fly_to_run()
    f.tick(armed=False)
    sps = [f.tick(armed=True, z=float("nan")) for _ in range(S.land_timeout_ms // S.wait_ms + 2)]
    assert f.g.phase == DONE and STOP in [s.kind for s in sps]


# ---- the whole task (appMain) on the host, against a scripted firmware ------

# The firmware calls as a discrete-event world: ulTaskNotifyTake advances the
# clock to the next frame set (delivered through catchmeFramesSubmit) or to
# its timeout; commanderSetSetpoint records what it accepts (priority >= the
# active one, as commander.c:81) and the drone's height follows the setpoint;
# after max_wakes wake-ups the harness jumps out of appMain.
HARNESS = r"""
#include <math.h>
#include <setjmp.h>
#include <stddef.h>
#include <string.h>
#include "FreeRTOS.h"
#include "task.h"
#include "commander.h"
#include "log.h"
#include "param.h"
#include "supervisor.h"
#include "crtp_commander_high_level.h"
#include "usec_time.h"
#include "catchme_frames.h"
#include "catchme_step.h"
#ifdef REAL_HEADERS  /* the firmware's own headers: their tables are static, so the app is in this unit */
#include "catchme_app.c"
#else
void appMain(void);
extern const struct param_s __params_catchme[];
extern const struct log_s __logs_catchme[];
#endif
int harness_run(void);
#define MAXREC 20000
#define MAXWAKE 4000
setpoint_t rec[MAXREC]; uint32_t rec_tick[MAXREC]; int rec_prio[MAXREC]; int nrec;
/* per wake-up, after the previous loop iteration: the logged belief, the phase, the true body velocity */
float wake_belief[MAXWAKE][3], wake_true[MAXWAKE][3]; uint32_t wake_tick[MAXWAKE]; uint8_t wake_phase[MAXWAKE];
int max_wakes, active_priority = 1, no_log, frames_delivered, person, have_flow = 1, can_fly = 1, tumbled = 0, hl_stopped = 1;
uint32_t frames_from = 0, frames_to = 0xffffffffu, arm_from = 0xffffffffu, arm_to = 0xffffffffu;
uint32_t override_at = 0xffffffffu, relax_at = 0xffffffffu, dry_from = 0xffffffffu, dry_to = 0xffffffffu;
uint32_t stop_at = 0xffffffffu, tumble_at = 0xffffffffu, live_at = 0xffffffffu, live_after = 0x0fu;
float yaw_deg, z_est, tau_v = 0.2f;
double vw[2], rate_dps;               /* the drone: world velocity, yaw rate */
static double target_b[2], target_rate; /* the accepted setpoint's body velocity, yaw rate */
static jmp_buf out;
static uint32_t tick;
static int wakes;
static double next_frame;
static float scene[4][8][8];

static void *param_addr(const char *name) {
  for (int i = 1; strncmp(__params_catchme[i].name, "stop_", 5); i++)
    if (!strcmp(__params_catchme[i].name, name)) return __params_catchme[i].address;
  return NULL;
}
const void *log_address(const char *name);
const void *log_address(const char *name) {
  for (int i = 1; strncmp(__logs_catchme[i].name, "stop_", 5); i++)
    if (!strcmp(__logs_catchme[i].name, name)) return __logs_catchme[i].address;
  return NULL;
}
void set_param_u8(const char *name, uint8_t v);
void set_param_u8(const char *name, uint8_t v) { *(uint8_t *)param_addr(name) = v; }

TickType_t xTaskGetTickCount(void) { return tick; }
TaskHandle_t xTaskGetCurrentTaskHandle(void) { return (TaskHandle_t)&out; }
BaseType_t xTaskGenericNotify(TaskHandle_t t, UBaseType_t i, uint32_t v, int a, uint32_t *p) { return pdTRUE; }
UBaseType_t uxTaskGetStackHighWaterMark(TaskHandle_t t) { return 100; }
void vPortEnterCritical(void) {}
void vPortExitCritical(void) {}
uint64_t usecTimestamp(void) { return (uint64_t)tick * 1000u; }
logVarId_t logGetVarId(const char *group, const char *name) {
  if (no_log) return 0xffffu;
  if (!strcmp(group, "gyro")) return !strcmp(name, "z") ? 4 : 0xffffu;
  if (strcmp(group, "stateEstimate")) return 0xffffu;
  return !strcmp(name, "yaw") ? 0 : !strcmp(name, "z") ? 1 : !strcmp(name, "vx") ? 2 : !strcmp(name, "vy") ? 3 : 0xffffu;
}
float logGetFloat(logVarId_t id) {
  switch (id) {
  case 0: return yaw_deg;
  case 1: return z_est;
  case 2: return (float)vw[0];
  case 3: return (float)vw[1];
  default: return (float)rate_dps;
  }
}
paramVarId_t paramGetVarId(const char *group, const char *name) {
  paramVarId_t id = {0xffffu, 0};
  if (have_flow && !strcmp(group, "deck") && !strcmp(name, "bcFlow2")) id.id = 7;
  return id;
}
unsigned int paramGetUint(paramVarId_t id) { return id.id == 7; }
bool supervisorCanFly(void) { return can_fly; }
bool supervisorIsFlying(void) { return z_est > 0.05f; }
bool supervisorIsTumbled(void) { return tumbled; }
bool crtpCommanderHighLevelIsStopped(void) { return hl_stopped; }
int commanderGetActivePriority(void) { return active_priority; }
void commanderSetSetpoint(setpoint_t *sp, int priority) {
  if (priority < active_priority || nrec >= MAXREC) return;
  active_priority = priority;
  rec[nrec] = *sp; rec_tick[nrec] = tick; rec_prio[nrec] = priority; nrec++;
  if (sp->mode.z == modeAbs) z_est = sp->position.z;  /* the drone follows */
  if (sp->mode.x == modeVelocity) {
    target_b[0] = sp->velocity.x; target_b[1] = sp->velocity.y; target_rate = sp->attitudeRate.yaw;
  } else {
    target_b[0] = target_b[1] = target_rate = 0.0;  /* stop setpoint: motors off */
  }
}
static void fly(uint32_t dt_ms) {  /* the drone's velocity follows the setpoint with a first-order lag */
  const double dt = dt_ms * 1e-3, a = 1.0 - exp(-dt / (double)tau_v), y = (double)yaw_deg * M_PI / 180.0;
  const double tw0 = cos(y) * target_b[0] - sin(y) * target_b[1], tw1 = sin(y) * target_b[0] + cos(y) * target_b[1];
  vw[0] += a * (tw0 - vw[0]);
  vw[1] += a * (tw1 - vw[1]);
  rate_dps += a * (target_rate - rate_dps);
  yaw_deg += (float)(rate_dps * dt);
  yaw_deg = (float)(fmod((double)yaw_deg + 540.0, 360.0) - 180.0);
}
uint32_t ulTaskNotifyTake(BaseType_t clear, TickType_t wait) {
  if (wakes < MAXWAKE) {
    const float *b = (const float *)log_address("beliefVx");
    const double y = (double)yaw_deg * M_PI / 180.0;
    wake_belief[wakes][0] = b[0]; wake_belief[wakes][1] = b[1]; wake_belief[wakes][2] = b[2];
    wake_true[wakes][0] = (float)(cos(y) * vw[0] + sin(y) * vw[1]);
    wake_true[wakes][1] = (float)(-sin(y) * vw[0] + cos(y) * vw[1]);
    wake_true[wakes][2] = (float)(rate_dps * M_PI / 180.0);
    wake_tick[wakes] = tick;
    wake_phase[wakes] = *(const uint8_t *)log_address("phase");
  }
  if (++wakes > max_wakes) longjmp(out, 1);
  const uint32_t deadline = tick + wait;
  uint32_t frame = (uint32_t)(next_frame + 0.5);
  while (frame <= deadline && (frame < frames_from || frame >= frames_to)) {  /* no frame then */
    next_frame += FRAME_MS;
    frame = (uint32_t)(next_frame + 0.5);
  }
  const int deliver = frame <= deadline;
  const uint32_t was = tick;
  tick = deliver ? frame : deadline;
  fly(tick - was);
  if (deliver) next_frame += FRAME_MS;
  set_param_u8("arm", tick >= arm_from && tick < arm_to);
  set_param_u8("policy", !(tick >= dry_from && tick < dry_to));
  set_param_u8("stop", tick >= stop_at);
  if (tick >= tumble_at) tumbled = 1, can_fly = 0;
  if (tick >= override_at && tick < relax_at) active_priority = 2;
  if (tick >= relax_at && active_priority == 2) active_priority = 1;  /* commanderRelaxPriority */
  if (deliver) {
    /* a person in front of the front sensor, coming and going: 1.5 +- 0.8 m over 3 s */
    const float d = person ? 1.5f + 0.8f * (float)sin(2.0 * M_PI * tick / 3000.0) : 3.0f;
    for (int r = 1; r < 7; r++)
      for (int c = 3; c < 5; c++) scene[0][r][c] = d;
    if (tick >= live_at) {  /* the sensor task's sets: sensors outside live_after are blind (NaN) */
      for (int s = 0; s < 4; s++)
        if (!(live_after >> s & 1))
          for (int r = 0; r < 8; r++)
            for (int c = 0; c < 8; c++) scene[s][r][c] = NAN;
      catchmeFramesSubmitSet((const float (*)[8][8])scene, tick, (uint8_t)live_after);
      if (!live_after) return 1;  /* not a frame set for the app */
    } else {
      catchmeFramesSubmit((const float (*)[8][8])scene);
    }
    frames_delivered++;
    return 1;
  }
  return 0;
}
#ifdef WRAP_FLOWN  /* the step as before: never told what was flown (the open-loop observer) */
void __real_catchme_set_flown(const catchme_flown_t *f);
void __wrap_catchme_set_flown(const catchme_flown_t *f);
void __wrap_catchme_set_flown(const catchme_flown_t *f) { (void)f; }
#endif
int harness_run(void) {
  for (int s = 0; s < 4; s++)
    for (int r = 0; r < 8; r++)
      for (int c = 0; c < 8; c++) scene[s][r][c] = 3.0f;  /* walls at 3 m all round */
  if (setjmp(out) == 0) appMain();
  return nrec;
}
"""


# The firmware's own include folders (crazyflie-firmware 2a18fc29) for the
# host build against its real headers: only FreeRTOS (the kernel, whose port
# headers are the M4F's) stays a stub.
FIRMWARE_INCLUDES = ("src/modules/interface", "src/hal/interface", "src/utils/interface", "src/drivers/interface",
                     "src/config", "src/modules/interface/controller", "src/modules/interface/estimator",
                     "src/modules/interface/kalman_core", "src/modules/interface/lighthouse",
                     "src/utils/interface/lighthouse", "src/deck/interface", "src/platform/interface")


def _build_task(tmp_path, backend, open_loop=False, real_headers=False):
    """``open_loop``: link catchme_set_flown to a no-op (the step as it was before it was told what flew).
    ``real_headers``: compile against the firmware's own headers (CATCHME_CF_FIRMWARE), FreeRTOS stubbed."""
    out = tmp_path / ("app_open" if open_loop else "app")
    if not HAVE_ARM:
        pytest.skip(f"{build.ARM_CC} not installed (write_app measures the stack with it)")
    meta = app.write_app(out, backend)
    stubs = tmp_path / "stubs" if (tmp_path / "stubs").is_dir() else _stub_dir(tmp_path)
    (out / "src" / "harness.c").write_text(f"#define FRAME_MS {1000.0 * FRAME_PERIOD!r} /* ms */\n" + HARNESS)
    flags = [f for f in build.firmware_flags("-O1", arm=False) if f not in ("-Wmissing-prototypes",)]
    lib = tmp_path / ("libtask_open.so" if open_loop else "libtask.so")
    if open_loop:
        flags += ["-DWRAP_FLOWN", "-Wl,--wrap=catchme_set_flown"]
    sources = [*meta["sources"], "harness.c"]
    includes = [f"-I{stubs}"]
    if real_headers:
        rtos = tmp_path / "rtos"
        rtos.mkdir(exist_ok=True)
        for name in ("FreeRTOS.h", "task.h", "static_mem.h"):
            (rtos / name).write_text(STUBS[name])
        includes = [f"-I{rtos}", *[f"-I{Path(FIRMWARE) / d}" for d in FIRMWARE_INCLUDES]]
        # math3d.h (pulled in by crtp_commander_high_level.h) trips the host gcc's -Wabsolute-value
        # (fabsf of an int, line 96): the firmware's header, not the app's code
        flags += ["-DREAL_HEADERS", "-Wno-absolute-value"]
        sources = [s for s in sources if s != "catchme_app.c"]  # included by harness.c
    build.run(["gcc", *flags, *includes, f"-I{out / 'src'}", "-shared", "-fPIC", "-o", lib,
               *[out / "src" / s for s in sources], "-lm"], cwd=tmp_path)
    return ctypes.CDLL(str(lib))


@pytest.fixture
def task(tmp_path):
    """A fresh host build of the whole app (thesis back-end) against the scripted firmware."""
    return _build_task(tmp_path, "thesis")


@pytest.fixture
def task_mpc(tmp_path):
    """The same with the MPC back-end (the one with motion state: observer, obstacle memory)."""
    return _build_task(tmp_path, "mpc")


HARNESS_INTS = ("max_wakes", "active_priority", "no_log", "person", "have_flow", "can_fly", "tumbled", "hl_stopped")


def _run(lib, wakes, **script):
    for k, v in script.items():
        if isinstance(v, float):
            ctypes.c_float.in_dll(lib, k).value = v
        elif k in HARNESS_INTS:
            ctypes.c_int.in_dll(lib, k).value = v
        else:
            ctypes.c_uint32.in_dll(lib, k).value = v
    ctypes.c_int.in_dll(lib, "max_wakes").value = wakes
    return lib.harness_run()


def _wakes(lib, n):
    """Per wake-up: tick, phase, the step's logged belief (vx, vy, yaw rate) and the true body velocity."""
    bel = np.ctypeslib.as_array((ctypes.c_float * (4000 * 3)).in_dll(lib, "wake_belief")).reshape(4000, 3)[:n]
    true = np.ctypeslib.as_array((ctypes.c_float * (4000 * 3)).in_dll(lib, "wake_true")).reshape(4000, 3)[:n]
    tick = np.ctypeslib.as_array((ctypes.c_uint32 * 4000).in_dll(lib, "wake_tick"))[:n]
    phase = np.ctypeslib.as_array((ctypes.c_uint8 * 4000).in_dll(lib, "wake_phase"))[:n]
    return tick.copy(), phase.copy(), bel.copy(), true.copy()


class SetpointC(ctypes.Structure):  # the stub's setpoint_t
    _fields_ = [("timestamp", ctypes.c_uint32), ("attitude", ctypes.c_uint32 * 4), ("attitudeRate", ctypes.c_float * 4),
                ("quat", ctypes.c_float * 5), ("thrust", ctypes.c_float), ("position", ctypes.c_float * 4),
                ("velocity", ctypes.c_float * 4), ("acc", ctypes.c_float * 4), ("jerk", ctypes.c_float * 4),
                ("velocity_body", ctypes.c_bool), ("mode", ctypes.c_int * 7)]


def _records(lib, n):
    rec = (SetpointC * 20000).in_dll(lib, "rec")
    ticks = (ctypes.c_uint32 * 20000).in_dll(lib, "rec_tick")
    prio = (ctypes.c_int * 20000).in_dll(lib, "rec_prio")
    return [(ticks[i], prio[i], rec[i]) for i in range(n)]


def _log(lib, name, ctype):
    lib.log_address.restype = ctypes.c_void_p
    return ctype.from_address(lib.log_address(name.encode())).value


MODE_X, MODE_Y, MODE_Z, MODE_ROLL, MODE_PITCH, MODE_YAW, MODE_QUAT = range(7)
DISABLE, ABS, VELOCITY = range(3)


@pytest.mark.slow
def test_task_flies_the_hover_setpoint_and_feeds_the_watchdog(task):
    """Armed at 1 s, frames stop at 10 s: silent before arming, hover setpoints
    (the hoverDecoder's fields) at most one wait apart, hover then land then stop."""
    n = _run(task, 400, arm_from=1000, frames_to=10000)
    recs = _records(task, n)
    assert recs and recs[0][0] >= 1000  # nothing before arming
    assert {p for _, p, _ in recs} == {1}
    hover = [r for r in recs if r[2].mode[MODE_Z] == ABS]
    for _, _, sp in hover:
        assert list(sp.mode) == [VELOCITY, VELOCITY, ABS, DISABLE, DISABLE, VELOCITY, DISABLE]
        assert sp.velocity_body and sp.thrust == 0.0
    assert max(sp.position[3] for _, _, sp in hover) == pytest.approx(0.7)  # point_t: timestamp, x, y, z
    stops = [r for r in recs if list(r[2].mode) == [DISABLE] * 7]
    assert stops and stops[0][0] > hover[-1][0]  # stop only after the last hover setpoint
    ticks = [t for t, _, _ in recs]
    gaps = [b - a for a, b in zip(ticks, ticks[1:])]
    assert max(gaps) <= S.wait_ms < 500  # COMMANDER_WDT_TIMEOUT_STABILIZE
    # the landing began once the frames were stale and HOLD had lasted 2 s
    last_frame = max(f for f in (round(k * 1000 * FRAME_PERIOD) for k in range(200)) if f < 10000)  # as the harness
    landing = [t for t, _, sp in hover if t > last_frame and sp.position[3] < 0.7 - 1e-6]
    assert landing[0] - last_frame == pytest.approx(S.stale_ms + S.land_after_s * 1000, abs=2 * S.wait_ms)
    assert stops[-1][0] - stops[0][0] <= S.stop_hold_s * 1000
    assert _log(task, "phase", ctypes.c_uint8) == DONE
    assert _log(task, "steps", ctypes.c_uint32) == ctypes.c_int.in_dll(task, "frames_delivered").value


@pytest.mark.slow
def test_task_never_takes_off_without_frames(task):
    n = _run(task, 100, arm_from=0, frames_from=0xFFFFFFFF)
    assert n == 0 and _log(task, "phase", ctypes.c_uint8) == IDLE
    assert _log(task, "frameAge", ctypes.c_uint16) == 0xFFFF


@pytest.mark.slow
def test_task_never_takes_off_without_the_estimates(task):
    ctypes.c_int.in_dll(task, "no_log").value = 1
    assert _run(task, 100, arm_from=0) == 0 and _log(task, "phase", ctypes.c_uint8) == IDLE


@pytest.mark.slow
def test_task_yields_to_the_pc(task):
    n = _run(task, 200, arm_from=0, override_at=3000)
    recs = _records(task, n)
    assert recs and recs[-1][0] < 3000 + S.wait_ms  # the stub commander refuses priority 1 after 3 s
    assert _log(task, "phase", ctypes.c_uint8) == YIELDED


@pytest.mark.slow
def test_task_lands_when_disarmed(task):
    n = _run(task, 300, arm_from=0, arm_to=6000)
    recs = _records(task, n)
    zs = [sp.position[3] for t, _, sp in recs if t >= 6000 and sp.mode[MODE_Z] == ABS]
    assert zs and all(b <= a + 1e-7 for a, b in zip(zs, zs[1:]))  # straight down
    assert list(recs[-1][2].mode) == [DISABLE] * 7  # ends with the stop setpoint
    assert _log(task, "phase", ctypes.c_uint8) == IDLE  # disarmed: DONE -> IDLE


# ---- the stack measurement --------------------------------------------------

def _ci(nodes, edges):
    return "graph: { title: \"x.c\"\n" + "".join(
        f'node: {{ title: "{n}" label: "{n}\\nx.c:1:1\\n{b} bytes ({k})" }}\n' if b is not None
        else f'node: {{ title: "{n}" label: "{n}\\nmath.h:1:1" shape : ellipse }}\n' for n, b, k in nodes) + "".join(
        f'edge: {{ sourcename: "{a}" targetname: "{b}" label: "x.c:2:2" }}\n' for a, b in edges) + "}\n"


@pytest.mark.parametrize("nodes, edges, want", [
    ([("r", 16, "static")], [], 16),
    ([("r", 16, "static"), ("a", 40, "static"), ("b", 8, "static")], [("r", "a"), ("r", "b")], 56),
    ([("r", 16, "static"), ("atan2f", None, None)], [("r", "atan2f")], 16 + 100),
    ([("r", 16, "static"), ("a", 24, "dynamic,bounded")], [("r", "a")], 40),
    ([("r", 16, "static"), ("assertFail", 8, "static"), ("p", 64, "static")],
     [("r", "assertFail"), ("assertFail", "p"), ("p", "assertFail")], 24),  # stop: own frame only
])
def test_callgraph_stack(tmp_path, nodes, edges, want):
    (tmp_path / "x.ci").write_text(_ci(nodes, edges))
    assert app.callgraph_stack([tmp_path / "x.ci"], ("r",), 100, stop=("assertFail",)) == {"r": want}


@pytest.mark.parametrize("nodes, edges, match", [
    ([("r", 16, "static"), ("a", 8, "static")], [("r", "a"), ("a", "r")], "recursion"),
    ([("r", 16, "dynamic")], [], "dynamic"),
    ([("r", 16, "static"), ("a", 8, "dynamic")], [("r", "a")], "a: dynamic"),
])
def test_callgraph_stack_refuses_unbounded(tmp_path, nodes, edges, match):
    (tmp_path / "x.ci").write_text(_ci(nodes, edges))
    with pytest.raises(ValueError, match=match):
        app.callgraph_stack([tmp_path / "x.ci"], ("r",), 100)


@needs_arm
def test_cli_writes_the_app(tmp_path, capsys):
    from catchme.eval.cli import main
    assert main(["codegen", "app", "--out", str(tmp_path / "a"), "--crazyflie-base", "/opt/cf", "--sensors", "none"]) == 0
    out = capsys.readouterr().out
    words = re.search(r"CONFIG_APP_STACKSIZE=(\d+) words", out).group(1)
    assert f"CONFIG_APP_STACKSIZE={words}\n" in (tmp_path / "a" / "app-config").read_text()
    assert "CRAZYFLIE_BASE ?= /opt/cf\n" in (tmp_path / "a" / "Makefile").read_text()


@pytest.mark.slow
@needs_arm
def test_cli_writes_the_mpc_app(tmp_path, capsys):
    from catchme.eval.cli import main
    assert main(["codegen", "app", "--out", str(tmp_path / "a"), "--backend", "mpc", "--sensors", "none"]) == 0
    out = capsys.readouterr().out
    assert "mpc back-end" in out
    for name in ("catchme_mpc.c", "catchme_mpc_config.h", "cmqp_gen.c", "cmqp_data.c"):
        assert (tmp_path / "a" / "src" / name).is_file()
    assert "#define CATCHME_BACKEND_MPC 1" in (tmp_path / "a" / "src" / "catchme_config.h").read_text()


def test_unknown_backend(tmp_path):
    with pytest.raises(ValueError, match="back-end 'lqr'"):
        app.write_step(tmp_path, "lqr")


# ---- the real firmware build ------------------------------------------------

FIRMWARE = os.environ.get("CATCHME_CF_FIRMWARE")


def firmware_build(firmware: Path, out: Path, extra_cflags: str = "", backend: str = "thesis",
                   sensors: str = "none") -> dict:
    """Generate the app against ``firmware`` and build it (``make -j2`` in the app
    folder: oot.mk takes the app's path from $PWD); return cf2.elf's and the app
    objects' sizes and the symbols of cf2.elf."""
    meta = app.write_app(out, backend, crazyflie_base=str(firmware), sensors=sensors, uld_source=ULD_SOURCE)
    cmd = ["make", "-j2"] + ([f"EXTRA_CFLAGS={extra_cflags}"] if extra_cflags else [])
    p = subprocess.run(cmd, cwd=out, capture_output=True, text=True, env={**os.environ, "PWD": str(out)})
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    elf = out / "build" / "cf2.elf"
    objs = {s: out / "src" / (Path(s).stem + ".o") for s in meta["sources"]}
    return {"elf": build.size(elf), "app": {s: build.size(o) for s, o in objs.items()},
            "symbols": build.run(["arm-none-eabi-nm", elf]), "meta": meta}


@needs_arm
@pytest.mark.skipif(not FIRMWARE, reason="set CATCHME_CF_FIRMWARE to a crazyflie-firmware checkout "
                    "(/work/shared/tools/setup-crazyflie-firmware.sh) to build the app inside it")
@pytest.mark.parametrize("backend, sensors", [("thesis", "none"), ("mpc", "none"),
                                             pytest.param("mpc", "thesis-deck", marks=needs_uld)])
def test_firmware_build(tmp_path, backend, sensors):
    out = tmp_path / "catchme"
    r = firmware_build(Path(FIRMWARE), out, "-fcallgraph-info=su", backend, sensors)
    # without the sensor task catchmeFramesSubmit* are not there: nothing calls them (--gc-sections)
    syms = ["appMain", "catchme_step", "catchme_guard", "__params_catchme", "__logs_catchme"]
    if sensors == "thesis-deck":
        syms += ["catchmeTofStart", "catchmeFramesSubmitSet", "vl53l5cx_init", "vl53l5cx_get_ranging_data",
                 "__logs_catchmeTof"]
    for sym in syms:
        assert re.search(rf" {sym}$", r["symbols"], re.M), f"{sym} not linked into cf2.elf"
    driver = (*app.TOF_SOURCES, *uld.SOURCES)  # the sensor task and ST's driver (its 84 KB sensor firmware blob)
    app_flash = sum(v["flash"] for k, v in r["app"].items() if k not in driver)
    assert 0 < app_flash < 64 * 1024  # issue 15: the app's code (step, solver, task, guard) at most 64 KB flash
    # the firmware calls the task makes, measured: within the budget the stack size assumes,
    # and the task's whole chain (appMain down, the step included) plus its saved context
    # within CONFIG_APP_STACKSIZE
    cis = list(out.rglob("*.ci"))
    roots = ("commanderSetSetpoint", "commanderGetActivePriority", "logGetFloat", "ulTaskGenericNotifyTake",
             "xTaskGenericNotify", "uxTaskGetStackHighWaterMark", "usecTimestamp", "vPortEnterCritical",
             "paramGetUint", "supervisorCanFly", "supervisorIsFlying", "supervisorIsTumbled",
             "crtpCommanderHighLevelIsStopped")
    calls = app.callgraph_stack(cis, roots, app.STACK_BUDGET["libm_leaf"], stop=("assertFail",))
    assert max(calls.values()) <= app.STACK_BUDGET["firmware_calls"], calls
    task = app.callgraph_stack(cis, ("appMain",), app.STACK_BUDGET["libm_leaf"], stop=("assertFail",))
    assert task["appMain"] + app.STACK_BUDGET["context"] <= 4 * r["meta"]["stack"]["words"]


# ---- the step knows what was flown (SIL: the whole MPC app, scripted firmware) ----

# Take-off at 1 s in a dry run (catchme.policy = 0) with a person coming and
# going in front (1.5 +- 0.8 m over 3 s: the MPC wants to move), the dry run until 9 s, then 4 s flying the
# step's command, then the frames stop at 13 s: HOLD, LAND, DONE. The drone's
# velocity follows the accepted setpoint with a 0.2 s lag (the estimator reads
# it exactly).
SIL_SCRIPT = dict(arm_from=1000, dry_from=0, dry_to=9000, frames_to=13000, person=1)
NOT_FLOWN = (TAKEOFF, HOLD, LAND, DONE, IDLE)


def _sil(lib):
    n = _run(lib, 400, **SIL_SCRIPT)
    tick, phase, bel, true = _wakes(lib, 400)
    return n, tick, phase, bel, true


@pytest.mark.slow
def test_sil_the_step_knows_what_was_flown(task_mpc, tmp_path, capsys):
    """No drift in the step's state while its command does not fly (take-off,
    dry run, hold, landing), the estimator's velocity while it does; against
    the step as it was (never told what flew), which drifts."""
    n, tick, phase, bel, true = _sil(task_mpc)
    dry = (tick >= 1000) & (tick < 9000) & np.isin(phase, (TAKEOFF, RUN))
    flying = (phase == RUN) & (tick >= 9000) & (tick < 13000)
    stepping = (tick >= 1000) & (tick < 13000)  # frames arrive: a step at (nearly) every wake-up
    assert dry.sum() > 50 and flying.sum() > 30
    assert {HOLD, LAND, DONE} <= set(phase[tick >= 13000].tolist())
    speed = np.hypot(bel[:, 0], bel[:, 1])
    assert np.abs(true[dry]).max() == 0.0  # the drone did hover
    assert speed[dry].max() < 1e-3 and np.abs(bel[dry, 2]).max() < 1e-3  # no drift
    moved = np.hypot(true[flying, 0], true[flying, 1])
    assert moved.max() > 0.1  # the step's command flew
    err = np.abs(bel[stepping] - true[stepping]).max()
    assert err < 0.05, err  # the belief is the estimate (at most one wake-up old)
    assert _log(task_mpc, "resets", ctypes.c_uint16) >= 2  # at take-off and when the dry run ended
    before = _build_task(tmp_path, "mpc", open_loop=True)
    _, tick0, phase0, bel0, true0 = _sil(before)
    dry0 = (tick0 >= 1000) & (tick0 < 9000) & np.isin(phase0, (TAKEOFF, RUN))
    speed0 = np.hypot(bel0[:, 0], bel0[:, 1])
    assert np.median(speed0[dry0]) > 0.1  # the open-loop observer believes it moves while it hovers
    with capsys.disabled():
        print(f"\nbelief speed while hovering (take-off + dry run, {dry.sum()} wake-ups): "
              f"told what flew: max {speed[dry].max():.2e} m/s; open-loop: median {np.median(speed0[dry0]):.2f}, "
              f"max {speed0[dry0].max():.2f} m/s; flying: |belief - estimate| max {err:.3f}")


# ---- flight safety, the whole task against the scripted firmware -----------

@pytest.mark.slow
@pytest.mark.parametrize("script, blocked", [({"have_flow": 0}, 8), ({"hl_stopped": 0}, 64), ({"can_fly": 0}, 16)])
def test_task_never_takes_off_unless_the_firmware_lets_it(task, script, blocked):
    assert _run(task, 100, arm_from=0, **script) == 0
    assert _log(task, "phase", ctypes.c_uint8) == IDLE
    assert _log(task, "blocked", ctypes.c_uint32) == blocked


@pytest.mark.slow
def test_task_pc_takes_over_and_hands_back(task):
    """Priority 2 from 3 s (the app falls silent), relaxed at 5 s: the app takes over again in the air."""
    n = _run(task, 200, arm_from=0, override_at=3000, relax_at=5000)
    recs = _records(task, n)
    silent = [t for t, _, _ in recs if 3000 + S.wait_ms < t < 5000]
    assert not silent
    back = [t for t, p, sp in recs if t >= 5000 and p == 1 and sp.mode[MODE_Z] == ABS]
    assert back and back[0] - 5000 <= S.wait_ms  # the next wake-up
    assert _log(task, "phase", ctypes.c_uint8) == RUN
    assert _log(task, "resets", ctypes.c_uint16) >= 2  # take-off, and the hand-back's take-over


@pytest.mark.slow
@pytest.mark.parametrize("script", [{"stop_at": 4000}, {"tumble_at": 4000}])
def test_task_stops_at_once(task, script):
    """catchme.stop, or the supervisor tumbled: the stop setpoint at the next wake-up, then silence."""
    n = _run(task, 200, arm_from=0, **script)
    recs = _records(task, n)
    stops = [t for t, _, sp in recs if list(sp.mode) == [DISABLE] * 7]
    assert stops and stops[0] - 4000 <= S.wait_ms
    assert all(list(sp.mode) == [DISABLE] * 7 for t, _, sp in recs if t >= stops[0])
    assert stops[-1] - stops[0] <= S.stop_hold_s * 1000
    assert _log(task, "phase", ctypes.c_uint8) == STOPPED


# ---- the stubs against the firmware's own headers ---------------------------

# The host tests above run the app against stub headers with the firmware's
# functions stubbed at the app's boundary (the scripted firmware). With a
# checkout (CATCHME_CF_FIRMWARE) this checks that every firmware function the
# stubs declare has the same return and parameter types in the firmware's own
# header, and that the constants and setpoint_t's fields are the firmware's.
# FreeRTOS's task API is left out: the firmware's task.h makes several of
# those calls macros over the Generic variants.
FIRMWARE_HEADERS = {  # stub -> the firmware's header(s), relative to the checkout
    "commander.h": ["src/modules/interface/commander.h"],
    "log.h": ["src/modules/interface/log.h"],
    "param.h": ["src/modules/interface/param_logic.h", "src/modules/interface/param.h"],
    "supervisor.h": ["src/modules/interface/supervisor.h"],
    "crtp_commander_high_level.h": ["src/modules/interface/crtp_commander_high_level.h"],
    "usec_time.h": ["src/hal/interface/usec_time.h"],
    "i2cdev.h": ["src/drivers/interface/i2cdev.h"],
}


def _prototypes(text: str) -> dict:
    """name -> (return type, parameter types) of the function declarations in C text."""
    text = re.sub(r"/\*.*?\*/|//[^\n]*", " ", text, flags=re.S)
    out = {}
    for m in re.finditer(r"(?:^|[;}\n])\s*((?:static\s+inline\s+)?[A-Za-z_][\w\s\*]*?)\b([A-Za-z_]\w*)\s*\(([^()]*)\)\s*[;{]", text):
        ret = " ".join(m.group(1).replace("static", "").replace("inline", "").split())
        params = []
        for p in m.group(3).split(","):
            p = " ".join(p.replace("*", " * ").split())
            toks = p.split()
            if len(toks) > 1 and toks[-1] != "*":
                toks = toks[:-1]  # the parameter's name
            params.append(" ".join(toks))
        params = [] if params in ([""], ["void"]) else params
        out[m.group(2)] = (ret.replace(" *", "*"), tuple(q.replace(" *", "*") for q in params))
    return out


@pytest.mark.skipif(not FIRMWARE, reason="set CATCHME_CF_FIRMWARE to a crazyflie-firmware checkout")
@pytest.mark.parametrize("stub", sorted(FIRMWARE_HEADERS))
def test_stubs_match_the_firmware_headers(stub):
    fw = "\n".join((Path(FIRMWARE) / h).read_text() for h in FIRMWARE_HEADERS[stub])
    mine, theirs = _prototypes(STUBS[stub]), _prototypes(fw)
    assert mine, stub
    for name, proto in mine.items():
        assert name in theirs, f"{stub}: {name} is not declared in {FIRMWARE_HEADERS[stub]}"
        assert proto == theirs[name], f"{stub}: {name} {proto} != the firmware's {theirs[name]}"
    for name, value in re.findall(r"#define (COMMANDER_PRIORITY_\w+|LOG_[A-Z0-9]+) (\S+)\n", STUBS[stub]):
        assert re.search(rf"#define {name}\s+{re.escape(value)}\b", fw), f"{name} {value}"


@pytest.mark.skipif(not FIRMWARE, reason="set CATCHME_CF_FIRMWARE to a crazyflie-firmware checkout")
def test_stub_setpoint_has_the_firmware_fields():
    fw = (Path(FIRMWARE) / "src/modules/interface/stabilizer_types.h").read_text()
    body = re.search(r"typedef struct setpoint_s \{(.*?)\} setpoint_t;", fw, re.S).group(1)
    body = re.sub(r"//[^\n]*", "", body)
    theirs = [tuple(f.split()) for f in body.split(";") if f.strip()]
    stub = re.search(r"typedef struct setpoint_s \{(.*?)\} setpoint_t;", STUBS["stabilizer_types.h"], re.S).group(1)
    mine = [tuple(f.split()) for f in stub.replace(" attitude_t attitudeRate", "; attitude_t attitudeRate")
            .replace("float thrust;", "float thrust;").split(";") if f.strip()]
    assert mine == theirs


# ---- the sensor task (--sensors thesis-deck) -------------------------------

@pytest.fixture(scope="module")
def tof_app(tmp_path_factory):
    if not HAVE_ARM:
        pytest.skip(f"{build.ARM_CC} not installed")
    if ULD_SOURCE is None:
        pytest.skip("no local clone of the ULD's repository (CATCHME_ULD_SOURCE)")
    out = tmp_path_factory.mktemp("app_tof") / "catchme"
    return out, app.write_app(out, "mpc", sensors="thesis-deck", uld_source=ULD_SOURCE)


@needs_uld
def test_tof_app_layout(tof_app):
    out, meta = tof_app
    for name in ("catchme_tof.c", "catchme_tofset.c", "catchme_tof_platform.c", "platform.h", "vl53l5cx_api.c",
                 "vl53l5cx_api.h", "vl53l5cx_buffers.h", "LICENSE-VL53L5CX-ULD.md"):
        assert (out / "src" / name).is_file(), name
    assert meta["uld"]["rev"] == uld.ULD_REV and meta["uld"]["licence"] == "BSD-3-Clause"
    kbuild = (out / "src" / "Kbuild").read_text()
    assert "obj-y += vl53l5cx_api.o" in kbuild and "obj-y += catchme_tof.o" in kbuild
    cfg = (out / "src" / "catchme_app_config.h").read_text()
    assert "#define CATCHME_TOF 1" in cfg and "#define CATCHME_TOF_SLOT_SENSOR {0, 2, 1, 3}" in cfg
    assert f"#define CATCHME_TOF_STACK_WORDS {meta['tof_stack']['words']}" in cfg
    ignore = (out / ".gitignore").read_text()
    assert "src/vl53l5cx_api.c" in ignore  # ST's driver is not to be committed with the app


@pytest.mark.slow
@needs_uld
@pytest.mark.parametrize("opt", ["-Os", "-O2"])
def test_tof_app_compiles_with_firmware_flags(tof_app, tmp_path, opt):
    """Every source, the ULD's included, warning-free under the firmware's flags (stub headers)."""
    out, meta = tof_app
    stubs = _stub_dir(tmp_path)
    for s in meta["sources"]:
        o = tmp_path / (Path(s).stem + ".o")
        build.run([build.ARM_CC, *build.firmware_flags(opt), f"-I{stubs}", "-c", out / "src" / s, "-o", o],
                  cwd=tmp_path)
        undefined = build.run(["arm-none-eabi-nm", "-u", o], cwd=tmp_path)
        assert not re.search(r"__aeabi_d|__aeabi_[if]2d|__aeabi_d2", undefined), f"{s}: software double"
        assert not re.search(r"\b(malloc|free|printf|calloc)\b", undefined), f"{s}: heap or printf"


def test_uld_refuses_an_unknown_source(tmp_path):
    with pytest.raises(uld.UldError, match="cannot fetch"):
        uld.fetch_uld(tmp_path / "u", str(tmp_path / "nowhere"))


@needs_uld
def test_uld_checks_the_pinned_files(tmp_path, monkeypatch):
    monkeypatch.setitem(uld.ULD_FILES, "LICENSE.md", "0" * 64)
    with pytest.raises(uld.UldError, match="licence LICENSE.md differs"):
        uld.fetch_uld(tmp_path / "u", ULD_SOURCE)


# The frame assembler (catchme_tofset.c) on the host.

class TofSet(ctypes.Structure):
    _fields_ = [("m", ctypes.c_float * 256), ("valid", ctypes.c_uint64 * 4), ("sensor_ms", ctypes.c_uint32 * 4),
                ("stamp_ms", ctypes.c_uint32), ("live", ctypes.c_uint8)]


class TofAsm(ctypes.Structure):
    _fields_ = [("m", ctypes.c_float * 256), ("valid", ctypes.c_uint64 * 4), ("ms", ctypes.c_uint32 * 4),
                ("errors", ctypes.c_uint32 * 4), ("has", ctypes.c_uint8), ("pending", ctypes.c_uint8),
                ("started", ctypes.c_uint8), ("ever", ctypes.c_uint8), ("cycle_ms", ctypes.c_uint32)]


@pytest.fixture(scope="module")
def tofset_lib(tmp_path_factory):
    d = tmp_path_factory.mktemp("tofset")
    for f in ("catchme_tofset.c", "catchme_tofset.h"):
        shutil.copy(app.TOF_DIR / f, d / f)
    (d / "catchme_app_config.h").write_text(S.header("thesis", 0, True, 0))
    lib = ctypes.CDLL(str(build.host_library(d, ["catchme_tofset.c"], d / "libtofset.so")))
    lib.catchme_tofasm_poll.restype = ctypes.c_int
    lib.catchme_tofasm_live.restype = ctypes.c_uint8
    return lib


class Tof:
    def __init__(self, lib, started=0xF):
        self.lib, self.a, self.out = lib, TofAsm(), TofSet()
        lib.catchme_tofasm_reset(ctypes.byref(self.a), ctypes.c_uint8(started))

    def frame(self, s, ms, mm=1500, status=5, nb=1):
        arr = lambda t, v: (t * 64)(*(np.broadcast_to(v, 64).tolist()))  # noqa: E731
        self.lib.catchme_tofasm_frame(ctypes.byref(self.a), s, ctypes.c_uint32(ms), arr(ctypes.c_int16, mm),
                                      arr(ctypes.c_uint8, status), arr(ctypes.c_uint8, nb))

    def poll(self, ms):
        return self.lib.catchme_tofasm_poll(ctypes.byref(self.a), ctypes.c_uint32(ms), ctypes.byref(self.out))

    @property
    def m(self):
        return np.ctypeslib.as_array(self.out.m).reshape(4, 8, 8).copy()


def test_tofset_a_set_when_all_four_delivered(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(3):
        t.frame(s, 100 + s)
        assert not t.poll(100 + s)
    t.frame(3, 110, mm=np.arange(64) * 10)
    assert t.poll(110)
    assert t.out.live == 0xF and t.out.stamp_ms == 110 and list(t.out.sensor_ms) == [100, 101, 102, 110]
    m = t.m
    assert np.allclose(m[:3], 1.5) and m[3, 0, 1] == pytest.approx(0.01) and m[3, 7, 7] == pytest.approx(0.63)
    assert not t.poll(111)  # nothing new


@pytest.mark.parametrize("status, nb, valid", [(5, 1, True), (9, 1, True), (5, 0, False), (4, 1, False),
                                              (255, 1, False), (6, 1, False)])
def test_tofset_zone_status(tofset_lib, status, nb, valid):
    t = Tof(tofset_lib)
    z = np.full(64, 5)
    z[10] = status
    n = np.ones(64, int)
    n[10] = nb
    for s in range(4):
        t.frame(s, 10, status=z, nb=n)
    assert t.poll(10)
    assert math.isnan(t.m[0, 1, 2]) != valid and bool(t.out.valid[0] >> 10 & 1) == valid
    assert t.m[0, 1, 3] == pytest.approx(1.5)


def test_tofset_a_dead_sensor_is_blind_never_stale(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(4):
        t.frame(s, 0)
    assert t.poll(0)
    ms = 0
    for k in range(1, 6):  # the back sensor (2) stops; the others go on at 15 Hz
        ms = round(k * 1000 / 15)
        for s in (0, 1, 3):
            t.frame(s, ms)
        t.poll(ms)
    assert t.out.live == 0b1011  # no longer live once its frame is older than two periods
    assert np.isnan(t.m[2]).all() and not np.isnan(t.m[0]).any()
    assert t.out.valid[2] == 0


def test_tofset_silent_sensors_delay_the_set_by_at_most_their_staleness(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(4):
        t.frame(s, 0)
    assert t.poll(0)
    t.frame(0, 67)
    t.frame(1, 67)
    due = min(67 + S.tof_cycle_ms, S.tof_stale_ms + 1)  # the cycle's time-out, or 2 and 3 going stale
    assert not t.poll(due - 1)  # 2 and 3 still live: wait for them
    assert t.poll(due)
    assert t.out.live == 0b0011 and np.isnan(t.m[2:]).all() and t.out.stamp_ms == 67


def test_tofset_cycle_times_out_on_a_late_sensor(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(4):
        t.frame(s, 0)
    assert t.poll(0)
    for s in (0, 1, 2):
        t.frame(s, 60)
    t.frame(3, 90)  # one sensor out of step: delivered, then set taken
    assert t.poll(90)
    t.frame(0, 120)
    assert not t.poll(120 + S.tof_cycle_ms - 1)
    assert t.poll(120 + S.tof_cycle_ms)  # 3 still live (its frame 130 ms old): the cycle's time-out
    assert t.out.live == 0b1001 and np.isnan(t.m[1:3]).all() and not np.isnan(t.m[3]).any()


def test_tofset_a_failed_read_blinds_the_sensor(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(4):
        t.frame(s, 0)
    tofset_lib.catchme_tofasm_error(ctypes.byref(t.a), 1)
    assert t.poll(0)
    assert t.out.live == 0b1101 and np.isnan(t.m[1]).all()


def test_tofset_a_sensor_that_never_started_is_not_waited_for(tofset_lib):
    t = Tof(tofset_lib, started=0b0111)
    for s in range(3):
        t.frame(s, 0)
    assert t.poll(0) and t.out.live == 0b0111 and np.isnan(t.m[3]).all()


def test_tofset_a_started_sensor_never_heard_from_delays_to_the_cycle(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(3):
        t.frame(s, 0)
    assert not t.poll(S.tof_cycle_ms - 1)
    assert t.poll(S.tof_cycle_ms) and t.out.live == 0b0111


def test_tofset_nearest_zone_for_the_hand_test(tofset_lib):
    t = Tof(tofset_lib)
    mm = np.full(64, 2000)
    mm[8 * 0 + 0] = 500  # top-left, seen from the drone looking out
    st = np.full(64, 5)
    st[1] = 4  # nearer but invalid: not taken
    mm[1] = 300
    for s in range(4):
        t.frame(s, 0, mm=mm if s == 0 else 2000, status=st if s == 0 else 5)
    assert t.poll(0)
    tofset_lib.catchme_tofset_nearest.restype = ctypes.c_uint8
    d = ctypes.c_float()
    assert tofset_lib.catchme_tofset_nearest(ctypes.byref(t.out), 0, ctypes.byref(d)) == 0
    assert d.value == pytest.approx(0.5)
    t2 = Tof(tofset_lib)
    for s in range(4):
        t2.frame(s, 0, status=4 if s == 2 else 5)  # sensor 2 sees nothing valid
    assert t2.poll(0)
    assert tofset_lib.catchme_tofset_nearest(ctypes.byref(t2.out), 2, ctypes.byref(d)) == 255
    assert math.isnan(d.value)


def test_tofset_all_invalid_frames_are_no_set(tofset_lib):
    t = Tof(tofset_lib)
    for s in range(4):
        t.frame(s, 0, nb=0)  # four live sensors, not one target
    assert not t.poll(0)
    for s in range(4):
        t.frame(s, 67, nb=1 if s == 2 else 0)  # one sensor sees something: a set
    assert t.poll(67) and t.out.live == 0xF


def test_tofset_no_live_sensor_no_set(tofset_lib):
    t = Tof(tofset_lib)
    assert not t.poll(0)
    for s in range(4):
        t.frame(s, 0)
    assert t.poll(0)
    assert not t.poll(5000)  # all lost: no set at all (the app holds, then lands)
    assert tofset_lib.catchme_tofasm_live(ctypes.byref(t.a), ctypes.c_uint32(5000)) == 0


@needs_arm
@needs_uld
def test_cli_writes_the_app_with_the_sensor_task(tmp_path, capsys):
    from catchme.eval.cli import main
    assert main(["codegen", "app", "--out", str(tmp_path / "a"), "--uld-source", ULD_SOURCE]) == 0
    out = capsys.readouterr().out
    assert f"VL53L5CX ULD {uld.ULD_VERSION} at {uld.ULD_REV[:12]}, BSD-3-Clause" in out
    assert (tmp_path / "a" / "src" / "vl53l5cx_api.c").is_file()


def test_cli_unreachable_uld_is_one_line(tmp_path, capsys):
    from catchme.eval.cli import main
    assert main(["codegen", "app", "--out", str(tmp_path / "a"), "--uld-source", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("catchme codegen: cannot fetch the VL53L5CX ULD") and err.count("\n") == 1


@pytest.mark.slow
def test_task_all_sensors_lost_hold_then_land(task):
    """From 6 s the sensor task's sets have no live sensor: the app holds in place, then lands and stops,
    a setpoint at every wake-up (the watchdog fed)."""
    n = _run(task, 400, arm_from=0, live_at=6000, live_after=0)
    recs = _records(task, n)
    after = [(t, sp) for t, _, sp in recs if t >= 6000]
    hold = [sp for t, sp in after if 6000 + S.stale_ms + S.wait_ms < t < 6000 + S.stale_ms + S.land_after_s * 1000
            and sp.mode[MODE_Z] == ABS]  # HOLD: from the frames' staleness for CATCHME_LAND_AFTER_MS
    assert hold and all((sp.velocity[1], sp.velocity[2], sp.attitudeRate[3]) == (0, 0, 0) for sp in hold)
    assert list(recs[-1][2].mode) == [DISABLE] * 7
    ticks = [t for t, _, _ in recs]
    assert max(b - a for a, b in zip(ticks, ticks[1:])) <= S.wait_ms
    assert _log(task, "phase", ctypes.c_uint8) == DONE


@pytest.mark.slow
def test_task_dead_sensors_are_blind_for_the_step(task):
    """Front and back dead from 3 s: the sets go on with their zones NaN, the app keeps flying (RUN)."""
    n = _run(task, 200, arm_from=0, live_at=3000, live_after=0b1010)
    assert n > 0 and _log(task, "phase", ctypes.c_uint8) == RUN
    assert _log(task, "live", ctypes.c_uint8) == 0b1010


# ---- the whole task against the firmware's own headers ---------------------

@pytest.fixture
def task_real(tmp_path):
    """The app compiled on the host against crazyflie-firmware's own headers
    (commander.h, stabilizer_types.h, log.h, param.h, supervisor.h,
    crtp_commander_high_level.h, usec_time.h), its functions stubbed at the
    app's boundary by the scripted firmware; FreeRTOS stubbed."""
    if not FIRMWARE:
        pytest.skip("set CATCHME_CF_FIRMWARE to a crazyflie-firmware checkout")
    return _build_task(tmp_path, "thesis", real_headers=True)


@pytest.mark.slow
def test_task_against_the_firmware_headers(task_real):
    n = _run(task_real, 400, arm_from=1000, frames_to=10000, override_at=4000, relax_at=5000)
    recs = _records(task_real, n)
    assert recs and recs[0][0] >= 1000 and {p for _, p, _ in recs} == {1}
    ticks = [t for t, _, _ in recs if not 4000 <= t < 5000 + S.wait_ms]
    assert not [t for t, _, _ in recs if 4000 + S.wait_ms < t < 5000]  # silent while the PC holds priority
    gaps = [b - a for a, b in zip(ticks, ticks[1:]) if not (a < 5000 <= b)]
    assert max(gaps) <= S.wait_ms
    assert list(recs[-1][2].mode) == [DISABLE] * 7 and _log(task_real, "phase", ctypes.c_uint8) == DONE
    assert _log(task_real, "resets", ctypes.c_uint16) >= 2
