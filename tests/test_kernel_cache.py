"""The package's compiled-kernel cache is dropped whenever any of its sources changes."""

from __future__ import annotations

from vendemmia.kernel_cache import PACKAGE_DIR, STAMP, cached_kernels, ensure_consistent


def _fake_package(root):
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "a.py").write_text("X = 1\n")
    (root / "sub" / "b.py").write_text("Y = 2\n")
    kernels = [root / "__pycache__" / "a.f-1.py311.nbi",
               root / "sub" / "__pycache__" / "b.g-3.py311.1.nbc"]
    for path in kernels:
        path.write_bytes(b"compiled")
    other = root / "__pycache__" / "a.cpython-311.pyc"
    other.write_bytes(b"bytecode")
    return kernels, other


def test_kernels_are_removed_when_any_source_changes(tmp_path) -> None:
    kernels, other = _fake_package(tmp_path)
    assert ensure_consistent(tmp_path)  # no record yet: whatever is cached may be stale
    assert not any(path.exists() for path in kernels) and other.exists()
    for path in kernels:  # compiled again
        path.write_bytes(b"compiled")
    assert not ensure_consistent(tmp_path)  # nothing changed: kept
    assert all(path.exists() for path in kernels)
    # A change in another module than a kernel's own (numba alone would not see it).
    (tmp_path / "sub" / "b.py").write_text("Y = 3\n")
    assert ensure_consistent(tmp_path)
    assert not any(path.exists() for path in kernels)
    assert set(cached_kernels(tmp_path)) == set()
    assert not ensure_consistent(tmp_path)


def test_the_package_itself_is_recorded() -> None:
    # Importing vendemmia ran the check: its record matches its sources now.
    if STAMP.exists():
        assert not ensure_consistent(PACKAGE_DIR)
