"""``catchme codegen app``: an out-of-tree Crazyflie app around the C step.

The folder holds the firmware's out-of-tree layout (``Makefile`` with
``CRAZYFLIE_BASE``, ``Kbuild``, ``app-config``, ``src/``) as in
bitcraze/crazyflie-firmware ``examples/app_hello_world`` (2a18fc29). ``src/``
gets the step (``codegen/c/step``, and the generated solver for the MPC
back-end), the app task and its flight phases (``codegen/c/app``), and
``catchme_app_config.h`` written from :class:`AppSettings`.

``CONFIG_APP_STACKSIZE`` (words of 4 bytes, ``StackType_t`` on the
Cortex-M4: src/modules/interface/static_mem.h:173) is computed from the
step's and the guard's worst call chains, measured by
``arm-none-eabi-gcc -fcallgraph-info=su`` under the firmware's flags, plus
the budgets of :data:`STACK_BUDGET` (docs/onboard.md).
"""
from __future__ import annotations

import math
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from catchme.codegen import build
from catchme.policy.frames import FRAME_PERIOD

C_DIR = Path(__file__).parent / "c"
STEP_DIR = C_DIR / "step"
APP_DIR = C_DIR / "app"
TOF_DIR = C_DIR / "tof"
APP_SOURCES = ("catchme_app.c", "catchme_guard.c")
APP_HEADERS = ("catchme_frames.h", "catchme_guard.h")
TOF_SOURCES = ("catchme_tof.c", "catchme_tof_platform.c", "catchme_tofset.c")
TOF_HEADERS = ("catchme_tof.h", "catchme_tofset.h", "platform.h")
BACKENDS = ("thesis", "mpc")
#: ``--sensors``: none (frames from a sensor task of your own, catchme_frames.h)
#: or the thesis's deck (four VL53L5CX on ST's ULD, catchme_tof.c)
SENSORS = ("thesis-deck", "none")

# Bytes on the app task's stack that -fcallgraph-info cannot see in the step:
STACK_BUDGET = {
    # appMain's and send()'s own frames (setpoint_t is 120 B; appMain holds the
    # guard's inputs, the flown state and the deck parameter ids); the CI test
    # measures them with -fstack-usage against the stub headers and fails above this
    "app_frames": 448,
    # the firmware calls made from the task (commanderSetSetpoint ->
    # xQueuePeek/xQueueOverwrite, logGetFloat, paramGetVarId/paramGetUint, the
    # supervisor's queries, crtpCommanderHighLevelIsStopped, ulTaskNotifyTake,
    # usecTimestamp, uxTaskGetStackHighWaterMark); none recurses or holds arrays
    "firmware_calls": 512,
    # a libm leaf the step calls (atan2f, expf: newlib, no .su available)
    "libm_leaf": 128,
    # the task's saved context: the exception frame with the FPU (26 words)
    # and the FreeRTOS ARM_CM4F port's r4-r11, r14, s16-s31 (25 words)
    "context": 204,
    # the sensor task's own frame (tofTask); the ULD's chains are measured
    "tof_frames": 128,
}
STACK_MARGIN = 1.25  # on top of the sum: the budgets are estimates


class ToolchainMissing(RuntimeError):
    """arm-none-eabi-gcc is not on PATH."""


