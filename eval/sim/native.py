"""The compiled cast of the ToF deck (tofcast.c), the compiled flight loop
(flightloop.c) and the shipped people's compiled steps (peoplestep.c),
built at run time.

:func:`library` compiles ``tofcast.c`` with the host C compiler into a shared
library kept in a user cache folder, keyed by the source's digest, the
compiler and its flags (``-O3 -ffp-contract=off``: no fused multiply-add, so
every product and sum rounds as numpy's do), and loads it with ctypes. The
frames it casts are the numpy path's to the last bit (tests/test_sim_native.py).

:func:`flight_library` builds ``flightloop.c`` the same way (its own
library, with ``-fno-builtin`` as well: libm's cos, sin and tan, as Python's
math calls them), the flight model's physics steps between two frames that
:func:`catchme.eval.sim.runner.run_episode` flies; the trajectory is the
Python steps' to the last bit (tests/test_sim_flight_native.py), and
:func:`flight_path` follows the same setting as the cast. :func:`people_library`
builds ``peoplestep.c`` with the flight loop's flags and loads it only where
its copy of CPython's ``math.hypot`` is this interpreter's
(catchme.eval.sim.people_native; tests/test_sim_people_native.py);
:func:`people_path` follows the same setting.

Which path runs (:func:`path`): ``CATCHME_SIM_NATIVE=0`` forces the numpy path,
``1`` requires the compiled one (an error when it cannot be built); unset,
the compiled path runs where a compiler works and the numpy path elsewhere.
The compiler is ``$CC`` if set, else ``cc`` or ``gcc``; the cache folder is
``$CATCHME_SIM_CACHE``, else ``$XDG_CACHE_HOME/catchme/sim``, else
``~/.cache/catchme/sim``.
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import re
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

from catchme.eval.errors import UserError

SOURCE = Path(__file__).with_name("tofcast.c")
FLAGS = ("-O3", "-ffp-contract=off", "-fno-fast-math", "-fno-math-errno", "-fPIC", "-shared", "-std=c99")
#: The flight model's loop (flightloop.c): the cast's flags, and libm's own
#: cos, sin and tan calls (no builtins: no sincos pairing), as Python's math.
FLIGHT_SOURCE = Path(__file__).with_name("flightloop.c")
FLIGHT_FLAGS = FLAGS + ("-fno-builtin",)
#: The shipped people's steps (peoplestep.c), built with the flight loop's flags.
PEOPLE_SOURCE = Path(__file__).with_name("peoplestep.c")
ENV = "CATCHME_SIM_NATIVE"
NATIVE, NUMPY, PYTHON = "native", "numpy", "python"
_D = ctypes.POINTER(ctypes.c_double)


class NativeUnavailable(UserError, RuntimeError):
    """The compiled cast cannot be built or loaded, or ``CATCHME_SIM_NATIVE``
    is not a setting (the reason in one line; a command prints it as such)."""


class Config(ctypes.Structure):
    """tofcast.c's ``tof_cfg``."""

    _fields_ = [(n, ctypes.c_int32) for n in ("n_sub", "lambert", "perpendicular", "has_ceiling",
                                               "n_walls", "n_tops", "n_static", "pad")] + \
               [(n, ctypes.c_double) for n in ("range_white", "min_range", "person_mix_min", "person_reflectance",
                                                "floor", "ceiling", "floor_reach", "ceiling_reach", "far")] + \
               [(n, ctypes.c_void_p) for n in ("axis_cos4", "fan_dirs", "seg", "px", "py", "ex", "ey", "ee",
                                                "wall_reach", "zlo", "zhi", "el", "inv_el", "tops", "top_cos", "top_sin",
                                                "top_radius", "refl", "t", "cosi", "dx", "dy", "dz", "win", "keep")]


def requested() -> str | None:
    """``CATCHME_SIM_NATIVE`` read: NATIVE (``1``), NUMPY (``0``) or None (unset: auto)."""
    v = os.environ.get(ENV, "").strip().lower()
    if v in ("", "auto"):
        return None
    if v in ("0", "no", "false", "off", "numpy"):
        return NUMPY
    if v in ("1", "yes", "true", "on", "native"):
        return NATIVE
    raise NativeUnavailable(f"{ENV}={v!r}: expected 0 (numpy), 1 (compiled) or unset (compiled where it builds)")


