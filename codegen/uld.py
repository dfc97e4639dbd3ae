"""ST's VL53L5CX ULD driver, fetched at build time at a pinned revision.

The ULD (``vl53l5cx_api.c`` and its headers) is ST's, under ST's BSD-3-Clause
licence; it is never committed here. :func:`fetch_uld` takes it from ST's
upstream repository (``STMicroelectronics/x-cube-tof1``, where ST publishes
the ULD as ``Drivers/BSP/Components/vl53l5cx``) at the pinned commit
:data:`ULD_REV` (X-CUBE-TOF1 3.4.2, ULD ``VL53L5CX_2.0.0``) and checks every
file's SHA-256, the licence's included: a changed licence or file stops the
build. ``CATCHME_ULD_SOURCE`` (or ``source=``) points at another clone or
mirror of the same repository (the commit must be in it).

The platform layer the ULD includes (``platform.h``: I2C on the firmware's
deck bus) is catchme's own (``codegen/c/tof``).
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

ULD_REPO = "https://github.com/STMicroelectronics/x-cube-tof1.git"
ULD_REV = "9d721708c394de16aaee9d1579e1f79f2a1e085a"
ULD_DIR = "Drivers/BSP/Components/vl53l5cx"
ULD_VERSION = "VL53L5CX_2.0.0"
#: file (relative to ULD_DIR) -> SHA-256 at ULD_REV; LICENSE.md is ST's BSD-3-Clause text
ULD_FILES = {
    "modules/vl53l5cx_api.c": "2d1624d01a04d71c555e0662924a0eee81c08313b78cee0fa4f6f845429b070b",
    "modules/vl53l5cx_api.h": "19fb889a7b617235966f660617c54b196c47159223b5ef6184ca534f2c84a444",
    "modules/vl53l5cx_buffers.h": "073a4f1034d4bb31ac61443e26d4401f3ce8e6fc0cffcac2c83155d1439dd07c",
    "LICENSE.md": "56f87432a0d96c233fec5a5782221e2a8b67d81d907e4ec0bea67e459e8bb70b",
}
LICENSE_NAME = "BSD-3-Clause"
SOURCES = ("vl53l5cx_api.c",)


class UldError(RuntimeError):
    """The ULD could not be fetched, or is not the pinned one."""


def _git(args: list, cwd) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True)


def fetch_uld(dest: str | Path, source: str | None = None) -> dict:
    """Fetch the pinned ULD into ``dest`` (``vl53l5cx_api.[ch]``,
    ``vl53l5cx_buffers.h``, ``LICENSE-VL53L5CX-ULD.md``); return what was fetched.

    Raises UldError (one line) when the source cannot be reached, lacks the
    commit, or a file's hash differs from the pinned one.
    """
    source = source or os.environ.get("CATCHME_ULD_SOURCE") or ULD_REPO
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="catchme-uld-") as tmp:
        for args in (["init", "-q"], ["remote", "add", "origin", str(source)]):
            _git(args, tmp)
        p = _git(["fetch", "-q", "--depth", "1", "--filter=blob:none", "origin", ULD_REV], tmp)
        if p.returncode:
            raise UldError(f"cannot fetch the VL53L5CX ULD at {ULD_REV[:12]} from {source}: "
                           f"{p.stderr.decode(errors='replace').strip().splitlines()[-1:]}; "
                           "set CATCHME_ULD_SOURCE to a clone of STMicroelectronics/x-cube-tof1")
        got = {}
        for rel, want in ULD_FILES.items():
            p = _git(["show", f"{ULD_REV}:{ULD_DIR}/{rel}"], tmp)
            if p.returncode:
                raise UldError(f"{ULD_DIR}/{rel} is not in {source} at {ULD_REV[:12]}")
            sha = hashlib.sha256(p.stdout).hexdigest()
            if sha != want:
                what = "licence" if rel == "LICENSE.md" else "file"
                raise UldError(f"the ULD's {what} {rel} differs from the pinned one (sha256 {sha[:12]}, "
                               f"pinned {want[:12]}): not used")
            name = "LICENSE-VL53L5CX-ULD.md" if rel == "LICENSE.md" else Path(rel).name
            (dest / name).write_bytes(p.stdout)
            got[name] = sha
    return {"source": str(source), "rev": ULD_REV, "version": ULD_VERSION, "licence": LICENSE_NAME,
            "files": got}