@dataclass(frozen=True)
class AppSettings:
    """The app's own constants (``catchme_app_config.h``).

    Attributes
    ----------
    frame_period_s : float
        The VL53L5CX 8x8 frame period (default ``catchme.policy.frames.FRAME_PERIOD``, 15 Hz);
        the task waits at most one period (rounded up to ms) between setpoints.
    stale_periods : int
        Frames older than this many periods: hover in place (HOLD).
    land_after_s : float
        Stale this long in HOLD: land.
    climb_speed, land_speed : float
        m/s of the height ramps (take-off, landing).
    default_height, min_height, max_height : float
        m; the ``catchme.height`` parameter's default and clamp
        (0.7 m: the thesis app's DEFAULT_HEIGHT, docs/perception.md).
    landed_z : float
        m; below this estimate with the ramp at 0 the motors are stopped.
    stop_hold_s : float
        s of stop setpoints after landing before the app falls silent.
    tof_rate_hz : int
        VL53L5CX ranging frequency (the thesis app's 15 Hz, test_tof.c config_sensors).
    tof_stale_periods, tof_cycle_periods : float
        A sensor whose last frame is older than this many frame periods is
        blind; a frame set goes out at the latest this many periods after the
        first frame of its cycle (catchme_tofset.h).
    tof_poll_ms : int
        The sensor task's polling period (the thesis app's vTaskDelay(M2T(5))).
    tof_addr_base : int
        8-bit I2C address of device 0; device d gets base + 2 d (thesis:
        TOF_I2C_ADDR 0x56 + 2 + 2 d).
    tof_expander_addr : int
        7-bit I2C address of the deck's GPIO expander driving the sensors' LPn
        (0x20: not in the thesis code; the ETH deck's i2c_expander.h, check yours).
    tof_slot_sensor : tuple
        catchme's sensor index (0 front, 1 left, 2 back, 3 right) of device
        0..3 (the thesis app stores device 0 as front, 1 back, 2 left, 3 right).
    """

    frame_period_s: float = FRAME_PERIOD
    stale_periods: int = 3
    land_after_s: float = 2.0
    climb_speed: float = 0.3
    land_speed: float = 0.25
    default_height: float = 0.7
    min_height: float = 0.2
    max_height: float = 1.5
    landed_z: float = 0.05
    stop_hold_s: float = 1.0
    tof_rate_hz: int = 15
    tof_stale_periods: float = 2.0
    tof_cycle_periods: float = 1.5
    tof_poll_ms: int = 5
    tof_addr_base: int = 0x58
    tof_expander_addr: int = 0x20
    tof_slot_sensor: tuple = (0, 2, 1, 3)

    @property
    def wait_ms(self) -> int:
        return math.ceil(self.frame_period_s * 1000.0)

    @property
    def stale_ms(self) -> int:
        return round(self.stale_periods * self.frame_period_s * 1000.0)

    @property
    def land_timeout_ms(self) -> int:
        """Longest landing: the full ramp from max_height plus 2 s."""
        return round((self.max_height / self.land_speed + 2.0) * 1000.0)

    @property
    def tof_stale_ms(self) -> int:
        return round(self.tof_stale_periods * 1000.0 / self.tof_rate_hz)

    @property
    def tof_cycle_ms(self) -> int:
        return round(self.tof_cycle_periods * 1000.0 / self.tof_rate_hz)

    def header(self, backend: str, stack_words: int, tof: bool = False, tof_stack_words: int = 0) -> str:
        """``catchme_app_config.h``."""
        f = lambda x: f"{float(x)!r}f"  # noqa: E731 - float32 literals, no double promotion
        rows = [("CATCHME_BACKEND_NAME", f'"{backend}"'), ("CATCHME_STACK_WORDS", str(stack_words)),
                ("CATCHME_FRAME_PERIOD_S", f(self.frame_period_s)), ("CATCHME_WAIT_MS", str(self.wait_ms)),
                ("CATCHME_STALE_MS", f"{self.stale_ms}u"),
                ("CATCHME_LAND_AFTER_MS", f"{round(self.land_after_s * 1000)}u"),
                ("CATCHME_LAND_TIMEOUT_MS", f"{self.land_timeout_ms}u"),
                ("CATCHME_STOP_HOLD_MS", f"{round(self.stop_hold_s * 1000)}u"),
                ("CATCHME_DT_MAX_S", f(2 * self.frame_period_s)),
                ("CATCHME_CLIMB_SPEED", f(self.climb_speed)), ("CATCHME_LAND_SPEED", f(self.land_speed)),
                ("CATCHME_DEFAULT_HEIGHT", f(self.default_height)), ("CATCHME_MIN_HEIGHT", f(self.min_height)),
                ("CATCHME_MAX_HEIGHT", f(self.max_height)), ("CATCHME_LANDED_Z", f(self.landed_z)),
                ("CATCHME_TOF", "1" if tof else "0"), ("CATCHME_TOF_STACK_WORDS", str(tof_stack_words)),
                ("CATCHME_TOF_PRIORITY", "1"), ("CATCHME_TOF_RATE_HZ", f"{int(self.tof_rate_hz)}u"),
                ("CATCHME_TOF_STALE_MS", f"{self.tof_stale_ms}u"), ("CATCHME_TOF_CYCLE_MS", f"{self.tof_cycle_ms}u"),
                ("CATCHME_TOF_POLL_MS", f"{int(self.tof_poll_ms)}u"),
                ("CATCHME_TOF_ADDR_BASE", f"0x{int(self.tof_addr_base):02X}u"),
                ("CATCHME_TOF_EXPANDER_ADDR", f"0x{int(self.tof_expander_addr):02X}u"),
                ("CATCHME_TOF_SLOT_SENSOR", "{" + ", ".join(str(int(v)) for v in self.tof_slot_sensor) + "}")]
        body = "\n".join(f"#define {k} {v}" for k, v in rows)
        return ("/* Generated by catchme codegen app (codegen/app.py AppSettings): do not edit. */\n"
                "#ifndef CATCHME_APP_CONFIG_H\n#define CATCHME_APP_CONFIG_H\n" + body + "\n#endif\n")


