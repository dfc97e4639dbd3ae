"""Compiler invocations: host shared library, Cortex-M4F objects and images.

Every build uses warnings as errors and the float-only flags; ``check_no_double``
proves the linked ARM image calls no software double-precision helper.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

WARN = ["-Wall", "-Wextra", "-Werror", "-Wdouble-promotion"]
FLOAT = ["-fsingle-precision-constant", "-fno-math-errno"]
ARM = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
ARM_CC = "arm-none-eabi-gcc"
QEMU = "qemu-system-arm"


def have_arm() -> bool:
    """True when the ARM compiler and QEMU are on PATH."""
    return shutil.which(ARM_CC) is not None and shutil.which(QEMU) is not None


def run(cmd: list, cwd=None) -> str:
    """Run a command; raise with its output on failure."""
    p = subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True)
    if p.returncode:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n{p.stdout}{p.stderr}")
    return p.stdout + p.stderr


def host_library(folder: Path, sources: list, out: Path, opt: str = "-O2") -> Path:
    """``gcc -shared -fPIC`` the sources (paths relative to ``folder``)."""
    run(["gcc", opt, "-std=c99", *WARN, *FLOAT, "-shared", "-fPIC", "-o", out, *sources], cwd=folder)
    return out


def arm_image(folder: Path, sources: list, out: Path, ldscript: Path, opt: str = "-Os",
              includes: tuple = (), defines: tuple = ()) -> Path:
    """Compile and link a bare-metal image; ``-fstack-usage`` files land in ``folder``."""
    flags = [opt, "-std=c99", *WARN, *FLOAT, *ARM, "-ffunction-sections", "-fdata-sections",
             "-fstack-usage", *[f"-I{i}" for i in includes], *[f"-D{d}" for d in defines]]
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
