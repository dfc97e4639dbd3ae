"""The peer: OSQP's own embedded code generation for the identical QP.

``problem.codegen(folder, parameters='vectors', use_float=True, ...)`` with
OSQP's default settings (eps 1e-3, warm start on, termination check every
25 iterations, at most 4000 iterations), built for the same target with the
same flags (warnings not fatal: it is not our code) and counted the same way.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import osqp
import scipy.sparse as sp

from catchme.codegen import build, target


def generate(P: np.ndarray, A: np.ndarray, q, l, u, folder: Path) -> Path:
    """Write OSQP's generated code for (P, A) into ``folder``."""
    prob = osqp.OSQP()
    c = np.ascontiguousarray
    prob.setup(sp.csc_matrix(np.triu(P)), c(q, dtype=float), sp.csc_matrix(A), c(l, dtype=float),
               c(u, dtype=float), verbose=False)
    prob.codegen(str(folder), parameters="vectors", use_float=True, printing_enable=False,
                 profiling_enable=False, interrupt_enable=False, force_rewrite=True)
    return folder


def build_image(folder: Path, opt: str = "-Os") -> Path:
    """Link OSQP's code with the test harness (``instances.h`` in ``folder``)."""
    harness = target.copy_harness(folder, "adapter_osqp.c")
    srcs = [str(p.relative_to(folder)) for p in sorted((folder / "src").glob("*.c"))] + ["workspace.c"]
    flags = [opt, "-std=c99", "-Wall", *build.FLOAT, *build.ARM, "-ffunction-sections", "-fdata-sections",
             "-fstack-usage", "-I.", "-Iinc/public", "-Iinc/private", "-DOSQP_N=INST_N",
             "-include", "instances.h"]
    elf = folder / "app.elf"
    build.run([build.ARM_CC, *flags, "-nostartfiles", "-T", "link.ld", "-Wl,--gc-sections",
               "-o", elf, *srcs, *harness, "-lm"], cwd=folder)
    return elf