def compiler() -> list[str] | None:
    """The C compiler's command (``$CC``, else ``cc`` or ``gcc`` on PATH), or None."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        return shlex.split(cc)
    for name in ("cc", "gcc"):
        if shutil.which(name):
            return [name]
    return None


def cache_root() -> Path:
    """Where the built libraries are kept (see module docstring)."""
    env = os.environ.get("CATCHME_SIM_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "catchme" / "sim"


def local_headers(source: Path) -> list[Path]:
    """The headers ``source`` includes from its own folder (``#include "x.h"``)."""
    text = Path(source).read_text()
    return [Path(source).with_name(m) for m in re.findall(r'^\s*#\s*include\s+"([^"]+)"', text, re.M)]


def digest(cc: list[str], source: Path | None = None, flags: tuple | None = None) -> str:
    """The key of a build: the source's bytes and its local headers', the
    compiler and its flags (``SOURCE`` and ``FLAGS`` unless given)."""
    h = hashlib.sha256(Path(source or SOURCE).read_bytes())
    for header in local_headers(Path(source or SOURCE)):
        h.update(header.read_bytes())
    h.update("\0".join([*cc, *(FLAGS if flags is None else flags)]).encode())
    return h.hexdigest()[:16]


def build(cc: list[str], folder: Path | None = None, source: Path | None = None,
          flags: tuple | None = None) -> Path:
    """The shared library of ``source`` (``SOURCE`` unless given) for ``cc``,
    built once per :func:`digest` (renamed into place)."""
    source = Path(source or SOURCE)
    flags = FLAGS if flags is None else flags
    stem = source.stem
    out = Path(folder or cache_root()) / f"{stem}-{digest(cc, source, flags)}.so"
    if out.is_file():
        return out
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f"{stem}-", suffix=".so", dir=out.parent)
    except OSError as e:
        raise NativeUnavailable(f"the build cache {out.parent}: {e.strerror or e}") from None
    os.close(fd)
    try:
        try:
            p = subprocess.run([*cc, *flags, "-o", tmp, str(source), "-lm"], capture_output=True, text=True,
                               timeout=120)
        except (OSError, subprocess.SubprocessError) as e:
            raise NativeUnavailable(f"{' '.join(cc)}: {e}") from None
        if p.returncode:
            lines = [x for x in (p.stderr or p.stdout).strip().splitlines() if x.strip()]
            err = [x for x in lines if "error" in x] or lines
            raise NativeUnavailable(f"{' '.join(cc)} failed on {source.name}: {err[0] if err else p.returncode}")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


@functools.lru_cache(maxsize=None)
def _load(cc: tuple, folder: str | None):
    lib = ctypes.CDLL(str(build(list(cc), Path(folder) if folder else None)))
    if lib.tof_version() != 4:
        raise NativeUnavailable("tofcast library of another version")
    f = lib.tof_frame
    f.restype = ctypes.c_int
    f.argtypes = [ctypes.POINTER(Config)] + [ctypes.c_void_p] * 4 + [ctypes.c_int32] * 2 + \
                 [ctypes.c_void_p, ctypes.c_int32] + [ctypes.c_void_p] * 3
    lib.tof_pose.restype = None
    lib.tof_pose.argtypes = [ctypes.c_double] * 9 + [ctypes.c_void_p, ctypes.c_int32] + [ctypes.c_void_p] * 4
    lib.tof_noise_arg.restype = None
    lib.tof_noise_arg.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int32]
    lib.tof_noise.restype = None
    lib.tof_noise.argtypes = [ctypes.c_void_p] * 8 + [ctypes.c_int32]
    return lib


def library():
    """The loaded library; raises :class:`NativeUnavailable` (one line) when it cannot be built."""
    cc = compiler()
    if cc is None:
        raise NativeUnavailable("no C compiler (set CC, or put cc or gcc on PATH)")
    folder = os.environ.get("CATCHME_SIM_CACHE")
    try:
        return _load(tuple(cc), folder)
    except OSError as e:
        raise NativeUnavailable(f"loading the built tofcast library: {e}") from None


