"""Loader for the real single-sensor VL53L5CX flight recordings.

The recordings (ETH-PBL Matrix_ToF_Drones "Flight DataSet", GPL v3) live
outside the repository, in ``<repo>/../shared/data/matrix-tof-flights`` or the
folder named by the ``CATCHME_DATA`` environment variable. They are read in
place and never copied. One forward sensor at 15 Hz, onboard state estimates
and, in most runs, Vicon poses. See ``docs/recordings.md`` for the evidence
behind the zone-order mapping (``DRIVER_TO_CANONICAL``).
"""
from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchme.eval.data import shared_root
from catchme.policy.frames import N_COLS, N_ROWS

N_ZONES = N_ROWS * N_COLS
BLOCK = N_ZONES + 1  # one `timestamp_ms,0,0` line, then 64 zone lines
VALID_STATUS = (5, 9)
GROUPS = ("Approach", "Rotate", "Object")
STATE_COLUMNS = ("timeStamp",) + tuple(f"stateEstimate.{c}" for c in ("x", "y", "z", "vx", "vy", "vz"))
ATTITUDE_COLUMNS = ("timeStamp",) + tuple(f"stateEstimate.{c}" for c in ("roll", "pitch", "yaw"))

# Driver zone index -> canonical (row, col) of catchme.policy.frames (row 0 top,
# column 0 leftmost seen from the drone looking out). Established from the
# data in docs/recordings.md (catchme recordings check): driver index k
# lies in driver row k // 8 and driver column k % 8; the floor shows in the
# high driver rows and a panel left of the heading in the low driver
# columns, so the driver order already is the canonical one (no flip).
DRIVER_FLIP_ROWS = False
DRIVER_FLIP_COLS = False


def _canonical_index(flip_rows: bool, flip_cols: bool) -> np.ndarray:
    """Permutation ``p`` with ``canonical.flat[i] = driver[p[i]]``."""
    idx = np.arange(N_ZONES).reshape(N_ROWS, N_COLS)
    if flip_rows:
        idx = idx[::-1, :]
    if flip_cols:
        idx = idx[:, ::-1]
    return idx.ravel()


#: Flat driver index feeding each canonical zone: ``frames[n].flat[i] =
#: driver_zones[n, DRIVER_TO_CANONICAL[i]]``.
DRIVER_TO_CANONICAL = _canonical_index(DRIVER_FLIP_ROWS, DRIVER_FLIP_COLS)


def to_canonical(driver_zones, flip_rows: bool = DRIVER_FLIP_ROWS,
                 flip_cols: bool = DRIVER_FLIP_COLS) -> np.ndarray:
    """Re-order zones from driver order into canonical (…, 8, 8) frames.

    Parameters
    ----------
    driver_zones : array_like
        Shape (..., 64), zones in the order the driver returns them.
    flip_rows, flip_cols : bool
        The mapping; the defaults are the one found in the data.

    Returns
    -------
    numpy.ndarray
        Shape (..., 8, 8) in the orientation of ``catchme.policy.frames``.
    """
    z = np.asarray(driver_zones)
    perm = _canonical_index(flip_rows, flip_cols)
    return z[..., perm].reshape(*z.shape[:-1], N_ROWS, N_COLS)


def _freeze(*arrays):
    for a in arrays:
        a.setflags(write=False)


