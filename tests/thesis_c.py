"""The thesis author's C app (``c-app/`` of shared/reference/thesis-code), compiled
for the host and called through ctypes: the reference of the differential test
(tests/test_policy_thesis_c.py, docs/perception.md "Differential test against the
C app").

Nothing of the C app is copied into the project. At test time this module writes
a handful of stub headers (the Crazyflie firmware's ``log.h``, ``debug.h``,
FreeRTOS's ``FreeRTOS.h``/``task.h``/``timers.h``: only the names the app's
stage files use) and a shim translation unit into a temporary folder; the shim
``#include``s the app's own ``helper.c``, ``queue_drone.c``, ``objects.c``,
``mapping.c``, ``focus.c``, ``avoidance.c`` and ``test_tof.c`` from the shared
folder (one translation unit, so the app's ``static`` stage functions are
callable and its header-defined globals are defined once), and gcc builds a
shared library. For ``test_tof.c`` (the driver loop, whose ``set_default_*``
functions give every stage its initial state) the stubs also declare the ST
driver's types and calls (``VL53L5CX_Configuration``,
``VL53L5CX_ResultsData``, ``vl53l5cx_*``) and the I2C expander's; the shim
defines them as no-ops, since ``appMain`` never runs. ``commander_interface.c``
(the setpoint) is replaced by a no-op ``commander``.

The shim adds entry points only; it re-implements nothing. The one
interception: ``avoidance.c``'s single call of ``min_max`` (helper.c) goes
through ``shim_min_max``, which records the smoothed PoC array the app computed
and, when asked, replaces it with an injected one (a recorded
``PoCStorage.csv`` row), so the decision stage can be fed smoothed arrays.

Sensors: the app indexes them ``Right, Back, Left, Front`` = 0..3
(``App_parameter.h`` ``Directions``, ``None`` = 4); catchme's order is front,
left, back, right (policy/frames.py). The wrappers below take and return
catchme's order; ``CATCHME_TO_C`` converts. Zones: the app's 64 floats are in
driver order, which is catchme's canonical (row, column) order
(docs/recordings.md), so a catchme ``(8, 8)`` frame's ``ravel()`` is what the
app reads; invalid zones are -1 there, NaN here.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

#: catchme sensor index (front, left, back, right) -> the app's (Right=0, Back=1, Left=2, Front=3).
CATCHME_TO_C = (3, 2, 1, 0)
C_NONE = 4  # Directions.None: no moving-object sensor
C_TO_CATCHME = {c: k for k, c in enumerate(CATCHME_TO_C)}

#: The app's object gates as the shim reports them (objects.c objects_main).
LABEL_OBJECT, LABEL_SIZE, LABEL_CEILING_OR_GROUND, LABEL_WALL = 0, 1, 2, 3

SOURCES = ("helper.c", "queue_drone.c", "objects.c", "mapping.c", "focus.c", "avoidance.c", "test_tof.c")


def shared_root() -> Path | None:
    """The shared folder: ``$CATCHME_SHARED`` if set, else ``<repo>/../shared``;
    None when it is absent."""
    env = os.environ.get("CATCHME_SHARED")
    root = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared"
    return root if root.is_dir() else None


def c_app_dir() -> Path | None:
    """``<shared>/reference/thesis-code/c-app`` if it holds every stage source, else None."""
    root = shared_root()
    if root is None:
        return None
    d = root / "reference" / "thesis-code" / "c-app"
    return d if all((d / s).is_file() for s in SOURCES) else None


def thesis_logs_dir() -> Path | None:
    """``<shared>/data/thesis-flights/logs`` (the Python controller's logs), or None."""
    root = shared_root()
    d = None if root is None else root / "data" / "thesis-flights" / "logs"
    return d if d is not None and (d / "PoCStorage.csv").is_file() else None


def skip_reason() -> str | None:
    """Why the differential test cannot run here, or None if it can."""
    if c_app_dir() is None:
        return ("the thesis's C app was not found: set CATCHME_SHARED to the shared folder "
                "or provide ../shared/reference/thesis-code/c-app")
    if shutil.which("gcc") is None:
        return "gcc not found: the differential test compiles the thesis's C app"
    return None


# --- stub headers: only what the stage files use, with host behaviour ---------
STUBS = {
    # Crazyflie log.h: the app reads the yaw estimate through it (mapping.c getYaw).
    "log.h": """
#ifndef STUB_LOG_H
#define STUB_LOG_H
#include <stdint.h>
#include <stdbool.h>
typedef uint16_t logVarId_t;
float logGetFloat(logVarId_t id);
logVarId_t logGetVarId(const char *group, const char *name);
#endif
""",
    "debug.h": """
#ifndef STUB_DEBUG_H
#define STUB_DEBUG_H
#define DEBUG_PRINT(...) ((void)0)
#endif
""",
    # FreeRTOS at a 1 kHz tick (the Crazyflie's): M2T and T2M are the identity.
    "FreeRTOS.h": """
#ifndef STUB_FREERTOS_H
#define STUB_FREERTOS_H
#include <stdint.h>
typedef uint32_t TickType_t;
#define M2T(x) ((TickType_t)(x))
#define T2M(x) ((uint32_t)(x))
#endif
""",
    "task.h": """
#ifndef STUB_TASK_H
#define STUB_TASK_H
#include "FreeRTOS.h"
void vTaskDelay(TickType_t ticks);
TickType_t xTaskGetTickCount(void);
#endif
""",
    "timers.h": "",
    # Only test_tof.c needs these (the driver loop in appMain, never called
    # here): the types and names it uses, so that its set_default_* functions
    # (the initial state of every stage) compile.
    "app.h": "",
    "crtp.h": "",
    "vl53l5cx_api.h": """
#ifndef STUB_VL53L5CX_API_H
#define STUB_VL53L5CX_API_H
#include <stdint.h>
#define VL53L5CX_STATUS_OK 0
#define VL53L5CX_DEFAULT_I2C_ADDRESS 0x52
#define VL53L5CX_RESOLUTION_8X8 64
#define VL53L5CX_TARGET_ORDER_CLOSEST 1
#define VL53L5CX_RANGING_MODE_CONTINUOUS 1
typedef struct { uint16_t platform; } VL53L5CX_Configuration;
typedef struct {
    uint8_t nb_target_detected[64];
    uint8_t target_status[64];
    int16_t distance_mm[64];
} VL53L5CX_ResultsData;
uint8_t vl53l5cx_init(VL53L5CX_Configuration *p);
uint8_t vl53l5cx_set_i2c_address(VL53L5CX_Configuration *p, uint16_t a);
uint8_t vl53l5cx_set_resolution(VL53L5CX_Configuration *p, uint8_t r);
uint8_t vl53l5cx_set_ranging_frequency_hz(VL53L5CX_Configuration *p, uint8_t f);
uint8_t vl53l5cx_set_target_order(VL53L5CX_Configuration *p, uint8_t o);
uint8_t vl53l5cx_set_ranging_mode(VL53L5CX_Configuration *p, uint8_t m);
uint8_t vl53l5cx_start_ranging(VL53L5CX_Configuration *p);
uint8_t vl53l5cx_check_data_ready(VL53L5CX_Configuration *p, uint8_t *ready);
uint8_t vl53l5cx_get_ranging_data(VL53L5CX_Configuration *p, VL53L5CX_ResultsData *d);
#endif
""",
    "I2C_expander.h": """
#ifndef STUB_I2C_EXPANDER_H
#define STUB_I2C_EXPANDER_H
#include <stdint.h>
#define LED0 4
#define I2C_EXPANDER_I2C_ADDRESS 0x20
#define OUTPUT_REG_ADDRESS 0x01
#define I2C1_DEV 0
void I2C_expander_initialize(void);
void I2C_expander_set_pin(uint8_t pin, uint8_t value);
int i2cdevReadByte(int dev, uint8_t address, uint8_t reg, uint8_t *value);
#endif
""",
}

SHIM = r"""
/* Host shim around the thesis's c-app stages (written by tests/thesis_c.py). */
#include <string.h>
#include <stdint.h>
#include <stdbool.h>
#include "log.h"
#include "FreeRTOS.h"
#include "task.h"

static float shim_yaw_deg = 0;
static TickType_t shim_tick = 0;
float logGetFloat(logVarId_t id) { (void)id; return shim_yaw_deg; }
logVarId_t logGetVarId(const char *g, const char *n) { (void)g; (void)n; return 0; }
void vTaskDelay(TickType_t t) { (void)t; }
TickType_t xTaskGetTickCount(void) { return shim_tick; }

#include "helper.c"
#include "queue_drone.c"
#include "objects.c"
#include "mapping.c"
#include "focus.c"

/* avoidance.c calls min_max exactly once, on PoC()'s smoothed array. */
static double shim_seen[NR_OF_AREAS];
static double shim_inject_poc[NR_OF_AREAS];
static int shim_inject = 0;
static void shim_min_max(const double *a, int n, double *mn, int *amn, double *mx, int *amx) {
    memcpy(shim_seen, a, sizeof(shim_seen));
    if (shim_inject) memcpy((double *)a, shim_inject_poc, sizeof(shim_inject_poc));
    min_max(a, n, mn, amn, mx, amx);
}
#define min_max shim_min_max
#include "avoidance.c"
#undef min_max

/* frames: 4 x 64 floats in the app's sensor order (Right, Back, Left, Front). */
static ToF_Sensors_Data_t shim_tof;
static void shim_load(const float *frames) {
    memcpy(shim_tof.RightDistance, frames + 0 * NR_OF_PIXELS, sizeof(shim_tof.RightDistance));
    memcpy(shim_tof.BackDistance, frames + 1 * NR_OF_PIXELS, sizeof(shim_tof.BackDistance));
    memcpy(shim_tof.LeftDistance, frames + 2 * NR_OF_PIXELS, sizeof(shim_tof.LeftDistance));
    memcpy(shim_tof.FrontDistance, frames + 3 * NR_OF_PIXELS, sizeof(shim_tof.FrontDistance));
}

/* Clustering and features of one 64-zone frame (objects.c objects_main).
 * ints: size, centre col, centre row, closest col, isObject, label. */
static ObjectsData_t shim_obj;
void c_objects(const float *frame, int *ints, float *distance, int *mask) {
    float copy[NR_OF_PIXELS];
    memcpy(copy, frame, sizeof(copy));
    memset(&shim_obj, 0, sizeof(shim_obj));
    shim_obj.ToF_Sensor_Data = copy;
    objects_main(&shim_obj);
    ints[0] = shim_obj.ObjectSize;
    ints[1] = shim_obj.CenterCol;
    ints[2] = shim_obj.CenterRow;
    ints[3] = shim_obj.closestCol;
    ints[4] = shim_obj.isObject;
    if (!(shim_obj.ObjectSize > 4 && shim_obj.ObjectSize < 55)) ints[5] = 1;
    else if (shim_obj.isCeilingOrGround) ints[5] = 2;
    else if (shim_obj.isWall) ints[5] = 3;
    else ints[5] = 0;
    *distance = shim_obj.ObjectDistance;
    memcpy(mask, shim_obj.Object, sizeof(shim_obj.Object));
}

/* The detector (mapping.c mapping_main) with the state test_tof.c sets up. */
static MappingData_t shim_map;
static ObjectsData_t shim_map_obj;
static enum Control_States shim_state;
static enum Directions shim_dir;
static float shim_yaw_rate;
void c_mapping_reset(void) {
    Queue_t q;
    q.front = 0; q.rear = -1; q.itemCount = 0;
    memset(q.array, 0, sizeof(q.array));
    memset(&shim_map, 0, sizeof(shim_map));
    memset(&shim_map_obj, 0, sizeof(shim_map_obj));
    shim_state = search; shim_dir = None; shim_yaw_rate = 0;
    shim_map.firstActive = true; shim_map.firstInactive = true;
    shim_map.ToF_Sensor_Data = &shim_tof;
    shim_map.MovingObjectDirection = &shim_dir;
    shim_map.Control_State = &shim_state;
    shim_map.yaw_rate = &shim_yaw_rate;
    shim_map.distanceQueueFront = q; shim_map.distanceQueueLeft = q;
    shim_map.distanceQueueRight = q; shim_map.distanceQueueBack = q;
}
/* One frame set; returns the state (0 focus, 1 search); *direction the app's sensor. */
int c_mapping_step(const float *frames, float yaw_deg, int *direction) {
    shim_load(frames);
    shim_yaw_deg = yaw_deg;
    mapping_main(&shim_map, &shim_map_obj);
    *direction = (int)shim_dir;
    return (int)shim_state;
}
void c_set_state(int state) { shim_state = (enum Control_States)state; }
/* A queue's slots, front, rear and count (sensor in the app's order). */
void c_mapping_queue(int sensor, float *slots, int *meta) {
    Queue_t *q = sensor == ToF_RIGHT ? &shim_map.distanceQueueRight
               : sensor == ToF_BACK ? &shim_map.distanceQueueBack
               : sensor == ToF_LEFT ? &shim_map.distanceQueueLeft : &shim_map.distanceQueueFront;
    memcpy(slots, q->array, sizeof(q->array));
    meta[0] = q->front; meta[1] = q->rear; meta[2] = q->itemCount;
}
/* queue_drone.c mean_Speed_Between_Objects of a full queue's slots. */
float c_mean_speed(const float *slots, int front) {
    Queue_t q;
    memcpy(q.array, slots, sizeof(q.array));
    q.front = front; q.rear = (front + D_QUEUE_SIZE - 1) % D_QUEUE_SIZE; q.itemCount = D_QUEUE_SIZE;
    return mean_Speed_Between_Objects(q);
}

/* PoC histogram (avoidance.c fill_sensor_data) and its smoothing (smooth_array). */
void c_poc(const float *frames, int moving_dir, double *raw, double *smoothed) {
    AvoidanceData_t a;
    enum Directions dir = (enum Directions)moving_dir;
    double p[NR_OF_AREAS];
    memset(&a, 0, sizeof(a));
    shim_load(frames);
    a.ToF_Sensor_Data = &shim_tof;
    a.MovingObjectDirection = &dir;
    for (int i = 0; i < NR_OF_AREAS; i++) p[i] = -1;
    fill_sensor_data(&a, p);
    memcpy(raw, p, sizeof(p));
    smooth_array(p);
    memcpy(smoothed, p, sizeof(p));
}

/* Decision, regularisation and speed (avoidance.c avoidance_main) with the state
 * test_tof.c sets up; the app's state enters and leaves through c_avoidance_step. */
static AvoidanceData_t shim_av;
static enum Control_States shim_av_state;
static enum Directions shim_av_dir;
static float shim_vx, shim_vy, shim_av_yaw;
void c_avoidance_reset(void) {
    memset(&shim_av, 0, sizeof(shim_av));
    shim_av.firstActive = true; shim_av.firstInactive = true;
    shim_av.areaInit = false; shim_av.lastWidestArea = 0; shim_av.AbortCounter = 0;
    shim_av.ToF_Sensor_Data = &shim_tof;
    shim_av_state = focus; shim_av_dir = None;
    shim_av.Control_State = &shim_av_state;
    shim_av.MovingObjectDirection = &shim_av_dir;
    shim_av.forwardVel = &shim_vx; shim_av.sidewaysVel = &shim_vy; shim_av.yawRate = &shim_av_yaw;
    shim_vx = shim_vy = shim_av_yaw = 0;
}
/* frames may be NULL when poc (a smoothed array) is given, and vice versa.
 * ints out: state (0 focus, 1 search), lastWidestArea, AbortCounter, areaInit.
 * seen out: the smoothed array min_max received (before any injection). */
void c_avoidance_step(const float *frames, const double *poc, int moving_dir, int state,
                      float *vel, int *ints, double *seen) {
    if (frames) shim_load(frames);
    else for (int i = 0; i < 4 * NR_OF_PIXELS; i++) ((float *)&shim_tof)[i] = -1;
    shim_inject = poc != 0;
    if (poc) memcpy(shim_inject_poc, poc, sizeof(shim_inject_poc));
    shim_av_dir = (enum Directions)moving_dir;
    shim_av_state = (enum Control_States)state;
    avoidance_main(&shim_av);
    shim_inject = 0;
    vel[0] = shim_vx; vel[1] = shim_vy;
    ints[0] = (int)shim_av_state; ints[1] = shim_av.lastWidestArea;
    ints[2] = shim_av.AbortCounter; ints[3] = shim_av.areaInit;
    memcpy(seen, shim_seen, sizeof(shim_seen));
}

/* The app's main loop: test_tof.c (its set_default_* functions set up every
 * stage) and, per full frame set while hovering in MODE 0, appMain's
 * pipeline: mapping_main, focus_main, avoidance_main. The driver calls and
 * the setpoint (commander) are left out: they never run here. */
#include "vl53l5cx_api.h"
#include "I2C_expander.h"
#include "commander_interface.h"
uint8_t vl53l5cx_init(VL53L5CX_Configuration *p) { (void)p; return 0; }
uint8_t vl53l5cx_set_i2c_address(VL53L5CX_Configuration *p, uint16_t a) { (void)p; (void)a; return 0; }
uint8_t vl53l5cx_set_resolution(VL53L5CX_Configuration *p, uint8_t r) { (void)p; (void)r; return 0; }
uint8_t vl53l5cx_set_ranging_frequency_hz(VL53L5CX_Configuration *p, uint8_t f) { (void)p; (void)f; return 0; }
uint8_t vl53l5cx_set_target_order(VL53L5CX_Configuration *p, uint8_t o) { (void)p; (void)o; return 0; }
uint8_t vl53l5cx_set_ranging_mode(VL53L5CX_Configuration *p, uint8_t m) { (void)p; (void)m; return 0; }
uint8_t vl53l5cx_start_ranging(VL53L5CX_Configuration *p) { (void)p; return 0; }
uint8_t vl53l5cx_check_data_ready(VL53L5CX_Configuration *p, uint8_t *r) { (void)p; *r = 0; return 0; }
uint8_t vl53l5cx_get_ranging_data(VL53L5CX_Configuration *p, VL53L5CX_ResultsData *d) { (void)p; (void)d; return 1; }
void I2C_expander_initialize(void) {}
void I2C_expander_set_pin(uint8_t pin, uint8_t value) { (void)pin; (void)value; }
int i2cdevReadByte(int dev, uint8_t a, uint8_t r, uint8_t *v) { (void)dev; (void)a; (void)r; *v = 0; return 0; }
void commander(CommanderData_t *c) { (void)c; }
#include "test_tof.c"

static ToF_Sensors_Data_t loop_tof;
static enum Control_States loop_state;
static enum Directions loop_dir;
static CommanderData_t loop_cmd;
static AvoidanceData_t loop_av;
static ObjectsData_t loop_obj;
static MappingData_t loop_map;
static FocusData_t loop_foc;
void c_loop_reset(void) {
    memset(&loop_tof, 0, sizeof(loop_tof)); memset(&loop_cmd, 0, sizeof(loop_cmd));
    memset(&loop_av, 0, sizeof(loop_av)); memset(&loop_obj, 0, sizeof(loop_obj));
    memset(&loop_map, 0, sizeof(loop_map)); memset(&loop_foc, 0, sizeof(loop_foc));
    loop_state = MODE == 1 ? focus : search;
    loop_dir = None;
    set_default_CommanderData(&loop_cmd);
    set_default_AvoidanceData(&loop_av, &loop_tof, &loop_state, &loop_dir, &loop_cmd);
    set_default_ObjectsData(&loop_obj, &loop_tof, &loop_state);
    set_default_MappingData(&loop_map, &loop_tof, &loop_dir, &loop_cmd, &loop_state);
    set_default_FocusData(&loop_foc, &loop_tof, &loop_dir, &loop_cmd, &loop_state);
}
/* out: forwardVel, sidewaysVel, yawRate (deg/s); ints: state (0 focus), direction. */
void c_loop_step(const float *frames, float yaw_deg, uint32_t tick_ms, float *out, int *ints) {
    memcpy(loop_tof.RightDistance, frames + 0 * NR_OF_PIXELS, sizeof(loop_tof.RightDistance));
    memcpy(loop_tof.BackDistance, frames + 1 * NR_OF_PIXELS, sizeof(loop_tof.BackDistance));
    memcpy(loop_tof.LeftDistance, frames + 2 * NR_OF_PIXELS, sizeof(loop_tof.LeftDistance));
    memcpy(loop_tof.FrontDistance, frames + 3 * NR_OF_PIXELS, sizeof(loop_tof.FrontDistance));
    shim_yaw_deg = yaw_deg;
    shim_tick = tick_ms;
    if (MODE == 0) {
        mapping_main(&loop_map, &loop_obj);
        focus_main(&loop_foc, &loop_obj);
    }
    avoidance_main(&loop_av);
    out[0] = loop_cmd.forwardVel; out[1] = loop_cmd.sidewaysVel; out[2] = loop_cmd.yawRate;
    ints[0] = (int)loop_state; ints[1] = (int)loop_dir;
}

/* Focus yaw PID (focus.c focus_main) on the moving sensor's frame. */
static FocusData_t shim_fo;
static ObjectsData_t shim_fo_obj;
static enum Control_States shim_fo_state;
static enum Directions shim_fo_dir;
static float shim_fo_yaw;
void c_focus_reset(void) {
    memset(&shim_fo, 0, sizeof(shim_fo));
    memset(&shim_fo_obj, 0, sizeof(shim_fo_obj));
    shim_fo.firstActive = true; shim_fo.firstInactive = true;
    shim_fo.ToF_Sensor_Data = &shim_tof;
    shim_fo_state = focus; shim_fo_dir = None;
    shim_fo.Control_State = &shim_fo_state; shim_fo.MovingObjectDirection = &shim_fo_dir;
    shim_fo.lastMeasurementTimestamp = 0; shim_fo.integralErr = 0; shim_fo.lastErr = 0;
    shim_fo.k = 5; shim_fo.kd = 1; shim_fo.ki = 0.3f;  /* test_tof.c set_default_FocusData */
    shim_fo.yawRate = &shim_fo_yaw; shim_fo_yaw = 0;
}
/* Returns the commanded yaw rate (deg/s) after one frame set at tick_ms. */
float c_focus_step(const float *frames, int moving_dir, uint32_t tick_ms, float yaw_rate_in) {
    shim_load(frames);
    shim_tick = tick_ms;
    shim_fo_dir = (enum Directions)moving_dir;
    shim_fo_yaw = yaw_rate_in;
    focus_main(&shim_fo, &shim_fo_obj);
    return shim_fo_yaw;
}
"""

_F = ctypes.POINTER(ctypes.c_float)
_D = ctypes.POINTER(ctypes.c_double)
_I = ctypes.POINTER(ctypes.c_int)


def build(out_dir: Path, c_app: Path | None = None) -> Path:
    """Write the stubs and the shim into ``out_dir`` and compile the app's stage
    sources (read in place from ``c_app``) into ``out_dir/libthesis.so``.

    ``-ffp-contract=off`` keeps every float operation rounded as written (the
    host then reproduces IEEE single and double arithmetic operation by
    operation); ``-O1`` is enough, the stages are small.
    """
    c_app = Path(c_app or c_app_dir())
    out_dir = Path(out_dir)
    stubs = out_dir / "stubs"
    stubs.mkdir(parents=True, exist_ok=True)
    for name, text in STUBS.items():
        (stubs / name).write_text(text)
    (out_dir / "shim.c").write_text(SHIM)
    lib = out_dir / "libthesis.so"
    cmd = ["gcc", "-std=gnu99", "-O1", "-ffp-contract=off", "-fPIC", "-shared", "-w",
           f"-I{stubs}", f"-I{c_app}", "-o", str(lib), str(out_dir / "shim.c"), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the thesis's C app failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return lib


def _c_frames(frames) -> np.ndarray:
    """catchme (4, 8, 8) frames (front, left, back, right; NaN invalid) -> the
    app's 4 x 64 float32 (Right, Back, Left, Front; -1 invalid)."""
    f = np.asarray(frames, dtype=np.float64).reshape(4, 64)
    out = np.empty((4, 64), dtype=np.float32)
    for k, c in enumerate(CATCHME_TO_C):
        out[c] = np.where(np.isfinite(f[k]), f[k], -1.0)
    return np.ascontiguousarray(out)


def _c_dir(moving_sensor: int | None) -> int:
    return C_NONE if moving_sensor is None else CATCHME_TO_C[moving_sensor]


class ThesisC:
    """The compiled app's stages, in catchme's conventions.

    Parameters
    ----------
    lib_path : path of the library :func:`build` made.
    """

    def __init__(self, lib_path):
        self.lib = lib = ctypes.CDLL(str(lib_path))
        lib.c_objects.argtypes = [_F, _I, _F, _I]
        lib.c_mapping_reset.argtypes = []
        lib.c_mapping_step.argtypes = [_F, ctypes.c_float, _I]
        lib.c_mapping_step.restype = ctypes.c_int
        lib.c_set_state.argtypes = [ctypes.c_int]
        lib.c_mapping_queue.argtypes = [ctypes.c_int, _F, _I]
        lib.c_mean_speed.argtypes = [_F, ctypes.c_int]
        lib.c_mean_speed.restype = ctypes.c_float
        lib.c_poc.argtypes = [_F, ctypes.c_int, _D, _D]
        lib.c_avoidance_reset.argtypes = []
        lib.c_avoidance_step.argtypes = [_F, _D, ctypes.c_int, ctypes.c_int, _F, _I, _D]
        lib.c_loop_reset.argtypes = []
        lib.c_loop_step.argtypes = [_F, ctypes.c_float, ctypes.c_uint32, _F, _I]
        lib.c_focus_reset.argtypes = []
        lib.c_focus_step.argtypes = [_F, ctypes.c_int, ctypes.c_uint32, ctypes.c_float]
        lib.c_focus_step.restype = ctypes.c_float
        for name in ("distance2PoC4", "distance2PoC9"):
            getattr(lib, name).argtypes = [ctypes.c_double]
            getattr(lib, name).restype = ctypes.c_double
        lib.convert_area_in_degree.argtypes = [ctypes.c_int]
        lib.convert_area_in_degree.restype = ctypes.c_int

    # --- clustering and features -------------------------------------------
    def objects(self, frame) -> dict:
        """objects.c objects_main of one (8, 8) frame (NaN invalid): the
        cluster's size, centre column and row, closest column, closest distance
        (the app's, which starts its search at 3 m), mask, object flag and gate
        label (LABEL_*)."""
        f = np.asarray(frame, dtype=np.float64).ravel()
        buf = np.ascontiguousarray(np.where(np.isfinite(f), f, -1.0), dtype=np.float32)
        ints = (ctypes.c_int * 6)()
        dist = ctypes.c_float()
        mask = np.zeros(64, dtype=np.int32)
        self.lib.c_objects(buf.ctypes.data_as(_F), ints, ctypes.byref(dist), mask.ctypes.data_as(_I))
        return {"size": ints[0], "center_col": ints[1], "center_row": ints[2], "closest_col": ints[3],
                "is_object": bool(ints[4]), "label": ints[5], "distance": dist.value,
                "mask": mask.reshape(8, 8).astype(bool)}

    # --- detector -----------------------------------------------------------
    def mapping_reset(self) -> None:
        """The detector as test_tof.c sets it up: SEARCH, empty queues."""
        self.lib.c_mapping_reset()

    def mapping_step(self, frames, yaw_deg: float = 0.0) -> tuple[bool, int | None]:
        """mapping.c mapping_main of one (4, 8, 8) frame set: (in FOCUS after
        it, moving sensor in catchme's index or None)."""
        d = ctypes.c_int()
        state = self.lib.c_mapping_step(_c_frames(frames).ctypes.data_as(_F), yaw_deg, ctypes.byref(d))
        return state == 0, C_TO_CATCHME.get(d.value)

    def set_state(self, focus: bool) -> None:
        """Set the app's control state seen by the detector."""
        self.lib.c_set_state(0 if focus else 1)

    def mapping_queue(self, sensor: int) -> list[float]:
        """A sensor's distance queue, oldest first (catchme sensor index)."""
        slots = np.zeros(20, dtype=np.float32)
        meta = (ctypes.c_int * 3)()
        self.lib.c_mapping_queue(CATCHME_TO_C[sensor], slots.ctypes.data_as(_F), meta)
        front, _, count = meta
        return [float(slots[(front + i) % 20]) for i in range(count)]

    def mean_speed(self, queue) -> float:
        """queue_drone.c mean_Speed_Between_Objects of a full 20-entry queue (oldest first)."""
        slots = np.ascontiguousarray(queue, dtype=np.float32)
        assert slots.shape == (20,)
        return self.lib.c_mean_speed(slots.ctypes.data_as(_F), 0)

    # --- PoC ----------------------------------------------------------------
    def poc(self, frames, moving_sensor: int | None) -> tuple[np.ndarray, np.ndarray]:
        """avoidance.c fill_sensor_data and smooth_array: the 32-segment PoC
        histogram before and after smoothing (-1 = no column there)."""
        raw, smoothed = np.zeros(32), np.zeros(32)
        self.lib.c_poc(_c_frames(frames).ctypes.data_as(_F), _c_dir(moving_sensor),
                       raw.ctypes.data_as(_D), smoothed.ctypes.data_as(_D))
        return raw, smoothed

    # --- decision, regularisation, speed ------------------------------------
    def avoidance_reset(self) -> None:
        """The avoidance state as test_tof.c sets it up."""
        self.lib.c_avoidance_reset()

    def avoidance_step(self, frames=None, poc=None, moving_sensor: int | None = None,
                       focus: bool = True) -> dict:
        """avoidance.c avoidance_main on a frame set, or on a smoothed PoC array
        injected in place of the app's own (``poc``, 32 values, -1 blind)."""
        fr = None if frames is None else _c_frames(frames).ctypes.data_as(_F)
        pa = None
        if poc is not None:
            arr = np.ascontiguousarray(poc, dtype=np.float64)
            assert arr.shape == (32,)
            pa = arr.ctypes.data_as(_D)
        vel = (ctypes.c_float * 2)()
        ints = (ctypes.c_int * 4)()
        seen = np.zeros(32)
        self.lib.c_avoidance_step(fr, pa, _c_dir(moving_sensor), 0 if focus else 1, vel, ints,
                                  seen.ctypes.data_as(_D))
        return {"vx": vel[0], "vy": vel[1], "focus": ints[0] == 0, "last_area": ints[1],
                "abort_counter": ints[2], "area_init": bool(ints[3]), "smoothed": seen}

    # --- the whole loop -----------------------------------------------------
    def loop_reset(self) -> None:
        """Every stage as test_tof.c's set_default_* functions set it up (SEARCH)."""
        self.lib.c_loop_reset()

    def loop_step(self, frames, yaw_deg: float, tick_ms: int) -> dict:
        """One full frame set through mapping_main, focus_main, avoidance_main:
        the setpoint's vx, vy (m/s, body) and yaw rate (deg/s), the state and
        the moving sensor (catchme's index or None)."""
        out = (ctypes.c_float * 3)()
        ints = (ctypes.c_int * 2)()
        self.lib.c_loop_step(_c_frames(frames).ctypes.data_as(_F), yaw_deg, int(tick_ms), out, ints)
        return {"vx": out[0], "vy": out[1], "yaw_rate": out[2], "focus": ints[0] == 0,
                "moving_sensor": C_TO_CATCHME.get(ints[1])}

    # --- focus --------------------------------------------------------------
    def focus_reset(self) -> None:
        self.lib.c_focus_reset()

    def focus_step(self, frames, moving_sensor: int, tick_ms: int, yaw_rate_in: float = 0.0) -> float:
        """focus.c focus_main: the yaw rate (deg/s) it leaves in the setpoint."""
        return self.lib.c_focus_step(_c_frames(frames).ctypes.data_as(_F), _c_dir(moving_sensor),
                                     int(tick_ms), yaw_rate_in)


# --- inputs: random (seeded) and recorded -----------------------------------
def as_float32(frames) -> np.ndarray:
    """The values the app's float32 buffers hold, as float64 (NaN kept): both
    sides of the test then read the same numbers."""
    return np.asarray(frames, dtype=np.float32).astype(np.float64)


def random_frames(rng: np.random.Generator, n: int) -> np.ndarray:
    """n single-sensor (8, 8) frames built to exercise every rule of the app's
    clustering and gating: a background, 0-3 rectangular blobs, floor or
    ceiling rows, walls seen at an angle (the three edge-column test), uniform
    edge columns, invalid zones (from none to all), half of them on the
    driver's millimetre grid. Distances in (0.01, 3.99) m, the sensor's range."""
    rows, cols = np.mgrid[0:8, 0:8]
    out = np.empty((n, 8, 8))
    for k in range(n):
        f = rng.uniform(0.3, 3.99) + rng.normal(0, rng.choice([0.0, 0.02, 0.3]), (8, 8))
        for _ in range(rng.integers(0, 4)):
            r0, c0 = rng.integers(0, 8, 2)
            r1, c1 = r0 + rng.integers(1, 8), c0 + rng.integers(1, 8)
            d = rng.uniform(0.05, 3.5)
            f[r0:r1, c0:c1] = d + rng.normal(0, rng.choice([0.0, 0.01, 0.1]), f[r0:r1, c0:c1].shape)
        if rng.random() < 0.3:  # floor (bottom rows) or ceiling (top rows)
            m = rng.integers(1, 4)
            sl = slice(8 - m, 8) if rng.random() < 0.7 else slice(0, m)
            f[sl] = rng.uniform(0.2, 1.5) + 0.05 * rng.normal(size=f[sl].shape)
        if rng.random() < 0.25:  # a wall seen at an angle: depth linear in the column
            h, b = rng.uniform(0.3, 2.5), rng.uniform(-1.2, 1.2)
            ang = (3.5 - cols) * np.deg2rad(5.625)
            f = np.minimum(f, h / np.maximum(np.cos(b + ang), 0.1)) if rng.random() < 0.5 else \
                h / np.maximum(np.cos(b + ang), 0.1)
        if rng.random() < 0.15:  # a uniform edge column (the wall test's first column)
            c = rng.choice([0, 7])
            f[:, c] = rng.uniform(0.2, 2.0) + rng.choice([0.0, 0.03]) * rng.random(8)
        f = np.clip(f, 0.01, 3.99)
        p_bad = rng.choice([0.0, 0.0, 0.1, 0.4, 0.8, 1.0])
        f[rng.random((8, 8)) < p_bad] = np.nan
        if rng.random() < 0.5:
            f = np.round(f * 1000) / 1000
        out[k] = f
    return as_float32(out)


def recorded_frames() -> np.ndarray | None:
    """Every frame of the real VL53L5CX recordings (eval/data/recordings.py), shape
    (n, 8, 8), or None when they are absent."""
    from catchme.eval.data import recordings as R
    root = R.data_root()
    if root is None:
        return None
    return as_float32(np.concatenate([R.load_run(r, root).frames for r in R.list_runs(root)]))


def frame_sets(frames: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """n four-sensor frame sets (n, 4, 8, 8) drawn from single-sensor frames
    (the recordings hold one sensor: each set takes four frames of random times)."""
    return frames[rng.integers(0, len(frames), (n, 4))]


def poc_storage() -> np.ndarray | None:
    """PoCStorage.csv of the thesis's flight logs (the Python controller's
    smoothed 32-segment PoC arrays, -1 blind), shape (n, 32), or None."""
    d = thesis_logs_dir()
    if d is None:
        return None
    return np.loadtxt(d / "PoCStorage.csv", delimiter=",", skiprows=1)[:, 1:]


#: Segments the app's histogram never fills (avoidance.c fill_sensor_data with
#: 11-degree sectors): they stay -1.
C_BLIND = (3, 4, 5, 11, 12, 13, 19, 20, 21, 27, 28, 29)


def random_poc_sequences(rng: np.random.Generator, n_rows: int) -> list[np.ndarray]:
    """Sequences of smoothed 32-segment PoC arrays (-1 on C_BLIND) for the
    decision stage: values that wander slowly (so the regularisation's
    memory matters), jump, sit on and next to the thresholds of the app's rules
    (0.7, 0.8, 0.85, 0.87, 0.95, 0.98, 1; segments and the maximum), and go
    quiet for long stretches (the 200-frame FOCUS exit); at least n_rows rows."""
    rules = np.array([0.7, 0.8, 0.85, 0.87, 0.95, 0.98, 1.0])
    marks = np.unique(np.clip(np.concatenate([rules, rules - 0.005, rules + 0.005]), 0, 1))
    out, total = [], 0
    while total < n_rows:
        length = int(rng.integers(20, 600))
        x = rng.uniform(0, 1, 32)
        level = rng.uniform(0.3, 1.0)
        # 0 free, 1 quiet (nothing above 0.8), 2 crowded (nothing below 0.98),
        # 3 capped at a level next to a rule's threshold, 4 all in a band below one
        mode = 0
        rows = np.empty((length, 32))
        for t in range(length):
            if rng.random() < 0.05:
                level = rng.choice([rng.uniform(0, 0.8), rng.uniform(0.8, 1.0), 1.0])
            if rng.random() < 0.01:
                mode = int(rng.choice([0, 1, 2, 3, 4], p=[0.25, 0.35, 0.1, 0.15, 0.15]))
                cap = rng.choice(marks)
                width = rng.choice([0.01, 0.03, 0.1, 0.3])
            x = np.clip(x + rng.normal(0, 0.03, 32) + 0.1 * (level - x), 0, 1)
            if rng.random() < 0.1:
                x[rng.integers(0, 32)] = rng.uniform(0, 1)
            row = x.copy()
            pick = rng.random(32) < 0.05
            row[pick] = rng.choice(marks, pick.sum())
            if mode == 1:
                row = np.minimum(row, rng.choice([0.8, rng.uniform(0.3, 0.8)]))
            elif mode == 2:
                row = np.maximum(row, rng.choice([0.98, 1.0]))
            elif mode == 3:
                row = np.minimum(row, cap)
            elif mode == 4:  # everything in a narrow band next to a threshold
                row = np.clip(cap - width + width * row, 0, 1)
            rows[t] = row
        rows[:, list(C_BLIND)] = -1.0
        out.append(rows)
        total += length
    return out
