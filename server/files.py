"""Small helpers for what faea writes to disk and reads back: atomic JSON, JSON lines, timestamps,
capped echoes, and bounded reads.

One copy for the whole project: the server's sessions and the launcher's task folders both use
these, so every file is replaced the same way (atomically, by `faea.server.atomic`: a reader or a
crash never sees half a file) and every log line written the same way (flushed per line: a crash
loses nothing written).

Every file faea reads that someone else may have made (an episode, a run's meta.json or tool-call
log, for replay, export, audit and report) goes through `read_bounded`: regular files only (a link
to ``/dev/zero`` or a FIFO is refused at once, never read or waited on), at most so many bytes
(counted while reading, not taken from the file's size), JSON nested at most `MAX_JSON_DEPTH` deep.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from pydantic_core import to_jsonable_python

from faea.contract.errors import FaeaError
from faea.server.atomic import write_text

# Values echoed back in errors and logs are cut to this many characters: a client that sends a
# 64 MB camera name gets a short error, and the log does not grow by 64 MB.
ECHO_LIMIT = 200


def now() -> str:
    """The current UTC time, ISO 8601 with milliseconds."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def write_json(path: Path, payload: Any, indent: int | None = 2) -> None:
    """Write atomically: a reader (or a crash) never sees half a file."""
    write_text(path, json.dumps(jsonable(payload), indent=indent) + "\n")


def json_fields(payload: dict[str, Any]) -> str:
    """A JSON object with one top-level field a line, each value on its line compact: as readable
    as an indented file for a file of flat fields (a meta.json), and encoded by the C encoder (an
    indent takes `json`'s pure-Python one, ten times slower)."""
    fields = [f"  {json.dumps(str(key))}: {json.dumps(value)}" for key, value in jsonable(payload).items()]
    return "{\n" + ",\n".join(fields) + "\n}\n" if fields else "{}\n"


def jsonable(value: Any) -> Any:
    """Plain JSON data of dataclasses, models, numpy scalars and the like (repr for the rest)."""
    return to_jsonable_python(value, fallback=repr)


def capped(text: str, limit: int = ECHO_LIMIT) -> str:
    """`text`, or its first `limit` characters with a note of how much was cut."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


def capped_value(value: Any, limit: int = ECHO_LIMIT) -> Any:
    """`value` with every string in it capped (for logging a client's arguments)."""
    if isinstance(value, str):
        return capped(value, limit)
    if isinstance(value, dict):
        return {capped(str(k), limit): capped_value(v, limit) for k, v in list(value.items())[:50]}
    if isinstance(value, list | tuple):
        return [capped_value(v, limit) for v in value[:100]]
    return value


def digest(text: str) -> str:
    """A short, stable, non-reversible name for a secret such as a session id."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class JsonLines:
    """Append-only JSON lines, flushed per line: a crash loses nothing already written."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file = open(path, "a")  # noqa: SIM115 - closed in close()

    def write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(jsonable(record)) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


# --- reading what someone else may have written --------------------------------------------------

MAX_META_BYTES = 64 << 20  # a meta.json: far more than any faea writes
MAX_LOG_BYTES = 512 << 20  # a tool-call log
MAX_JSON_DEPTH = 64  # faea's own files nest a handful of levels


class UnreadableFileError(FaeaError):
    """A file that cannot be read as what it should be (the message says what and why)."""


class RefusedFileError(UnreadableFileError):
    """A file no reader should go on from: not a regular file, too large, or nested too deep. Every
    command that reads one exits 2 at once, whatever else it was given."""


def read_bounded(path: Path, limit: int, what: str = "such a file") -> bytes:
    """The bytes of the regular file at `path` (links followed), refusing more than `limit` of them
    (`what` the file should be, for the message)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO must not block the open
    except FileNotFoundError:
        raise UnreadableFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise UnreadableFileError(f"{path}: cannot be opened ({exc.strerror})") from None
    try:
        status = os.fstat(fd)
        if not stat.S_ISREG(status.st_mode):
            raise RefusedFileError(f"{path}: not a regular file ({_kind(status.st_mode)}); give a file faea wrote")
        too_big = f"{path}: more than {limit} bytes, more than {what} can be"
        if status.st_size > limit:  # refused before it is read; a file that grows is caught below
            raise RefusedFileError(too_big)
        chunks, total = [], 0
        while chunk := os.read(fd, min(1 << 20, limit + 1 - total)):
            total += len(chunk)
            if total > limit:
                raise RefusedFileError(too_big)
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise UnreadableFileError(f"{path}: cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISFIFO, "a FIFO")):
        if test(mode):
            return name
    return "not a plain file"


def parse_json(text: str | bytes, where: str) -> Any:
    """JSON, nested at most `MAX_JSON_DEPTH` deep; raises `UnreadableFileError` naming `where`."""
    try:
        value = json.loads(text)
    except RecursionError:
        raise RefusedFileError(f"{where}: JSON nested deeper than {MAX_JSON_DEPTH} levels") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UnreadableFileError(f"{where}: not JSON ({exc})") from None
    if _depth(value) > MAX_JSON_DEPTH:
        raise RefusedFileError(f"{where}: JSON nested deeper than {MAX_JSON_DEPTH} levels")
    return value


def _depth(value: Any) -> int:
    deepest, pending = 0, [(value, 1)]
    while pending:
        item, level = pending.pop()
        if isinstance(item, dict | list):
            deepest = max(deepest, level)
            if level <= MAX_JSON_DEPTH:
                pending += [(v, level + 1) for v in (item.values() if isinstance(item, dict) else item)]
    return deepest


def read_json(path: Path, limit: int = MAX_META_BYTES, what: str = "such a file") -> Any:
    """A JSON file read with `read_bounded` and `parse_json`."""
    return parse_json(read_bounded(path, limit, what), str(path))


def read_json_object(path: Path, limit: int = MAX_META_BYTES, what: str = "such a file") -> dict[str, Any]:
    value = read_json(path, limit, what)
    if not isinstance(value, dict):
        raise UnreadableFileError(f"{path}: the top level must be a JSON object, got {type(value).__name__}")
    return value


def read_json_lines(path: Path, limit: int = MAX_LOG_BYTES) -> tuple[list[dict[str, Any]], list[int]]:
    """The objects of a JSON-lines file, and the 1-based numbers of the lines that are not one."""
    records, bad = [], []
    for number, line in enumerate(read_bounded(path, limit).decode(errors="replace").splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = parse_json(line, f"{path}:{number}")
        except UnreadableFileError:
            bad.append(number)
            continue
        if isinstance(record, dict):
            records.append(record)
        else:
            bad.append(number)
    return records, bad