class FlightParams(ctypes.Structure):
    """flightloop.c's ``fl_params``."""

    _fields_ = [(n, ctypes.c_double) for n in (
        "dt", "watchdog_level", "watchdog_stop", "ilim", "kp", "ki", "tilt_max", "deg_to_rad", "k_att", "g",
        "drag", "tau_yaw", "yaw_rate_max", "dr", "drift_a", "drift_q", "drone_radius")] + \
        [("drifting", ctypes.c_int32), ("n_walls", ctypes.c_int32)] + \
        [(n, ctypes.c_void_p) for n in ("st", "bxy", "xi", "walls", "pose", "vel", "flags")]


@functools.lru_cache(maxsize=None)
def _load_flight(cc: tuple, folder: str | None, source: str, flags: tuple):
    lib = ctypes.CDLL(str(build(list(cc), Path(folder) if folder else None, Path(source), flags)))
    if lib.fl_version() != 2:
        raise NativeUnavailable("flightloop library of another version")
    f = lib.fl_run
    f.restype = None
    f.argtypes = [ctypes.POINTER(FlightParams)] + [ctypes.c_int32] * 3 + [ctypes.c_double] * 3
    return lib


def _built(load, source: Path, flags: tuple):
    """``load(cc, cache, source, flags)``'s library for this host's compiler;
    :class:`NativeUnavailable` (one line) when there is none or it fails."""
    cc = compiler()
    if cc is None:
        raise NativeUnavailable("no C compiler (set CC, or put cc or gcc on PATH)")
    try:
        return load(tuple(cc), os.environ.get("CATCHME_SIM_CACHE"), str(source), flags)
    except OSError as e:
        raise NativeUnavailable(f"loading the built {Path(source).stem} library: {e}") from None


def flight_library():
    """The loaded flight loop (flightloop.c); raises :class:`NativeUnavailable`
    (one line) when it cannot be built."""
    return _built(_load_flight, FLIGHT_SOURCE, FLIGHT_FLAGS)


class Person(ctypes.Structure):
    """peoplestep.c's ``pp_person``."""

    _fields_ = [(n, ctypes.c_double) for n in (
        "x", "y", "heading", "speed", "gait_x", "gait_y", "gait_phase", "clear_x", "clear_y", "clear",
        "radius", "height", "accel", "turn_rate", "reaction", "torso_radius", "hip", "knee", "leg_radius",
        "leg_apart", "arm_radius", "arm_apart", "arm_low", "shoulder", "arm_swing", "step_length",
        "mean", "peak", "period", "t_start", "next_draw", "v", "wp_x", "wp_y", "replan_at", "commit_distance",
        "standoff", "commit_heading", "commit_until", "reach_lo", "reach_hi", "reach", "approach", "capture",
        "target_x", "target_y", "dir", "ramp_time", "brake", "stop_offset", "aim_until",
        "cx", "cy", "circle_r", "sense", "mean_rev", "next_rev", "wander_sd", "tau", "r_aim", "t_aim")] + \
        [(n, ctypes.c_int32) for n in ("kind", "walker", "has_wp", "approaching", "passes", "circles", "has_planner",
                                        "h_cap", "h_head", "h_len", "through", "follow", "n_exp", "i_exp", "n_norm",
                                        "i_norm")] + \
        [(n, ctypes.c_void_p) for n in ("ht", "hx", "hy", "exps", "norms")]


UNIFORM = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_int32, ctypes.c_double, ctypes.c_double)
WAYPOINT = ctypes.CFUNCTYPE(ctypes.c_int32, ctypes.c_int32, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                            ctypes.c_double, _D)


class PeopleParams(ctypes.Structure):
    """peoplestep.c's ``pp_params``."""

    _fields_ = [(n, ctypes.c_double) for n in ("dt", "min_sep", "crash_x", "crash_y")] + \
        [(n, ctypes.c_int32) for n in ("n_people", "n_walls", "n_parts", "stop_on_crash", "outcome", "crashed",
                                        "crash_step", "error")] + \
        [("walls", ctypes.c_void_p), ("people", ctypes.POINTER(Person)), ("uniform", UNIFORM),
         ("waypoint", WAYPOINT), ("ppl", ctypes.c_void_p), ("parts", ctypes.c_void_p), ("cap_steps", ctypes.c_void_p)]


