"""The numba decorators of the project: on-disk caching where it can, a plain compile where not.

``njit(fn)`` / ``njit_inline(fn)`` compile with ``cache=True`` when numba can place a cache
for the file (next to it, or under ``$NUMBA_CACHE_DIR`` / the user's cache folder) and fall
back, with one warning, to compiling in memory at every start when nothing is writable (a
read-only install with a read-only ``$HOME``): slower first calls, same results.

numba's cache of a function ignores edits to the functions it calls from other files, so
:func:`drop_stale_cache` clears a package's cache whenever any of its sources changed.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba as nb

_OPTIONS: dict[str, Any] = {"nogil": True, "error_model": "numpy"}
_warned = False


def _compile(fn: Callable, **extra: Any) -> Any:
    global _warned
    try:
        return nb.njit(cache=True, **_OPTIONS, **extra)(fn)
    except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
        if not _warned:
            _warned = True
            warnings.warn(
                f"numba cannot cache compiled code here ({exc}); compiling in memory instead "
                "(every start pays the compile time). Set NUMBA_CACHE_DIR to a writable "
                "folder to cache it.",
                RuntimeWarning,
                stacklevel=3,
            )
        return nb.njit(cache=False, **_OPTIONS, **extra)(fn)


def njit(fn: Callable) -> Any:
    """``numba.njit(cache=True, nogil=True, error_model="numpy")``, cached where possible."""
    return _compile(fn)


def njit_inline(fn: Callable) -> Any:
    """As :func:`njit`, inlined into its callers (``inline="always"``)."""
    return _compile(fn, inline="always")


def drop_stale_cache(package_dir: Path, *also: Path) -> None:
    """Remove numba's cache files of ``package_dir`` and its subpackages (and of the folders
    ``also``, whose compiled functions its own call) when any ``*.py`` in them changed."""
    digest = hashlib.sha256()
    dirs = (package_dir, *also)
    for folder in dirs:
        for path in sorted(folder.rglob("*.py")):
            digest.update(f"{folder.name}/{path.relative_to(folder)}".encode())
            digest.update(path.read_bytes())
    stamp = package_dir / "__pycache__" / "numba-sources.sha256"
    try:
        if stamp.exists() and stamp.read_text() == digest.hexdigest():
            return
        for cache in (c for folder in dirs for c in folder.rglob("__pycache__")):
            for pattern in ("*.nbi", "*.nbc"):
                for old in cache.glob(pattern):
                    old.unlink()
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass
