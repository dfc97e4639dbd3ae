"""Test-wide settings and the slow fixtures' disk cache."""
import os

import pytest

from hypothesis import settings

# CI draws the same examples on every run (a failure there is reproducible);
# locally hypothesis explores new ones each time.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


# ------------------------------------------------------------------ study cache
import inspect  # noqa: E402
import hashlib  # noqa: E402
import pickle  # noqa: E402
from pathlib import Path  # noqa: E402

from catchme.eval.harness.provenance import source_digest  # noqa: E402
from catchme.eval.sources import executed_files  # noqa: E402


def _data_stamp(folder) -> str:
    """Names, sizes and modification times of every file under ``folder``."""
    root = Path(folder)
    if not root.is_dir():
        return "absent"
    h = hashlib.sha256()
    for f in sorted(p for p in root.rglob("*") if p.is_file()):
        st = f.stat()
        h.update(f"{f.relative_to(root)}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def study_cached(fn, *args, modules=(), data=None):
    """``fn(*args)``, kept on disk between test sessions and reused only while
    nothing it executes (the import closure of ``modules``, ``fn``'s own
    file), its arguments' repr and the data folder ``data`` (names, sizes,
    times) are unchanged: the rows' rule, for the suite's slowest fixtures (a fit on the
    thesis's logs, the perception figures on the recordings). The cache is
    ``$CATCHME_TEST_CACHE`` (default ``~/.cache/catchme/tests``); set it to
    ``off`` to always recompute."""
    where = os.environ.get("CATCHME_TEST_CACHE", str(Path.home() / ".cache" / "catchme" / "tests"))
    if where == "off":
        return fn(*args)
    own = Path(inspect.getsourcefile(fn))
    key = hashlib.sha256(repr((fn.__module__, fn.__qualname__, args,
                               source_digest([own, *executed_files(modules)]),
                               _data_stamp(data) if data else "")).encode()).hexdigest()[:24]
    path = Path(where) / f"{fn.__qualname__}-{key}.pkl"
    if path.is_file():
        try:
            return pickle.loads(path.read_bytes())
        except Exception:  # noqa: BLE001 - a stale or torn file: recompute
            pass
    out = fn(*args)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_bytes(pickle.dumps(out))
    tmp.replace(path)  # atomic: two workers may compute the same fixture
    return out


@pytest.fixture(scope="session")
def study_cache():
    """:func:`study_cached`, for module fixtures."""
    return study_cached


@pytest.fixture
def no_compiler(monkeypatch, tmp_path):
    """The simulator's C libraries with no working compiler and an empty cache
    (tests/test_sim_native.py, tests/test_sim_flight_native.py)."""
    monkeypatch.setenv("CATCHME_SIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.delenv("CATCHME_SIM_NATIVE", raising=False)


@pytest.fixture
def failing_compiler(monkeypatch, tmp_path):
    """The simulator's C libraries with a compiler that runs and builds
    nothing (``false``), an empty cache and no setting; the cache folder."""
    monkeypatch.setenv("CATCHME_SIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "false")
    monkeypatch.delenv("CATCHME_SIM_NATIVE", raising=False)
    return tmp_path / "cache"
