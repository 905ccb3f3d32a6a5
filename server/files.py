"""Small helpers for what faea writes to disk: atomic JSON, JSON lines, timestamps, capped echoes.

One copy for the whole project: the server's sessions and the launcher's task folders both use
these, so every meta.json is written the same way (atomically: a reader or a crash never sees
half a file) and every log line the same way (flushed per line: a crash loses nothing written).
"""

from __future__ import annotations

import hashlib
import json
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from pydantic_core import to_jsonable_python

# Values echoed back in errors and logs are cut to this many characters: a client that sends a
# 64 MB camera name gets a short error, and the log does not grow by 64 MB.
ECHO_LIMIT = 200


def now() -> str:
    """The current UTC time, ISO 8601 with milliseconds."""
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def write_json(path: Path, payload: Any, indent: int | None = 2) -> None:
    """Write atomically: a reader (or a crash) never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(jsonable(payload), indent=indent) + "\n")
    os.replace(tmp, path)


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