@dataclass(frozen=True, eq=False)
class OnboardState:
    """Onboard state estimate (``state_Crazyflie_group00.csv``).

    Attributes
    ----------
    t : numpy.ndarray
        Times (s), shape (K,).
    x, y, z : numpy.ndarray
        Position estimate (m), shape (K,). Drifts: trust Vicon instead.
    vx, vy, vz : numpy.ndarray
        Velocity estimate (m/s), shape (K,).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    vz: np.ndarray


@dataclass(frozen=True, eq=False)
class Attitude:
    """Onboard attitude estimate (``state_Crazyflie_group01.csv``).

    Attributes
    ----------
    t : numpy.ndarray
        Times (s), shape (K,).
    roll, pitch, yaw : numpy.ndarray
        Angles (rad; the file holds degrees), shape (K,), yaw wrapped.
    """

    t: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray


@dataclass(frozen=True, eq=False)
class Track:
    """One Vicon body.

    Attributes
    ----------
    t : numpy.ndarray
        Times (s), shape (M,).
    pos : numpy.ndarray
        Positions (m), shape (M, 3).
    quat : numpy.ndarray
        Orientation quaternions (w, x, y, z), shape (M, 4).
    """

    t: np.ndarray
    pos: np.ndarray
    quat: np.ndarray


@dataclass(frozen=True, eq=False)
class Recording:
    """One flight of the recording set; every array is read-only.

    Attributes
    ----------
    name : str
        Run name, e.g. ``"A0"``.
    t : numpy.ndarray
        Frame times (s), shape (N,), strictly increasing: frames the logger
        stamped late (equal stamps) are spread back into the gap before them.
    frames : numpy.ndarray
        Ranges (m), shape (N, 8, 8), canonical orientation
        (``catchme.policy.frames``), NaN where the zone status is not 5 or 9.
    raw_status : numpy.ndarray
        Zone status codes in driver order, shape (N, 64), int.
    state : OnboardState
        Onboard position/velocity estimate.
    attitude : Attitude
        Onboard roll/pitch/yaw (rad).
    vicon : dict of str to Track, or None
        Vicon bodies by name (``"Drone"``, ``"Surface"``); None when the run
        has no Vicon data.
    """

    name: str
    t: np.ndarray
    frames: np.ndarray
    raw_status: np.ndarray
    state: OnboardState
    attitude: Attitude
    vicon: dict[str, Track] | None

    @property
    def duration(self) -> float:
        """Span of the frame times (s)."""
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def yaw_at(self, times) -> np.ndarray:
        """Onboard yaw (rad) interpolated at ``times`` (s).

        The yaw is unwrapped before interpolation so that a crossing of
        +-pi does not pass through zero; the result is unwrapped too.

        Parameters
        ----------
        times : array_like
            Query times (s); clamped to the log's span.

        Returns
        -------
        numpy.ndarray
            Yaw (rad), same shape as ``times``.
        """
        a = self.attitude
        return np.interp(times, a.t, np.unwrap(a.yaw))


def data_root() -> Path | None:
    """The recordings folder, or None when it is absent.

    ``$CATCHME_DATA`` if set, else ``$CATCHME_SHARED/data/matrix-tof-flights``,
    else ``<repo root>/../shared/data/matrix-tof-flights``.
    """
    env = os.environ.get("CATCHME_DATA")
    root = Path(env) if env else shared_root() / "data" / "matrix-tof-flights"
    return root if root.is_dir() else None


def _root(root) -> Path:
    r = Path(root) if root is not None else data_root()
    if r is None or not r.is_dir():
        raise FileNotFoundError("recordings folder not found (set CATCHME_DATA)")
    return r


def _run_key(name: str):
    return (GROUPS.index(_group_of(name)), int(name[1:]))


def _group_of(name: str) -> str:
    for g in GROUPS:
        if g[0] == name[:1]:
            return g
    raise ValueError(f"unknown run name {name!r}")


def list_runs(root=None) -> list[str]:
    """Names of the runs present, ordered Approach, Rotate, Object, by number.

    Parameters
    ----------
    root : path-like, optional
        Recordings folder; default ``data_root()``.

    Returns
    -------
    list of str
        E.g. ``["A0", ..., "R1", "O0", ..., "O19"]``.
    """
    r = _root(root)
    names = [d.name for g in GROUPS if (r / g).is_dir() for d in (r / g).iterdir()
             if (d / "state_ToF.csv").is_file() and d.name[1:].isdigit()]
    return sorted(names, key=_run_key)


def run_table(root=None) -> dict[str, dict[str, str]]:
    """The recorder's own run list, ``runs.csv`` of the folder, by run name.

    Parameters
    ----------
    root : path-like, optional
        Recordings folder; default ``data_root()``.

    Returns
    -------
    dict of str to dict
        Run name -> the row's other columns (``group``, ``description``,
        ``vicon``); empty when the folder has no ``runs.csv``. Runs listed
        there need not be present (``list_runs`` says which are).
    """
    path = _root(root) / "runs.csv"
    if not path.is_file():
        return {}
    with open(path, newline="") as fh:
        return {row["run"]: {k: v for k, v in row.items() if k != "run"}
                for row in csv.DictReader(fh) if row.get("run")}


def _read_table(path: Path, ncols: int, header: bool = True) -> list[list[str]]:
    with open(path, newline="") as fh:
        rows = [(i, r) for i, r in enumerate(csv.reader(fh), 1) if r]
    if header:
        rows = rows[1:]
    for i, r in rows:
        if len(r) != ncols:
            raise ValueError(f"{path}, line {i}: expected {ncols} fields, got {len(r)}")
    return rows


def _floats(path: Path, rows, cols=slice(None)) -> np.ndarray:
    out = np.empty((len(rows), len(rows[0][1][cols]) if rows else 0))
    for n, (i, r) in enumerate(rows):
        try:
            out[n] = [float(v) for v in r[cols]]
        except ValueError:
            raise ValueError(f"{path}, line {i}: not a number in {r!r}") from None
    return out


def read_tof(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parse a ``state_ToF.csv``.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    t : numpy.ndarray
        Frame times (s), shape (N,), re-spaced where stamps repeat.
    distance_mm : numpy.ndarray
        Driver-order distances (mm), shape (N, 64), int.
    status : numpy.ndarray
        Driver-order status codes, shape (N, 64), int.

    Raises
    ------
    ValueError
        On a non-integer field, a wrong field count, a block header that is
        not ``timestamp,0,0``, a header where a zone line belongs (a zone
        line missing) or a timestamp that goes backwards; the message
        names the file and line. A truncated last block is dropped.
    """
    path = Path(path)
    with open(path) as fh:
        lines = [ln.strip() for ln in fh]
    while lines and not lines[-1]:
        lines.pop()
    n = len(lines) // BLOCK  # a truncated last block is dropped
    vals = np.empty((n * BLOCK, 3), dtype=np.int64)
    for i in range(n * BLOCK):
        parts = lines[i].split(",")
        if len(parts) != 3:
            raise ValueError(f"{path}, line {i + 1}: expected 3 fields, got {len(parts)}")
        try:
            vals[i] = [int(p) for p in parts]
        except ValueError:
            raise ValueError(f"{path}, line {i + 1}: not an integer in {lines[i]!r}") from None
    vals = vals.reshape(n, BLOCK, 3)
    heads = vals[:, 0, :]
    bad = np.flatnonzero((heads[:, 1] != 0) | (heads[:, 2] != 0))
    if bad.size:
        i = bad[0] * BLOCK + 1
        raise ValueError(f"{path}, line {i}: expected a frame header 'timestamp_ms,0,0', "
                         f"got {lines[i - 1]!r}")
    # The driver never reports a zone with 0 targets and status 0 (none in
    # the 1e6 lines recorded): such a line is a frame header out of place,
    # i.e. a zone line is missing before it.
    zones = vals[:, 1:, :]
    lost = np.flatnonzero(((zones[..., 1] == 0) & (zones[..., 2] == 0)).ravel())
    if lost.size:
        i = (lost[0] // N_ZONES) * BLOCK + lost[0] % N_ZONES + 2
        raise ValueError(f"{path}, line {i}: frame header inside a frame block "
                         f"(a zone line is missing before it): {lines[i - 1]!r}")
    back = np.flatnonzero(np.diff(heads[:, 0]) < 0)
    if back.size:
        i = (back[0] + 1) * BLOCK + 1
        raise ValueError(f"{path}, line {i}: frame timestamp goes backwards")
    return _respace(heads[:, 0] / 1000.0), vals[:, 1:, 0], vals[:, 1:, 2]


def _respace(t: np.ndarray) -> np.ndarray:
    """Spread runs of equal timestamps evenly back toward the previous one.

    The logger stamps about 5 % of the frames late: a ~133 ms gap is followed
    by two distinct frames with the same stamp. The first of them was taken
    in the gap, so it gets the midpoint; the result strictly increases.
    """
    t = t.astype(float).copy()
    i = 1
    while i < len(t):
        if t[i] != t[i - 1]:
            i += 1
            continue
        j = i - 1  # t[j] == ... == t[k - 1]: a run of equal stamps
        k = i
        while k < len(t) and t[k] == t[j]:
            k += 1
        prev = t[j - 1] if j > 0 else t[j] - (k - j) * 0.066
        t[j:k] = prev + (t[j] - prev) * np.arange(1, k - j + 1) / (k - j)
        i = k
    return t


def read_vicon(path) -> dict[str, Track] | None:
    """Parse a ``state_Vicon.csv``; None when it holds no rows.

    Raises
    ------
    ValueError
        On a wrong field count or a non-numeric value (file and line named).
    """
    path = Path(path)
    if not path.is_file():
        return None
    rows = _read_table(path, 9)
    if not rows:
        return None
    names = [r[0] for _, r in rows]
    vals = _floats(path, rows, slice(1, None))
    out = {}
    for name in dict.fromkeys(names):
        m = np.array([s == name for s in names])
        v = vals[m]
        order = np.argsort(v[:, 0], kind="stable")
        v = v[order]
        tr = Track(t=v[:, 0] / 1000.0, pos=v[:, 1:4].copy(), quat=v[:, 4:8].copy())
        _freeze(tr.t, tr.pos, tr.quat)
        out[name] = tr
    return out


def _read_columns(path: Path, names: tuple[str, ...]) -> np.ndarray:
    """Columns ``names`` of a headed CSV, by header name (extra columns, such
    as the ``pm.vbatMV`` some runs log, are ignored)."""
    with open(path, newline="") as fh:
        header = next(csv.reader(fh), [])
    missing = [n for n in names if n not in header]
    if missing:
        raise ValueError(f"{path}, line 1: missing column(s) {missing}")
    rows = _read_table(path, len(header))
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return _floats(path, rows)[:, [header.index(n) for n in names]]


def _run_dir(name_or_path, root) -> Path:
    p = Path(name_or_path)
    if p.is_dir():
        return p
    return _root(root) / _group_of(str(name_or_path)) / str(name_or_path)


def load_run(name_or_path, root=None) -> Recording:
    """Load one run.

    Parameters
    ----------
    name_or_path : str or path-like
        A run name (``"A0"``, ``"R1"``, ``"O16"``) or a run folder holding
        ``state_ToF.csv``, ``state_Crazyflie_group00.csv``,
        ``state_Crazyflie_group01.csv`` and optionally ``state_Vicon.csv``.
    root : path-like, optional
        Recordings folder for a run name; default ``data_root()``.

    Returns
    -------
    Recording

    Raises
    ------
    ValueError
        A malformed file (the message names the file and line).
    FileNotFoundError
        The run or the recordings folder is missing.
    """
    d = _run_dir(name_or_path, root)
    if not (d / "state_ToF.csv").is_file():
        raise FileNotFoundError(f"no state_ToF.csv in {d}")
    t, dist, status = read_tof(d / "state_ToF.csv")
    ranges = np.where(np.isin(status, VALID_STATUS), dist / 1000.0, np.nan)
    frames = to_canonical(ranges)
    s = _read_columns(d / "state_Crazyflie_group00.csv", STATE_COLUMNS)
    a = _read_columns(d / "state_Crazyflie_group01.csv", ATTITUDE_COLUMNS)
    state = OnboardState(s[:, 0] / 1000.0, *(s[:, k].copy() for k in range(1, 7)))
    att = Attitude(a[:, 0] / 1000.0, *np.deg2rad(a[:, 1:4].T.copy()))
    _freeze(t, frames, status, *vars(state).values(), *vars(att).values())
    return Recording(name=d.name, t=t, frames=frames, raw_status=status, state=state,
                     attitude=att, vicon=read_vicon(d / "state_Vicon.csv"))


def quat_to_matrix(q):
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) ordered (w, x, y, z)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)
