"""The generated C solver behind ``MpcPolicy``'s solver interface.

``MpcPolicy(settings, solver=CSolverAdapter(settings))`` flies it: ``codegen``
depends on ``mpc``, not the reverse, so the caller builds the adapter and
passes it in (any object with ``solve(params) -> catchme.mpc.solver.SolveResult``
can be passed as ``solver``).
The C is generated from the policy's own ``MpcSettings`` and built once per
content key (settings, solver options, the generator's and the QP's
sources) into a cache directory, so the simulator flies the very code that
would fly.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from catchme.codegen.host import LIBRARY, CSolver

STATUS_FLAGS = {1: "input fixed", 2: "bounds crossed", 4: "not converged", 8: "reset",
                16: "not optimal", 32: "cold start"}
RESET, NOT_OPTIMAL = 8, 16
# Flags that make the solve a failure for the policy (it falls back): the
# iterates blew up, or the dual residual says x is far from the optimum.
FAILED = RESET | NOT_OPTIMAL


def cache_root() -> Path:
    """``$CATCHME_CODEGEN_CACHE``, else ``~/.cache/catchme/cmqp``."""
    env = os.environ.get("CATCHME_CODEGEN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "catchme" / "cmqp"


def _sources() -> list[Path]:
    import catchme.mpc as mpc
    here = Path(__file__).parent
    mp = Path(mpc.__file__).parent
    # the solver's own C (codegen/c/*), not the step's or the app's folders under it
    c_files = [f for f in (here / "c").glob("*") if f.is_file()]
    return sorted([*here.glob("*.py"), *c_files]) + [mp / "qp.py", mp / "model.py"]


def cache_key(settings, options: dict) -> str:
    """Hash of the settings, the solver options and the sources that shape the C."""
    h = hashlib.sha256(repr(settings).encode() + repr(sorted(options.items())).encode())
    for f in _sources():
        h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()[:16]


def build_cached(settings, iters: int | None = None, rho: float | None = None,
                 cache_dir=None) -> Path:
    """The folder of the generated and built solver for ``settings`` (built if missing).

    Built in a temporary sibling and renamed into place, so concurrent
    processes never see a half-written folder.
    """
    from catchme.codegen.emit import SolverSpec
    from catchme.codegen.mpc_source import mpc_problem

    opts = {"iters": iters, "rho": rho}
    root = Path(cache_dir) if cache_dir is not None else cache_root()
    folder = root / cache_key(settings, opts)
    if (folder / LIBRARY).exists() and (folder / "cmqp.json").exists():
        return folder
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=folder.name + ".", dir=root))
    try:
        spec = SolverSpec(mpc_problem(settings), **{k: v for k, v in opts.items() if v is not None})
        CSolver(spec, folder=tmp)
        try:
            tmp.rename(folder)
        except OSError:  # another process won the race: use theirs
            pass
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return folder


class CSolverAdapter:
    """``solve(params) -> SolveResult`` over the generated C (``cmqp_solve_params``).

    Parameters
    ----------
    settings : MpcSettings, optional
        The policy's settings; the C is generated from them.
    iters : int, optional
        Fixed iteration count (default: the generator's, ``SolverSpec.iters``).
    rho : float, optional
        ADMM step (default: the generator's).
    cache_dir : str or Path, optional
        Where builds are kept (default ``cache_root()``).

    Notes
    -----
    ``ok`` is False when the C reset its iterates (``CMQP_RESET``: they went
    non-finite), when its dual residual bound exceeds ``CMQP_DUAL_TOL``
    (``CMQP_NOT_OPTIMAL``: x may be far from the optimum) or when x is not
    finite; the policy then falls back, as on an OSQP failure. The other
    flags (input fixed, bounds crossed, not converged: a row violated by more
    than 1e-2) still give a usable, clamped command, as on the drone, and
    make the C's next call start cold; ``cold start`` is information. All are
    in ``status`` (``"solved"`` when none). ``iterations`` is the fixed count;
    the dual ``y`` is not exposed by the C API (NaN).
    """

    def __init__(self, settings=None, iters: int | None = None, rho: float | None = None, cache_dir=None):
        from catchme.mpc.qp import layout
        from catchme.mpc.settings import MpcSettings

        self.settings = settings or MpcSettings()
        self.folder = build_cached(self.settings, iters, rho, cache_dir)
        self.c = CSolver.load(self.folder)
        self.iters = int(self.c.meta["iters"])
        self.layout = layout(self.settings)

    def reset(self) -> None:
        """Cold-start the next solve."""
        self.c.reset()

    def set_iters(self, iters: int) -> None:
        self.iters = int(iters)
        self.c.set_iters(self.iters)

    def solve(self, p):
        from catchme.mpc.solver import SolveResult

        t0 = time.perf_counter()
        x, st = self.c.solve_params(np.asarray(p, dtype=float))
        ok = not st & FAILED and bool(np.all(np.isfinite(x)))
        status = "solved" if st == 0 else ", ".join(v for k, v in STATUS_FLAGS.items() if st & k)
        return SolveResult(x, np.full(self.layout.m, np.nan), status, ok, self.iters,
                           time.perf_counter() - t0)