def _hypot_agrees(lib) -> bool:
    """Whether peoplestep.c's hypot is this interpreter's ``math.hypot`` on a
    fixed set of pairs (other Pythons compute it otherwise): room-sized
    differences, magnitudes from 1e-300 to 1e300, zeros, signs."""
    import math

    import numpy as np

    rng = np.random.default_rng(20261224)
    n = 4096
    a = np.concatenate([rng.uniform(-8, 8, n), rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n),
                        [0.0, -0.0, 3.0, 0.0, 1e-300, -2.5]])
    b = np.concatenate([rng.uniform(-8, 8, n), rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n),
                        [0.0, 4.0, -0.0, -0.0, 1e300, 2.5]])
    out = np.empty_like(a)
    lib.pp_hypot(a.ctypes.data, b.ctypes.data, out.ctypes.data, len(a))
    ref = np.array([math.hypot(x, y) for x, y in zip(a.tolist(), b.tolist())])
    return bool((out.view(np.int64) == ref.view(np.int64)).all())


def _dot_agrees(lib) -> bool:
    """Whether peoplestep.c's two-term dot product is numpy's ``np.dot`` of two
    2-vectors here (a BLAS may fuse its multiply-adds): the walkers'
    distance to their stop point. False: walkers step in Python."""
    import math

    import numpy as np

    rng = np.random.default_rng(20261224)
    n = 512
    a0, a1, h = rng.uniform(-10, 10, n), rng.uniform(-10, 10, n), rng.uniform(-4, 4, n)
    out = np.empty(n)
    lib.pp_dot(a0.ctypes.data, a1.ctypes.data, h.ctypes.data, out.ctypes.data, n)
    ref = [float(np.dot(np.array([x, y]), (math.cos(t), math.sin(t)))) for x, y, t in zip(a0, a1, h)]
    return bool((out.view(np.int64) == np.array(ref).view(np.int64)).all())


@functools.lru_cache(maxsize=None)
def _load_people(cc: tuple, folder: str | None, source: str, flags: tuple):
    lib = ctypes.CDLL(str(build(list(cc), Path(folder) if folder else None, Path(source), flags)))
    if lib.pp_version() != 2:
        raise NativeUnavailable("peoplestep library of another version")
    lib.pp_hypot.restype = None
    lib.pp_hypot.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_int32]
    if not _hypot_agrees(lib):
        raise NativeUnavailable("peoplestep.c's hypot is not this Python's math.hypot")
    lib.pp_dot.restype = None
    lib.pp_dot.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int32]
    lib.dot_agrees = _dot_agrees(lib)
    lib.pp_parts.restype = None
    lib.pp_parts.argtypes = [ctypes.POINTER(PeopleParams), ctypes.c_void_p]
    lib.pp_run.restype = ctypes.c_int32
    lib.pp_run.argtypes = [ctypes.POINTER(PeopleParams), ctypes.c_int32, ctypes.c_int32] + [ctypes.c_void_p] * 4
    return lib


def people_library():
    """The loaded people's steps (peoplestep.c); raises :class:`NativeUnavailable`
    (one line) when it cannot be built, or when its hypot is not this
    interpreter's ``math.hypot``."""
    return _built(_load_people, PEOPLE_SOURCE, FLIGHT_FLAGS)


def _which(load, native: str, other: str) -> str:
    """``native`` where ``load()`` loads its library and the setting allows
    it, else ``other``; the setting ``1`` (NATIVE) makes a failure an error."""
    want = requested()
    if want == NUMPY:
        return other
    try:
        load()
    except NativeUnavailable:
        if want == NATIVE:
            raise
        return other
    return native


def flight_path() -> str:
    """The flight loop that runs here: NATIVE (flightloop.c) or PYTHON (the
    steps of :mod:`catchme.eval.sim.flight`, the reference); the same setting
    as the cast's (see module docstring)."""
    return _which(flight_library, NATIVE, PYTHON)


def people_path() -> str:
    """Where the shipped people step: NATIVE (peoplestep.c) or PYTHON (the
    reference); the same setting as the cast's (see module docstring), and
    PYTHON where this interpreter's ``math.hypot`` is not the library's."""
    return _which(people_library, NATIVE, PYTHON)


def path() -> str:
    """The cast that runs here: NATIVE or NUMPY (see module docstring)."""
    return _which(library, NATIVE, NUMPY)


def describe() -> dict:
    """What the rows of a run depend on in the cast: the path and, for the
    compiled one, the source's digest, the compiler and its flags."""
    p = path()
    if p == NUMPY:
        return {"path": NUMPY}
    cc = compiler()
    return {"path": NATIVE, "source": hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16],
            "compiler": " ".join(cc), "flags": " ".join(FLAGS)}
