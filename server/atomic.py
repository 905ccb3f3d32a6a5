"""Replacing a file atomically: a temporary file of our own beside it, then renamed over it, so a
reader, or a crash halfway, sees the old file or the new one, never half.

A file rewritten after every call (a session's meta.json, its try's episode) may keep the version it
replaced under a hidden second name until a background thread removes it: ext4 frees a replaced file's
blocks inside the rename, and this takes that off the caller's path (docs/layouts.md names the hidden
files; docs/benchmarks.md what it saves).
"""

from __future__ import annotations

import atexit
import contextlib
import itertools
import os
import queue
import threading
from pathlib import Path


def write_text(path: Path, text: str, *, free_replaced_later: bool = False) -> None:
    """Write a text file atomically (a temporary file beside it, then renamed over it), keeping the mode
    of the file it replaces: a reader, or a crash halfway, never sees half of it.

    `free_replaced_later`, for a file rewritten after every call: the replaced version is kept under a
    hidden name beside it (a hard link) until a background thread removes it, so its blocks are freed
    off the caller's path (ext4 frees them inside the rename: 0.1 to 0.3 ms); `settle_replaced` waits
    for that. Where hard links are refused, or `MAX_KEPT` versions already wait, the file is replaced as
    usual.
    """
    tmp, fd = _new_temporary(path)
    try:
        with open(fd, "w", encoding="utf-8", closefd=False) as out:
            out.write(text)
        with contextlib.suppress(FileNotFoundError):
            os.fchmod(fd, os.stat(path).st_mode & 0o7777)
    except BaseException:
        os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    os.close(fd)
    kept = _keep_replaced(path, tmp) if free_replaced_later and _replaced.backlog < MAX_KEPT else None
    try:
        os.replace(tmp, path)
    except BaseException:
        for leftover in (tmp, kept):
            if leftover is not None:
                with contextlib.suppress(OSError):
                    os.unlink(leftover)
        raise
    if kept is not None:
        _replaced.put(kept)


def _new_temporary(path: Path) -> tuple[Path, int]:
    """A temporary file of our own beside `path`, created here (never one that was there: a name left by
    a process killed mid-write, or put there by someone else, is passed over), and its descriptor."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{next(_serial)}.tmp")
        try:
            return tmp, os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        except FileExistsError:
            continue
        except FileNotFoundError:
            path.parent.mkdir(parents=True, exist_ok=True)
            return tmp, os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
    raise FileExistsError(f"{path.parent}: 100 temporary names for {path.name} in a row are taken")


def _keep_replaced(path: Path, tmp: Path) -> Path | None:
    """A second name for the version at `path` that is about to be replaced (None: none, or refused)."""
    kept = tmp.with_suffix(".old")
    try:
        os.link(path, kept)
    except OSError:  # no file yet; or a file system without hard links
        return None
    return kept


class _Replaced:
    """Replaced versions kept by `write_text`, removed in order by one daemon thread."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Start afresh: what a forked child does, which has none of our threads (nor a lock one held),
        and removes the versions it replaces itself."""
        self._queue: queue.Queue[Path] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def backlog(self) -> int:
        """Kept versions not yet removed."""
        return self._queue.unfinished_tasks

    def put(self, kept: Path) -> None:
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._remove, name="faea-replaced-files", daemon=True)
                self._thread.start()
                atexit.register(self.settle)
        self._queue.put(kept)

    def _remove(self) -> None:
        while True:
            kept = self._queue.get()
            with contextlib.suppress(OSError):
                os.unlink(kept)
            self._queue.task_done()

    def settle(self) -> None:
        """Wait until every kept version is removed."""
        if self._thread is not None:
            self._queue.join()


# At most this many replaced versions wait for the remover; past it (a disk slower than the calls) a
# file is replaced as usual, so neither the queue nor the versions kept on disk grow without bound.
MAX_KEPT = 64
_replaced = _Replaced()
_serial = itertools.count()
os.register_at_fork(after_in_child=_replaced.reset)


def settle_replaced() -> None:
    """Wait until the versions `write_text(..., free_replaced_later=True)` replaced are removed."""
    _replaced.settle()
