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

import pytest

from codegen import app, build

HAVE_ARM = shutil.which(build.ARM_CC) is not None
needs_arm = pytest.mark.skipif(not HAVE_ARM, reason=f"{build.ARM_CC} not installed (apt-get install gcc-arm-none-eabi)")

# Minimal stand-ins for the firmware APIs the app uses, with the firmware's
# signatures and types (crazyflie-firmware 2a18fc29: src/modules/interface/
# app.h, commander.h, stabilizer_types.h, log.h, param.h, src/hal/interface/
# usec_time.h, src/config/FreeRTOSConfig.h, FreeRTOS-Kernel task.h). The log
# and param macros build tables that take the variables' addresses, as the
# firmware's do, so a wrong name or address fails to compile.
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
  static const struct log_s __logs_##NAME[] __attribute__((section(".log." #NAME), used)) = { {0, #NAME, 0},
#define LOG_ADD(TYPE, NAME, ADDRESS) {TYPE, #NAME, (const void *)(ADDRESS)},
#define LOG_GROUP_STOP(NAME) {0, "stop_" #NAME, 0} };
""",
    "param.h": """#pragma once
#include <stdint.h>
#define PARAM_UINT8 0x08
#define PARAM_FLOAT 0x06
struct param_s { uint8_t type; const char *name; void *address; };
#define PARAM_GROUP_START(NAME) \\
  static const struct param_s __params_##NAME[] __attribute__((section(".param." #NAME), used)) = { {0, #NAME, 0},
#define PARAM_ADD(TYPE, NAME, ADDRESS) {TYPE, #NAME, (void *)(ADDRESS)},
#define PARAM_GROUP_STOP(NAME) {0, "stop_" #NAME, 0} };
""",
    "usec_time.h": "#pragma once\n#include <stdint.h>\nuint64_t usecTimestamp(void);\n",
}


@pytest.fixture(scope="module")
def app_dir(tmp_path_factory):
    if not HAVE_ARM:
        pytest.skip(f"{build.ARM_CC} not installed")
    out = tmp_path_factory.mktemp("app") / "catchme"
    meta = app.write_app(out, "thesis")
    return out, meta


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

class In(ctypes.Structure):
    _fields_ = [("now_ms", ctypes.c_uint32), ("frame_age_ms", ctypes.c_uint32), ("armed", ctypes.c_bool),
                ("use_policy", ctypes.c_bool), ("inputs_ok", ctypes.c_bool), ("overridden", ctypes.c_bool),
                ("height", ctypes.c_float), ("z", ctypes.c_float), ("vx", ctypes.c_float),
                ("vy", ctypes.c_float), ("yaw_rate", ctypes.c_float)]


class Sp(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_uint8), ("vx", ctypes.c_float), ("vy", ctypes.c_float),
                ("yaw_rate_dps", ctypes.c_float), ("z", ctypes.c_float)]


class Guard(ctypes.Structure):
    _fields_ = [("phase", ctypes.c_uint8), ("z_target", ctypes.c_float), ("last_ms", ctypes.c_uint32),
                ("phase_ms", ctypes.c_uint32)]


IDLE, TAKEOFF, RUN, HOLD, LAND, DONE, YIELDED = range(7)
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
    return lib


class Flight:
    """Drive the guard every ``dt`` ms; the drone's height follows the setpoint."""

    def __init__(self, lib):
        self.lib, self.g, self.t, self.z, self.last_frame = lib, Guard(), 0, 0.0, None
        lib.catchme_guard_reset(ctypes.byref(self.g), ctypes.c_uint32(0))

    def tick(self, dt=S.wait_ms, frames=True, **kw):
        self.t += dt
        if frames:
            self.last_frame = self.t
        age = 0xFFFFFFFF if self.last_frame is None else self.t - self.last_frame
        args = dict(armed=True, use_policy=True, inputs_ok=True, overridden=False, height=0.7, z=self.z,
                    vx=0.4, vy=-0.2, yaw_rate=0.5)
        args.update(kw)
        sp = self.lib.catchme_guard(ctypes.byref(self.g), ctypes.byref(In(self.t, age, **args)))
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


