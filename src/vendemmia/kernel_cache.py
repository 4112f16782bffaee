"""Numba's on-disk cache of the package's compiled kernels, kept consistent across modules.

Numba caches a compiled function next to its source (``__pycache__/*.nbi``, ``*.nbc``) and
throws the cache away when *that* file changes, but not when a function it calls, in
another module, does: the control tick (``control/tick_table.py``) would keep running the old
assembly after ``control/assembly.py`` changed. So the package keeps, next to those caches, a
digest of all its sources; when it differs (any source changed since the kernels were
compiled) every cached kernel of the package is removed and compiled again on first use.

This runs once, when the package is imported, before any kernel is loaded. Where the tree is
not writable (an installed package), Numba keeps its cache elsewhere and the check is
skipped: installed sources do not change between runs.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
STAMP = PACKAGE_DIR / "__pycache__" / "kernels.sources"


def sources_digest(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 of every ``.py`` file of the package, with its relative path."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.rglob("*.py")):
        digest.update(str(path.relative_to(package_dir)).encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def cached_kernels(package_dir: Path = PACKAGE_DIR) -> list[Path]:
    """The package's Numba cache files."""
    return [path for pattern in ("*.nbi", "*.nbc")
            for path in package_dir.rglob(f"__pycache__/{pattern}")]


def ensure_consistent(package_dir: Path = PACKAGE_DIR) -> bool:
    """Remove the package's cached kernels if its sources changed since the last check;
    True if they were removed. Silent where the tree cannot be written."""
    stamp = package_dir / "__pycache__" / STAMP.name
    digest = sources_digest(package_dir)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    if not os.access(package_dir, os.W_OK):
        return False
    for path in cached_kernels(package_dir):
        try:
            path.unlink()
        except OSError:  # removed by another process meanwhile
            pass
    try:
        stamp.parent.mkdir(exist_ok=True)
        partial = stamp.with_name(f"{stamp.name}.{os.getpid()}")
        partial.write_text(digest)
        partial.replace(stamp)  # atomic: concurrent imports read a whole digest
    except OSError:
        pass
    return True
