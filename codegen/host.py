"""ctypes binding of the generated solver built as a host shared library."""
from __future__ import annotations

import ctypes
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from catchme.codegen import build
from catchme.codegen.emit import SOLVER_SOURCES, SolverSpec, generate

_F = ctypes.POINTER(ctypes.c_float)
LIBRARY = "libcmqp.so"


#: host studies may run more iterations than the bound (``set_iters``); the
#: firmware's and the QEMU images' builds keep ``CMQP_MAX_ITERS = CMQP_ITERS``
HOST_MAX_ITERS = 100000


class CSolver:
    """The generated C solver, in process.

    Parameters
    ----------
    spec : SolverSpec or None
        Problem and settings to generate from; None binds the library already
        built in ``folder`` (see ``load``).
    folder : str or Path, optional
        Where to write the C and the library (a temporary directory if None).
    adm : Admm, optional
        Precomputed solver constants (skips rho tuning).
    """

    def __init__(self, spec: SolverSpec | None, folder=None, adm=None):
        self._tmp = None
        if folder is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="cmqp-")
            folder = self._tmp.name
        self.folder = Path(folder)
        self.spec = spec
        if spec is not None:
            self.meta = generate(spec, self.folder, adm)
            build.host_library(self.folder, list(SOLVER_SOURCES), self.folder / LIBRARY,
                               defines=(f"CMQP_MAX_ITERS={HOST_MAX_ITERS}",))
        else:
            self.meta = json.loads((self.folder / "cmqp.json").read_text())
        # A private copy per instance: the workspace is static, so two solvers
        # loaded from the same file would share one warm start.
        self._lib_tmp = tempfile.TemporaryDirectory(prefix="cmqp-lib-")
        lib = Path(self._lib_tmp.name) / LIBRARY
        shutil.copy(self.folder / LIBRARY, lib)
        self.lib = ctypes.CDLL(str(lib))
        self.lib.cmqp_solve.argtypes = [_F, _F, _F, _F]
        self.lib.cmqp_solve_params.argtypes = [_F, _F]
        self.lib.cmqp_last_violation.restype = ctypes.c_float
        self.lib.cmqp_last_dual_residual.restype = ctypes.c_float
        self.lib.cmqp_set_tol.argtypes = [ctypes.c_float]
        self.n, self.m, self.n_p = self.meta["n"], self.meta["m"], self.meta["n_p"]

    @classmethod
    def load(cls, folder) -> "CSolver":
        """Bind an already generated and built folder (``cmqp.json``, ``libcmqp.so``)."""
        return cls(None, folder)

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(_F)

    def _vec(self, v, size: int) -> np.ndarray:
        v = np.ascontiguousarray(v, dtype=np.float32).ravel()
        if v.size != size:
            raise ValueError(f"expected {size} values, got {v.size}")
        return v

    def solve(self, q, l, u) -> tuple[np.ndarray, int]:
        """Solve for (q, l, u); return (x, status)."""
        q, l, u = self._vec(q, self.n), self._vec(l, self.m), self._vec(u, self.m)
        x = np.zeros(self.n, dtype=np.float32)
        st = self.lib.cmqp_solve(self._ptr(q), self._ptr(l), self._ptr(u), self._ptr(x))
        return x.astype(float), int(st)

    def solve_params(self, params) -> tuple[np.ndarray, int]:
        """Solve from the problem's parameter vector; return (x, status)."""
        p = self._vec(params, self.n_p)
        x = np.zeros(self.n, dtype=np.float32)
        st = self.lib.cmqp_solve_params(self._ptr(p), self._ptr(x))
        return x.astype(float), int(st)

    def reset(self) -> None:
        """Cold-start the next solve."""
        self.lib.cmqp_reset()

    def set_iters(self, iters: int) -> None:
        """Set the fixed iteration count."""
        self.lib.cmqp_set_iters(int(iters))

    def set_tol(self, tol: float) -> None:
        """Set the early-termination tolerance (0: off)."""
        self.lib.cmqp_set_tol(float(tol))

    @property
    def last_iters(self) -> int:
        """Iterations the last solve ran."""
        return int(self.lib.cmqp_last_iters())

    @property
    def last_violation(self) -> float:
        """Worst row violation of the last solve's x."""
        return float(self.lib.cmqp_last_violation())

    @property
    def last_dual_residual(self) -> float:
        """Bound on the last solve's dual residual ``max |P x + q + A'y|``."""
        return float(self.lib.cmqp_last_dual_residual())
