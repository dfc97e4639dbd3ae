"""The import-closure walk that keys every stored row (catchme.eval.sources):
remembered per start, and walked again as soon as a file it found or a folder
they are in changes, so an edit between two sweeps of one session is seen."""
import os

from catchme.eval import sources


def _bump(path, by=1_000_000_000):
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + by))


def test_walk_is_redone_after_an_edit_or_a_new_data_file(tmp_path, monkeypatch):
    monkeypatch.setattr(sources, "ROOT", tmp_path)
    monkeypatch.setattr(sources, "_WALKS", {})
    pkg = tmp_path / "sub"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("import catchme.sub.b\n")
    (pkg / "b.py").write_text("")
    (pkg / "c.py").write_text("")
    names = lambda: sorted(p.name for p in sources.executed_files(["catchme.sub.a"]))  # noqa: E731
    assert names() == ["__init__.py", "a.py", "b.py"]
    assert names() == ["__init__.py", "a.py", "b.py"]  # remembered
    (pkg / "a.py").write_text("import catchme.sub.b\nfrom catchme.sub import c\n")
    _bump(pkg / "a.py")
    assert names() == ["__init__.py", "a.py", "b.py", "c.py"]
    (pkg / "settings.toml").write_text("x = 1\n")
    _bump(pkg)
    assert names() == ["__init__.py", "a.py", "b.py", "c.py", "settings.toml"]
