"""Numba's on-disk cache of the package's compiled kernels, kept consistent across modules.

Numba caches a compiled function with a stamp of *its own* source file, so a kernel is not
compiled again when a function it calls, in another module, changes: the control tick
(``control/tick_table.py``) would keep running the old assembly after ``control/assembly.py``
changed. So the package's kernels are cached in a directory named by a digest of the
package's sources (``kernels-<digest>``): after any change to any of them, a new directory
is used and everything is compiled again; old and new code never share a cache file, even
in processes that were already running when the sources changed. The layers above the
compiled code (:data:`ABOVE_KERNELS`: the mission, its records and trajectories,
perception, the benchmarks, campaigns and the command line) are left out of the digest: dependencies
point one way, so no compiled kernel imports them (a test checks it), and editing them
does not compile the kernels again.

:func:`register` installs the cache locator that does this (in front of Numba's own), for the
functions defined in this package only.

Why not Numba's public mechanism. Numba's only public setting for its cache is
``NUMBA_CACHE_DIR`` (``numba.config.CACHE_DIR``): one directory for every cached kernel of the
process, keyed, as by default, by each kernel's own source file and its stamp. Pointing it at
a directory named by the digest would move every other library's kernels there too and
override the user's own setting, and it would still be read before this package is imported
only if set in the environment. A cache locator is the one place Numba lets a library choose
where *its* kernels go; its base classes are not documented, so this module is kept small
and ``tests/test_kernel_cache.py`` checks what it must do (a digest that follows every source,
the kernels cached under ``kernels-<digest>``, old directories pruned). It must be installed
before the package's first kernel is defined, hence in the package's ``__init__``.

The directory is under ``$NUMBA_CACHE_DIR`` when that is set, else in the package's
``__pycache__`` when it is writable, else in the user's cache directory. The three most
recent ``kernels-*`` directories are kept.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

from numba.core import caching

PACKAGE_DIR = Path(__file__).resolve().parent
KEEP = 3  # kernel directories kept (older ones are removed at registration)
# Top-level entries of the package that no compiled kernel depends on.
ABOVE_KERNELS = frozenset({"mission", "record", "motion", "perception", "bench", "campaign",
                           "cli.py"})


def sources_digest(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 of every ``.py`` source file of the package but those of
    :data:`ABOVE_KERNELS`, with its relative path (files that cannot be read, e.g. an
    editor's lock link, count by their name)."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        if path.name.startswith(".") or path.relative_to(package_dir).parts[0] in ABOVE_KERNELS:
            continue
        digest.update(str(path.relative_to(package_dir)).encode())
        digest.update(b"\0")
        try:
            digest.update(path.read_bytes())
        except OSError:
            digest.update(b"<unreadable>")
        digest.update(b"\0")
    return digest.hexdigest()


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(folder, os.W_OK)


def cache_base(package_dir: Path = PACKAGE_DIR) -> Path:
    """Where the ``kernels-*`` directories go (see the module docstring)."""
    configured = os.environ.get("NUMBA_CACHE_DIR")
    if configured:
        return Path(configured) / "vendemmia"
    in_tree = package_dir / "__pycache__"
    if _writable(in_tree):
        return in_tree
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return user / "vendemmia"


class _Cache:
    root: Path | None = None  # kernels-<digest> of this process's sources


class PackageCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """Numba cache locator for the kernels of this package: ``<root>/<sub-package path>``."""

    def __init__(self, py_func: object, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno  # type: ignore[attr-defined]
        relative = Path(py_file).resolve().parent.relative_to(PACKAGE_DIR)
        assert _Cache.root is not None
        self._cache_path = str(_Cache.root / relative)

    def get_cache_path(self) -> str:
        return self._cache_path

    @classmethod
    def from_function(cls, py_func: object, py_file: str) -> PackageCacheLocator | None:
        """A locator for functions of this package's files (None for any other)."""
        if _Cache.root is None:
            return None
        try:
            Path(py_file).resolve().relative_to(PACKAGE_DIR)
        except ValueError:
            return None
        return super().from_function(py_func, py_file)  # None if it cannot be written


def prune(base: Path, keep: int = KEEP) -> None:
    """Remove all but the ``keep`` most recently used ``kernels-*`` directories of ``base``."""
    try:
        found = sorted(base.glob("kernels-*"), key=lambda p: p.stat().st_mtime, reverse=True)
    except OSError:
        return
    for old in found[keep:]:
        shutil.rmtree(old, ignore_errors=True)


def kernels_directory() -> Path | None:
    """The ``kernels-<digest>`` directory of this process's sources (None before
    :func:`register`)."""
    return _Cache.root


def register(package_dir: Path = PACKAGE_DIR) -> Path:
    """Install :class:`PackageCacheLocator` for this process's sources; return the kernels'
    directory."""
    base = cache_base(package_dir)
    root = base / f"kernels-{sources_digest(package_dir)[:16]}"
    _Cache.root = root
    if _writable(root):
        os.utime(root)  # most recently used
        prune(base)
    locators = caching.CacheImpl._locator_classes
    if PackageCacheLocator not in locators:
        locators.insert(0, PackageCacheLocator)
    return root