def test_landing_times_out_without_a_height_estimate(guard_lib):
    f = Flight(guard_lib)
    f.fly_to_run()
    f.tick(armed=False)
    sps = [f.tick(armed=True, z=float("nan")) for _ in range(S.land_timeout_ms // S.wait_ms + 2)]
    assert f.g.phase == DONE and STOP in [s.kind for s in sps]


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
    from eval.cli import main
    assert main(["codegen", "app", "--out", str(tmp_path / "a"), "--crazyflie-base", "/opt/cf"]) == 0
    out = capsys.readouterr().out
    words = re.search(r"CONFIG_APP_STACKSIZE=(\d+) words", out).group(1)
    assert f"CONFIG_APP_STACKSIZE={words}\n" in (tmp_path / "a" / "app-config").read_text()
    assert "CRAZYFLIE_BASE ?= /opt/cf\n" in (tmp_path / "a" / "Makefile").read_text()


@needs_arm
def test_cli_mpc_backend_needs_the_step_back_end(tmp_path, capsys):
    from eval.cli import main
    try:
        from codegen import step
    except ImportError:  # the step's generator not committed yet
        step = None
    if "mpc" in getattr(step, "BACKENDS", ("thesis",)):
        pytest.skip("the step has its MPC back-end: covered by the layout tests once they run it")
    assert main(["codegen", "app", "--out", str(tmp_path / "a"), "--backend", "mpc"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("catchme codegen: back-end 'mpc'") and "\n" not in err


def test_unknown_backend(tmp_path):
    with pytest.raises(ValueError, match="back-end 'lqr'"):
        app.write_step(tmp_path, "lqr")


# ---- the real firmware build ------------------------------------------------

FIRMWARE = os.environ.get("CATCHME_CF_FIRMWARE")


def firmware_build(firmware: Path, out: Path, extra_cflags: str = "") -> dict:
    """Generate the app against ``firmware`` and build it (``make -j2`` in the app
    folder: oot.mk takes the app's path from $PWD); return cf2.elf's and the app
    objects' sizes and the symbols of cf2.elf."""
    meta = app.write_app(out, "thesis", crazyflie_base=str(firmware))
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
def test_firmware_build(tmp_path):
    out = tmp_path / "catchme"
    r = firmware_build(Path(FIRMWARE), out, "-fcallgraph-info=su")
    # catchmeFramesSubmit is not there: nothing calls it until the sensor task does (--gc-sections)
    for sym in ("appMain", "catchme_step", "catchme_guard", "__params_catchme", "__logs_catchme"):
        assert re.search(rf" {sym}$", r["symbols"], re.M), f"{sym} not linked into cf2.elf"
    app_flash = sum(s["flash"] for s in r["app"].values())
    assert 0 < app_flash < 64 * 1024  # issue 15: whole app code at most 64 KB flash
    # the firmware calls the task makes, measured: within the budget the stack size assumes,
    # and the task's whole chain (appMain down, the step included) plus its saved context
    # within CONFIG_APP_STACKSIZE
    cis = list(out.rglob("*.ci"))
    roots = ("commanderSetSetpoint", "commanderGetActivePriority", "logGetFloat", "ulTaskGenericNotifyTake",
             "xTaskGenericNotify", "uxTaskGetStackHighWaterMark", "usecTimestamp", "vPortEnterCritical")
    calls = app.callgraph_stack(cis, roots, app.STACK_BUDGET["libm_leaf"], stop=("assertFail",))
    assert max(calls.values()) <= app.STACK_BUDGET["firmware_calls"], calls
    task = app.callgraph_stack(cis, ("appMain",), app.STACK_BUDGET["libm_leaf"], stop=("assertFail",))
    assert task["appMain"] + app.STACK_BUDGET["context"] <= 4 * r["meta"]["stack"]["words"]