def write_step(src: Path, backend: str, mpc=None) -> list:
    """Write the step into ``src`` (``catchme.codegen.step.write_sources``, as-flown settings;
    for ``mpc`` also the generated solver, for ``mpc`` (``MpcSettings``, default
    ``MpcSettings()``)); return its C sources.

    Raises ValueError (one line) when the step has no such back-end.
    """
    try:
        from catchme.codegen import step
    except ImportError:  # the step's generator not there yet: its fixed C as it stands
        step = None
    have = getattr(step, "BACKENDS", ("thesis",))
    if backend not in BACKENDS or backend not in have:
        raise ValueError(f"back-end {backend!r}: the C step has {', '.join(have)} "
                         f"(codegen/c/step); choose one of those")
    if step is None:
        for p in sorted(STEP_DIR.glob("*.[ch]")):
            shutil.copy(p, src / p.name)
        return [p.name for p in sorted(STEP_DIR.glob("*.c"))]
    if backend == "mpc":  # the as-flown perception on the MPC's rows, MpcSettings(), the solver CSolverAdapter runs
        from catchme.mpc import MpcSettings
        mpc = mpc or MpcSettings()
        step.write_sources(src, step.mpc_heuristic_settings(mpc), "full", mpc)
    else:
        from catchme.policy.settings import HeuristicSettings
        step.write_sources(src, HeuristicSettings.as_flown())
    return list(step.sources(backend))


