"""Folders the project writes into: a marker naming what it wrote, and a lock while it writes.

A command that fills a folder (``python -m evaluate --output DIR``, a training run) records in
:data:`MARKER` which tool wrote it and which entries are its own. It removes only those
entries when it replaces its earlier output, never anything else in the folder, and holds an
exclusive lock (:data:`LOCK`, ``flock``) while it writes, so a second command into the same
folder stops at once with a clear error instead of both silently writing.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from quad_env.infra.cache import write_text

#: What a folder's owner wrote: ``{"tool": ..., "entries": [...]}``.
MARKER = ".quad-attitude-owner.json"
#: Held (``flock``) while a command writes the folder; it holds the writer's pid.
LOCK = ".quad-attitude.lock"
#: The entries of a folder that belong to this bookkeeping itself.
BOOKKEEPING = frozenset({MARKER, LOCK})


class FolderInUse(RuntimeError):
    """Another process holds the folder's lock."""


def read_marker(folder: Path) -> dict[str, Any] | None:
    """The folder's marker, or None when it has none (or one that is not ours)."""
    try:
        marker = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    ok = isinstance(marker, dict) and isinstance(marker.get("tool"), str)
    entries = marker.get("entries") if ok else None
    if not (isinstance(entries, list) and all(isinstance(e, str) for e in entries)):
        return None
    return marker


def owned_entries(folder: Path, tool: str) -> list[str] | None:
    """The entries ``tool`` wrote into ``folder`` by its marker; None if ``tool`` wrote none."""
    marker = read_marker(folder)
    if marker is None or marker["tool"] != tool:
        return None
    return [e for e in marker["entries"] if _plain(e)]


def write_marker(folder: Path, tool: str, entries: Iterable[str], **info: Any) -> None:
    """Record that ``tool`` wrote ``entries`` (names inside ``folder``), atomically."""
    names = sorted({e for e in entries if _plain(e)} - BOOKKEEPING)
    write_text(folder / MARKER, json.dumps({"tool": tool, "entries": names, **info}, indent=1))


def foreign_entries(folder: Path, own: Iterable[str] = ()) -> list[str]:
    """The entries of ``folder`` that are neither ``own`` nor this bookkeeping."""
    if not folder.is_dir():
        return []
    mine = set(own) | BOOKKEEPING
    return sorted(p.name for p in folder.iterdir() if p.name not in mine)


def remove_entries(folder: Path, names: Iterable[str]) -> None:
    """Remove the named entries of ``folder`` (files or folders), and nothing else."""
    for name in names:
        if not _plain(name) or name in BOOKKEEPING:
            continue
        path = folder / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()


@contextlib.contextmanager
def locked(folder: Path, what: str) -> Iterator[None]:
    """Hold ``folder``'s lock while the block runs (``what``: the command, for the error).

    Raises :class:`FolderInUse` at once when another process holds it. The lock is released
    when the block ends or the process dies; where ``fcntl`` is missing it is not taken.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOCK, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            pid = fh.read().strip() or "unknown"
            raise FolderInUse(
                f"{folder} is being written by another {what} (pid {pid}); wait for it to "
                "finish or pass another folder"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def replace_entries(folder: Path, staged: Path, tool: str, old: Iterable[str], **info: Any) -> None:
    """Move every entry of ``staged`` into ``folder`` in place of ``tool``'s ``old`` entries.

    Only ``old`` entries are removed; anything else in ``folder`` stays. The marker lists
    old and new together while the entries move, then the new ones alone, so an interrupted
    move never leaves an entry of ours unrecorded.
    """
    new = sorted(p.name for p in staged.iterdir())
    old = set(old)
    write_marker(folder, tool, old | set(new), **info)
    remove_entries(folder, old - set(new))
    for name in new:
        target = folder / name
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(staged / name, target)
    write_marker(folder, tool, new, **info)
    shutil.rmtree(staged, ignore_errors=True)


def _plain(name: str) -> bool:
    """A bare entry name (no separator, no ``..``): a marker can never point outside."""
    return bool(name) and name not in (".", "..") and "/" not in name and "\\" not in name
