"""Results that last: one Parquet row per run, chunk files plus a manifest.

Layout of a results directory::

    manifest.json          what produced the data, and a checksum per chunk
    chunks/part-*.parquet  one file per finished chunk of runs
    quarantine/            corrupt or unlisted chunks moved aside, never read
    superseded/            chunks whose rows went stale (code, settings or
                           calibration changed) or were errors retried; kept, never read

Every file is written to a temporary name in the same directory, flushed and
``os.replace``-d into place, so a kill leaves either the old or the new file.
A chunk counts only once the manifest lists it with its SHA-256; a chunk whose
bytes, size or Parquet footer disagree is reported and moved to
``quarantine/`` and its runs are redone.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

FORMAT = "catchme-results/2"

SCHEMA = pa.schema([
    ("protocol", pa.string()), ("cell", pa.string()), ("policy", pa.string()),
    ("run_index", pa.int32()), ("seed", pa.int64()),
    ("outcome", pa.string()), ("success", pa.bool_()),
    ("flight_time", pa.float64()), ("possible_time", pa.float64()),
    ("min_separation", pa.float64()), ("compute_time_per_step", pa.float64()), ("fallbacks", pa.int32()),
    ("message", pa.string()), ("extra", pa.string()), ("params", pa.string()),
    ("settings_hash", pa.string()), ("tree", pa.string()), ("code_version", pa.string()),
    ("wall_time", pa.float64()),
])

#: Canonical row order of every chunk and of every table read back.
SORT_KEY = ("protocol", "cell", "policy", "run_index")
#: Identity of a finished run for resuming.
RUN_KEY = ("protocol", "cell", "policy", "run_index", "seed", "settings_hash")
#: Columns measured on the machine; they differ between executions.
TIMING_COLUMNS = ("wall_time", "compute_time_per_step")


class DirectoryBusy(RuntimeError):
    """Another live sweep holds the results directory."""


class ManifestMismatch(ValueError):
    """The results directory was produced by an incompatible sweep."""


class DamagedResults(OSError):
    """A strict read found chunks that disagree with the manifest (it repairs nothing)."""


def repair_hint(manifest: dict) -> str:
    """What to run to repair a results folder: the sweep's own command again
    (it moves bad chunks to quarantine/ and redoes their runs)."""
    import shlex

    cmd = manifest.get("command") or []
    again = ("catchme " + shlex.join(cmd[1:]) if len(cmd) > 1 and cmd[1] == "reproduce"
             else "the sweep that wrote it (its catchme reproduce command, or run_sweep)")
    return (f"To repair it, run {again} again (it moves bad chunks to quarantine/ and stale rows to "
            "superseded/, and redoes their runs).")


class MixedTrees(ValueError):
    """Rows of one (protocol, policy) come from different source trees or settings."""


@dataclass(frozen=True)
class Problem:
    """A chunk that was not read, and why."""

    name: str
    reason: str
    rows: int | None = None  # as the manifest lists them (None: an unlisted chunk)


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def rows_to_table(rows: list[dict]) -> pa.Table:
    """Rows as a table in canonical order."""
    rows = sorted(rows, key=lambda r: tuple(r[k] for k in SORT_KEY))
    return pa.Table.from_pylist(rows, schema=SCHEMA)


class ResultStore:
    """A results directory (see module docstring).

    Parameters
    ----------
    root : path-like
        The directory; created if missing.
    identity : dict
        Keys that must agree with an existing manifest (e.g. ``master_seed``);
        a mismatch raises :class:`ManifestMismatch` instead of mixing sweeps.
    meta : dict, optional
        Descriptive fields stored in (and refreshed in) the manifest.
    """

    def __init__(self, root, identity: dict, meta: dict | None = None):
        self.root = Path(root)
        self.chunk_dir = self.root / "chunks"
        self.manifest_path = self.root / "manifest.json"
        self.chunk_dir.mkdir(parents=True, exist_ok=True)
        if self.manifest_path.exists():
            try:
                self.manifest = json.loads(self.manifest_path.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise ManifestMismatch(f"{self.manifest_path} is unreadable ({exc}); "
                                       "move it aside to start over") from exc
            if self.manifest.get("format") != FORMAT:
                raise ManifestMismatch(f"{self.root} holds results in format {self.manifest.get('format')!r}, "
                                       f"this catchme writes {FORMAT!r}; use another --out directory")
            for k, v in identity.items():
                if self.manifest.get(k) != v:
                    raise ManifestMismatch(f"{self.root}: manifest has {k}={self.manifest.get(k)!r}, "
                                           f"this sweep {v!r}; use another --out directory")
        else:
            self.manifest = {"format": FORMAT, "created": _now(), **identity, "chunks": {}}
        self.manifest.update(meta or {})
        self._save_manifest()

    # ---------------------------------------------------------------- writing
    def _save_manifest(self) -> None:
        self.manifest["updated"] = _now()
        text = json.dumps(self.manifest, indent=1, sort_keys=True, default=str)
        atomic_write_bytes(self.manifest_path, text.encode())

    def write_chunk(self, rows: list[dict]) -> str:
        """Write one chunk atomically and list it in the manifest; returns its name."""
        table = rows_to_table(rows)
        keys = "\n".join("|".join(str(r) for r in k) for k in zip(*(table[c].to_pylist() for c in RUN_KEY)))
        name = f"part-{hashlib.sha256(keys.encode()).hexdigest()[:20]}.parquet"
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink, compression="zstd")
        data = sink.getvalue().to_pybytes()
        atomic_write_bytes(self.chunk_dir / name, data)
        self.manifest["chunks"][name] = {"sha256": hashlib.sha256(data).hexdigest(),
                                         "bytes": len(data), "rows": table.num_rows}
        self._save_manifest()
        return name

    def update_meta(self, **fields) -> None:
        self.manifest.update(fields)
        self._save_manifest()

    def retire(self, drop) -> int:
        """Move rows for which ``drop(row) -> bool`` out of the results.

        A chunk with such rows goes whole to ``superseded/`` (nothing is
        deleted); its other rows are written back as a new chunk. Returns the
        number of rows retired.
        """
        retired = 0
        for name in sorted(self.manifest["chunks"]):
            path = self.chunk_dir / name
            rows = pq.read_table(path, schema=SCHEMA).to_pylist()
            mask = [bool(drop(r)) for r in rows]
            if not any(mask):
                continue
            kept = [r for r, m in zip(rows, mask) if not m]
            if kept:
                self.write_chunk(kept)
            sdir = self.root / "superseded"
            sdir.mkdir(exist_ok=True)
            target = sdir / name
            if target.exists():
                target = sdir / f"{path.stem}.{time.time_ns()}{path.suffix}"
            os.replace(path, target)
            self.manifest["chunks"].pop(name)
            self._save_manifest()
            retired += sum(mask)
        return retired

    # ---------------------------------------------------------------- checking
    def verify(self, quarantine: bool = True) -> tuple[list[str], list[Problem]]:
        """Check every chunk against the manifest.

        Returns the good chunk names and the problems found. With
        ``quarantine``, bad or unlisted chunks are moved to ``quarantine/``
        and dropped from the manifest so their runs get redone.
        """
        good, problems = [], []
        for name, info in sorted(self.manifest["chunks"].items()):
            reason = self._check(self.chunk_dir / name, info)
            (problems.append(Problem(name, reason, info.get("rows"))) if reason else good.append(name))
        listed = set(self.manifest["chunks"])
        for path in sorted(self.chunk_dir.iterdir()) if self.chunk_dir.is_dir() else []:  # chunks/ may be gone
            if path.name.endswith(".tmp"):
                if quarantine:
                    path.unlink()  # an interrupted write, never listed
                    warnings.warn(f"{path}: the remains of an interrupted write, removed (its runs were never "
                                  "listed, so they are redone)", stacklevel=2)
            elif path.name not in listed:
                problems.append(Problem(path.name, "not listed in the manifest (interrupted write?)"))
        if quarantine and problems:
            qdir = self.root / "quarantine"
            qdir.mkdir(exist_ok=True)
            for p in problems:
                src = self.chunk_dir / p.name
                if src.exists():
                    os.replace(src, qdir / p.name)
                self.manifest["chunks"].pop(p.name, None)
            self._save_manifest()
        if quarantine:  # read-only callers (strict reads) raise with the problems instead
            for p in problems:
                rows = f"its {p.rows} run(s)" if p.rows else "its runs"
                warnings.warn(f"results chunk {p.name}: {p.reason}; moved to {self.root / 'quarantine'}/, "
                              f"{rows} are redone by this sweep", stacklevel=2)
        return good, problems

    @staticmethod
    def _check(path: Path, info: dict) -> str | None:
        if not path.exists():
            return "listed in the manifest but missing"
        if path.stat().st_size != info["bytes"]:
            return f"size {path.stat().st_size} != {info['bytes']} bytes (partial file?)"
        if sha256_file(path) != info["sha256"]:
            return "SHA-256 differs from the manifest (corrupt file)"
        try:
            meta = pq.read_metadata(path)
        except Exception as exc:  # noqa: BLE001 - any footer error means unreadable
            return f"Parquet footer unreadable ({exc})"
        if meta.num_rows != info["rows"]:
            return f"{meta.num_rows} rows != {info['rows']} in the manifest"
        return None

    # ---------------------------------------------------------------- reading
    def read(self, strict: bool = False) -> pa.Table:
        """All verified rows in canonical order.

        Parameters
        ----------
        strict : bool
            Raise instead of warning (and quarantining) when a chunk is bad.
        """
        good, problems = self.verify(quarantine=not strict)
        if strict and problems:
            raise DamagedResults("; ".join(f"results chunk {p.name}: {p.reason}" for p in problems)
                                 + f"; nothing was changed. {repair_hint(self.manifest)}")
        tables = [pq.read_table(self.chunk_dir / n, schema=SCHEMA) for n in good]
        table = pa.concat_tables(tables) if tables else SCHEMA.empty_table()
        return table.sort_by([(k, "ascending") for k in SORT_KEY])

    def done_keys(self, table: pa.Table | None = None) -> set[tuple]:
        """Run keys (:data:`RUN_KEY`) of every finished run."""
        table = self.read() if table is None else table
        return set(zip(*(table[c].to_pylist() for c in RUN_KEY)))


class DirectoryLock:
    """Exclusive use of a results directory by one sweep (``.lock`` holds the pid).

    A lock left by a killed sweep (its pid no longer alive) is taken over.
    """

    def __init__(self, root):
        self.path = Path(root) / ".lock"

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                pid = self._owner()
                if pid is not None and pid != os.getpid() and _alive(pid):
                    raise DirectoryBusy(f"{self.path.parent} is in use by process {pid}; wait for that sweep "
                                        "to finish or use another --out") from None
                self.path.unlink(missing_ok=True)  # stale: its sweep was killed
                if pid != os.getpid():
                    warnings.warn(f"{self.path.parent}: took over the lock of sweep process {pid or '?'}, which "
                                  "is no longer running (killed?); its finished runs are kept", stacklevel=2)
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            return self
        raise DirectoryBusy(f"could not lock {self.path.parent}")

    def _owner(self):
        try:
            return int(self.path.read_text().strip())
        except (OSError, ValueError):
            return None

    def __exit__(self, *exc):
        self.path.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def open_results(root, strict: bool = True) -> pa.Table:
    """Read a results directory without any identity check (for reports)."""
    store = ResultStore.__new__(ResultStore)
    store.root = Path(root)
    store.chunk_dir = store.root / "chunks"
    store.manifest_path = store.root / "manifest.json"
    try:
        store.manifest = json.loads(store.manifest_path.read_text())
    except FileNotFoundError:
        raise ManifestMismatch(f"{store.root}: no manifest.json, not a results folder "
                               "(give the folder `catchme reproduce --out` wrote, or its results/)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ManifestMismatch(f"{store.manifest_path} is unreadable ({exc})") from None
    if store.manifest.get("format") != FORMAT:
        raise ManifestMismatch(f"{store.root} holds results in format {store.manifest.get('format')!r}; "
                               f"this catchme reads {FORMAT!r}")
    return store.read(strict=strict)


def check_trees(table: pa.Table) -> dict:
    """The source tree of each (protocol, policy) in ``table``; raises
    :class:`MixedTrees` when one of them has rows from two trees, or a run twice.

    Returns ``{(protocol, policy): {"tree": digest, "code_versions": {name: rows}}}``.
    """
    out: dict = {}
    seen = set()
    cols = [table[c].to_pylist() for c in ("protocol", "policy", "cell", "run_index", "tree", "code_version")]
    for pid, pol, cell, i, tree, ver in zip(*cols):
        if (pid, pol, cell, i) in seen:
            raise MixedTrees(f"{pid}/{cell}/{pol} run {i} is stored twice (results from two sweeps were merged); "
                             "re-run the sweep into this folder to retire the stale rows, or use a fresh --out")
        seen.add((pid, pol, cell, i))
        entry = out.setdefault((pid, pol), {"tree": tree, "code_versions": {}})
        if entry["tree"] != tree:
            raise MixedTrees(f"rows of {pid} ({pol}) come from two source trees or settings ({entry['tree']} and "
                             f"{tree}); re-run the sweep into this folder to redo the stale rows, or use a fresh --out")
        entry["code_versions"][ver] = entry["code_versions"].get(ver, 0) + 1
    return out


def comparable_rows(table: pa.Table, drop=TIMING_COLUMNS) -> list[dict]:
    """Rows without the machine-measured columns, NaN as None: equal runs give
    equal lists (``pyarrow.Table.equals`` treats NaN as unequal)."""
    rows = table.drop_columns([c for c in drop if c in table.column_names]).to_pylist()
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in rows]


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")
