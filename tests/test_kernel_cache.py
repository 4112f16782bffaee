"""The package's compiled kernels are cached per version of all its sources."""

from __future__ import annotations

import os
import time

import numpy as np

from vendemmia import geometry
from vendemmia.kernel_cache import (
    PACKAGE_DIR,
    PackageCacheLocator,
    kernels_directory,
    prune,
    sources_digest,
)


def test_digest_follows_every_source(tmp_path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("X = 1\n")
    (tmp_path / "sub" / "b.py").write_text("Y = 2\n")
    first = sources_digest(tmp_path)
    assert sources_digest(tmp_path) == first
    # A change in another module than a kernel's own (Numba alone would not see it).
    (tmp_path / "sub" / "b.py").write_text("Y = 3\n")
    second = sources_digest(tmp_path)
    assert second != first
    # An editor's lock link (dangling) and non-sources do not count, nor break the digest.
    (tmp_path / ".#a.py").symlink_to(tmp_path / "missing")
    (tmp_path / "notes.txt").write_text("x")
    assert sources_digest(tmp_path) == second


def test_the_packages_kernels_go_to_the_directory_of_its_sources() -> None:
    root = kernels_directory()
    assert root is not None and root.name == f"kernels-{sources_digest()[:16]}"
    locator = PackageCacheLocator.from_function(geometry.rotation_error_into.py_func,
                                                geometry.__file__)
    assert locator is not None
    assert os.path.commonpath([locator.get_cache_path(), str(root)]) == str(root)
    # A function from elsewhere is left to Numba's own locators.
    assert PackageCacheLocator.from_function(test_digest_follows_every_source,
                                             __file__) is None
    geometry.rotation_error_into(np.eye(3).ravel(), np.eye(3), np.zeros(3))  # compiled
    assert any(path.suffix == ".nbi" for path in root.rglob("geometry.*"))
    assert PACKAGE_DIR in root.parents or "NUMBA_CACHE_DIR" in os.environ


def test_old_kernel_directories_are_pruned(tmp_path) -> None:
    for k in range(5):
        folder = tmp_path / f"kernels-{k}"
        folder.mkdir()
        stamp = time.time() - 100 * (5 - k)
        os.utime(folder, (stamp, stamp))
    (tmp_path / "other").mkdir()
    prune(tmp_path, keep=3)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "kernels-2", "kernels-3", "kernels-4", "other"]


def test_layers_left_out_of_the_digest_are_imported_by_no_kernel_source() -> None:
    """The digest skips ABOVE_KERNELS: sound only while no other module imports them."""
    import ast

    from vendemmia.kernel_cache import ABOVE_KERNELS

    skipped = {name.removesuffix(".py") for name in ABOVE_KERNELS}
    for path in PACKAGE_DIR.rglob("*.py"):
        if path.relative_to(PACKAGE_DIR).parts[0] in ABOVE_KERNELS:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                parts = name.split(".")
                assert not (parts[0] == "vendemmia" and len(parts) > 1 and parts[1] in skipped), (
                    f"{path.relative_to(PACKAGE_DIR)} imports {name}")


def test_digest_ignores_the_layers_above_the_kernels(tmp_path) -> None:
    (tmp_path / "control").mkdir()
    (tmp_path / "mission").mkdir()
    (tmp_path / "control" / "a.py").write_text("X = 1\n")
    (tmp_path / "mission" / "b.py").write_text("Y = 2\n")
    first = sources_digest(tmp_path)
    (tmp_path / "mission" / "b.py").write_text("Y = 3\n")
    assert sources_digest(tmp_path) == first
    (tmp_path / "control" / "a.py").write_text("X = 2\n")
    assert sources_digest(tmp_path) != first
