"""Compiler invocations: host shared library, Cortex-M4F objects and images.

The solver's own C is built with the Crazyflie firmware's flag set
(``firmware_flags``: its -Os -Werror -Wdouble-promotion -std=gnu11 and its
``W=1`` warnings) and nothing else, on the host gcc and arm-none-eabi-gcc;
``check_no_double`` proves the linked ARM image calls no software
double-precision helper.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

WARN = ["-Wall", "-Wextra", "-Werror", "-Wdouble-promotion"]
# For code that is not ours (OSQP's generated peer): its unsuffixed literals
# would otherwise be software double on the M4F.
FLOAT = ["-fsingle-precision-constant", "-fno-math-errno"]
ARM = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
ARM_CC = "arm-none-eabi-gcc"
QEMU = "qemu-system-arm"

# The Crazyflie firmware's C flags for the cf2 platform, release build (no
# CONFIG_DEBUG), W=1: bitcraze/crazyflie-firmware at 2a18fc29 (docs/codegen.md
# cites file and line). ``cc-option`` flags gcc 12 rejects are left out as
# Kbuild's cc-option drops them (--param=allow-store-data-races=0) and so are
# clang-only ones.
FIRMWARE_KBUILD = [  # tools/kbuild/Makefile.kbuild: 280-285, 448-523
    "-D__firmware__", "-fno-exceptions", "-DCRAZYFLIE_FW",
    "-Wall", "-Wmissing-braces", "-fno-strict-aliasing", "-ffunction-sections", "-fdata-sections",
    "-Wdouble-promotion", "-std=gnu11", "-fno-delete-null-pointer-checks",
    "-Wno-unused-but-set-variable", "-Wno-unused-const-variable", "-fomit-frame-pointer",
    "-fno-var-tracking-assignments", "-Wno-pointer-sign", "-fno-strict-overflow", "-fconserve-stack",
    "-Werror=implicit-int", "-Werror=date-time"]
FIRMWARE_W1 = [  # scripts/Makefile.extrawarn: 20-29 (make W=1)
    "-Wextra", "-Wunused", "-Wno-unused-parameter", "-Wmissing-declarations",
    "-Wmissing-format-attribute", "-Wmissing-prototypes", "-Wold-style-definition",
    "-Wmissing-include-dirs", "-Wunused-but-set-variable", "-Wunused-const-variable",
    "-Wno-missing-field-initializers", "-Wno-sign-compare"]
FIRMWARE_ARCH = [  # Makefile: 28-32 (ARCH_CFLAGS), 123 (-Os -Werror)
    "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-g3",
    "-fno-math-errno", "-DARM_MATH_CM4", "-D__FPU_PRESENT=1", "-mfp16-format=ieee",
    "-Wno-array-bounds", "-Wno-stringop-overread", "-Wno-stringop-overflow",
    "-DSTM32F4XX", "-DSTM32F40_41xxx", "-DHSE_VALUE=8000000", "-DUSE_STDPERIPH_DRIVER",
    "-Os", "-Werror"]
_ARM_ONLY = {"-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-mfp16-format=ieee"}


def firmware_flags(opt: str = "-Os", arm: bool = True) -> list:
    """The firmware's flag set, in its order (ARCH_CFLAGS last, as Kbuild appends them).

    ``opt`` replaces its ``-Os`` (the bench's -O2 figures); ``arm=False``
    drops the Cortex-M4F target flags for the host gcc.
    """
    arch = [opt if f == "-Os" else f for f in FIRMWARE_ARCH if arm or f not in _ARM_ONLY]
    return [*FIRMWARE_KBUILD, *FIRMWARE_W1, *arch]


def have_arm() -> bool:
    """True when the ARM compiler and QEMU are on PATH."""
    return shutil.which(ARM_CC) is not None and shutil.which(QEMU) is not None


def run(cmd: list, cwd=None) -> str:
    """Run a command; raise with its output on failure."""
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout}{p.stderr}")
    return p.stdout + p.stderr


def host_library(folder: Path, sources: list, out: Path, opt: str = "-O2", defines: tuple = ()) -> Path:
    """``gcc -shared -fPIC`` the sources (paths relative to ``folder``), firmware flags."""
    run(["gcc", *firmware_flags(opt, arm=False), *[f"-D{d}" for d in defines], "-shared", "-fPIC", "-o", out,
         *sources], cwd=folder)
    return out


def arm_image(folder: Path, sources: list, out: Path, ldscript: Path, opt: str = "-Os",
              includes: tuple = (), defines: tuple = ()) -> Path:
    """Compile (firmware flags) and link a bare-metal image; ``-fstack-usage``
    files land in ``folder``."""
    flags = [*firmware_flags(opt), "-fstack-usage", *[f"-I{i}" for i in includes], *[f"-D{d}" for d in defines]]
    run([ARM_CC, *flags, "-nostartfiles", "-T", ldscript, "-Wl,--gc-sections",
         "-Wl,-Map," + str(out.with_suffix(".map")), "-o", out, *sources, "-lm"], cwd=folder)
    return out


def check_no_double(elf: Path) -> list:
    """Software double-precision helpers (``__aeabi_d*``) linked into ``elf``."""
    syms = run(["arm-none-eabi-nm", elf]).split()
    return sorted({s for s in syms if s.startswith("__aeabi_d") or s in ("__adddf3", "__muldf3")})


def size(elf: Path) -> dict:
    """text, data and bss of ``elf`` (``arm-none-eabi-size``): flash = text + data."""
    t, d, b = (int(v) for v in run(["arm-none-eabi-size", elf]).splitlines()[1].split()[:3])
    return {"text": t, "data": d, "bss": b, "flash": t + d, "ram": d + b}


def stack_usage(folder: Path, functions: tuple) -> dict:
    """Bytes of stack per function from the ``.su`` files (static frames)."""
    out = {}
    for su in folder.glob("*.su"):
        for line in su.read_text().splitlines():
            m = re.match(r"\S+:\d+:\d+:(\S+)\s+(\d+)\s+(\w+)", line)
            if m and m.group(1).split(".")[0] in functions:
                out[m.group(1).split(".")[0]] = max(out.get(m.group(1).split(".")[0], 0), int(m.group(2)))
    return out