def callgraph_stack(ci_files: list, roots: tuple, leaf_budget: int, stop: tuple = ()) -> dict:
    """Worst stack (bytes) from each root over the ``-fcallgraph-info=su`` graphs.

    A called function without a ``bytes`` label (a library leaf) counts
    ``leaf_budget``; ``dynamic`` frames and recursion raise (unbounded).
    Functions in ``stop`` count their own frame only (the firmware's
    ``assertFail``: it halts, and its printing recurses).
    """
    own, unbounded, calls = {}, set(), {}
    for ci in ci_files:
        text = Path(ci).read_text()
        for title, label in re.findall(r'node: \{ title: "([^"]+)" label: "([^"]*)"', text):
            m = re.search(r"\\n(\d+) bytes \(([\w,]+)\)", label)
            if m:  # "static", "dynamic,bounded" (the figure is a bound) or "dynamic"
                own[title] = max(own.get(title, 0), int(m.group(1)))
                if m.group(2) == "dynamic":
                    unbounded.add(title)
        for a, b in re.findall(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
            calls.setdefault(a, set()).add(b)

    def worst(fn, path):
        if fn in path:
            raise ValueError(f"recursion through {fn}: stack not bounded")
        if fn in unbounded:
            raise ValueError(f"{fn}: dynamic stack, not bounded")
        if fn not in own:
            return leaf_budget
        if fn in stop:
            return own[fn]
        return own[fn] + max((worst(c, path | {fn}) for c in calls.get(fn, ())), default=0)

    return {r: worst(r, frozenset()) for r in roots}


def measure_stack(src: Path, step_sources: list) -> dict:
    """Compile step and guard for the Cortex-M4F (firmware flags) and add the budgets."""
    with tempfile.TemporaryDirectory() as tmp:
        cis = []
        for s in [*step_sources, "catchme_guard.c"]:
            o = Path(tmp) / (Path(s).stem + ".o")
            build.run([build.ARM_CC, *build.firmware_flags(), f"-I{src}", "-fcallgraph-info=su",
                       "-c", src / s, "-o", o], cwd=tmp)
            cis.append(o.with_suffix(".ci"))
        chains = callgraph_stack(cis, ("catchme_step", "catchme_reset", "catchme_guard", "catchme_guard_step_reset"),
                                 STACK_BUDGET["libm_leaf"])
    deepest = max(max(chains.values()), STACK_BUDGET["firmware_calls"])
    total = STACK_BUDGET["app_frames"] + deepest + STACK_BUDGET["context"]
    words = math.ceil(total * STACK_MARGIN / 4)
    return {"chains": chains, "budget": dict(STACK_BUDGET), "bytes": total, "margin": STACK_MARGIN,
            "words": words}


def measure_tof_stack(src: Path) -> dict:
    """The sensor task's stack: the ULD's and the frame assembler's call chains
    from the calls tofTask makes (arm-none-eabi-gcc -fcallgraph-info=su, the
    firmware's flags; the platform's i2cdev calls count the firmware budget),
    plus tofTask's own frame and the saved context, times the margin."""
    with tempfile.TemporaryDirectory() as tmp:
        cis = []
        for s in ("vl53l5cx_api.c", "catchme_tofset.c"):
            o = Path(tmp) / (Path(s).stem + ".o")
            build.run([build.ARM_CC, *build.firmware_flags(), f"-I{src}", "-fcallgraph-info=su",
                       "-c", src / s, "-o", o], cwd=tmp)
            cis.append(o.with_suffix(".ci"))
        roots = ("vl53l5cx_init", "vl53l5cx_set_i2c_address", "vl53l5cx_set_resolution",
                 "vl53l5cx_set_ranging_frequency_hz", "vl53l5cx_set_target_order", "vl53l5cx_set_ranging_mode",
                 "vl53l5cx_start_ranging", "vl53l5cx_check_data_ready", "vl53l5cx_get_ranging_data",
                 "catchme_tofasm_frame", "catchme_tofasm_poll", "catchme_tofasm_error", "catchme_tofasm_live")
        chains = callgraph_stack(cis, roots, STACK_BUDGET["firmware_calls"])
    total = STACK_BUDGET["tof_frames"] + max(chains.values()) + STACK_BUDGET["context"]
    return {"chains": chains, "bytes": total, "words": math.ceil(total * STACK_MARGIN / 4)}


MAKEFILE = """\
# catchme app (generated by catchme codegen app). Build: make -j2 ; flash: make cload
# CRAZYFLIE_BASE: a crazyflie-firmware checkout (override: make CRAZYFLIE_BASE=/path).
CRAZYFLIE_BASE ?= {base}
# CURDIR, not oot.mk's default $(PWD): also right under make -C and from a
# process that changed directory without updating PWD
OOT ?= $(CURDIR)
OOT_CONFIG := $(OOT)/app-config
include $(CRAZYFLIE_BASE)/tools/make/oot.mk
"""


def write_app(out: str | Path, backend: str = "thesis", settings: AppSettings | None = None,
              crazyflie_base: str = "../crazyflie-firmware", sensors: str = "none",
              uld_source: str | None = None, mpc=None) -> dict:
    """Write the app folder; return what was written (sources, stack figures).

    ``sensors="thesis-deck"`` adds the sensor task for the thesis's four
    VL53L5CX and fetches ST's ULD into ``src/`` at its pinned revision
    (:mod:`catchme.codegen.uld`, raises UldError when it cannot); ``"none"``
    leaves the frames to a sensor task of your own (catchme_frames.h).
    ``mpc``: the MPC back-end's ``MpcSettings`` (default ``MpcSettings()``).
    """
    from catchme.codegen import uld
    settings = settings or AppSettings()
    if sensors not in SENSORS:
        raise ValueError(f"sensors {sensors!r}: choose one of {', '.join(SENSORS)}")
    tof = sensors == "thesis-deck"
    out = Path(out)
    src = out / "src"
    src.mkdir(parents=True, exist_ok=True)
    step_sources = write_step(src, backend, mpc)
    for name in (*APP_SOURCES, *APP_HEADERS):
        shutil.copy(APP_DIR / name, src / name)
    fetched = None
    if tof:
        fetched = uld.fetch_uld(src, uld_source)
        for name in (*TOF_SOURCES, *TOF_HEADERS):
            shutil.copy(TOF_DIR / name, src / name)
    (src / "catchme_app_config.h").write_text(settings.header(backend, 0, tof))  # for the measurement
    if shutil.which(build.ARM_CC) is None:
        raise ToolchainMissing(f"{build.ARM_CC} not found: it measures the stack (and builds the firmware); "
                           "install the ARM toolchain (apt-get install gcc-arm-none-eabi)")
    stack = measure_stack(src, step_sources)
    tof_stack = measure_tof_stack(src) if tof else None
    (src / "catchme_app_config.h").write_text(
        settings.header(backend, stack["words"], tof, tof_stack["words"] if tof else 0))
    sources = [*step_sources, *APP_SOURCES, *((*TOF_SOURCES, *uld.SOURCES) if tof else ())]
    (src / "Kbuild").write_text("".join(f"obj-y += {Path(s).stem}.o\n" for s in sources))
    (out / "Kbuild").write_text("obj-y += src/\n")
    (out / "app-config").write_text(f"CONFIG_APP_ENABLE=y\nCONFIG_APP_PRIORITY=1\n"
                                    f"CONFIG_APP_STACKSIZE={stack['words']}\n")
    (out / "Makefile").write_text(MAKEFILE.format(base=crazyflie_base))
    ignore = "build/\n*.o\n.*.cmd\n*.ci\n*.su\n"  # Kbuild writes objects next to src
    if tof:  # ST's driver, fetched: not to be committed with the app
        ignore += "".join(f"src/{n}\n" for n in fetched["files"])
    (out / ".gitignore").write_text(ignore)
    return {"backend": backend, "sources": sources, "stack": stack, "sensors": sensors, "tof_stack": tof_stack,
            "uld": fetched}
