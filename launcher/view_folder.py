"""`faea view FOLDER`: a finished session, run or batch folder on the live view's page (docs/view.md).

A session's timeline comes from its server log (``tool_calls.jsonl``: the server's own, whole results),
its frames from its recordings (choose a call: the video of that try seeks to the call's step) or,
for a successful try without one, by deterministic replay of its episode (`faea.launcher.view_replay`), and
a batch's overview (planned, done, solved, errored, an ETA while it runs) from its manifest and
meta.json files, read again at every request, so a running batch's page keeps up.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from mcp_types import CallToolResult

from faea.contract.errors import FaeaError
from faea.launcher.report import MANIFEST, collect_runs
from faea.launcher.view_replay import ReplayFrames, episodes_of
from faea.server.files import MAX_LOG_BYTES, read_bounded, read_json_object
from faea.server.live.hub import SessionLive

_VIDEO = re.compile(r"try-(\d+)-t(\d+)(?:-\d+)?\.mp4$")
BATCH = "_batch"  # the files route's name for a batch's own files (its report)
_REPORT_FILES = (".html", ".png", ".csv", ".md", ".mp4")


class NotAViewableFolder(FaeaError):
    """A folder that holds no session, run or batch; the message says what `faea view` takes."""


def _server_folder(folder: Path) -> Path | None:
    """Where a run's or session's server log is: the folder itself, or its ``server/`` (a `faea run` folder)."""
    for candidate in (folder / "server", folder):
        if (candidate / "tool_calls.jsonl").is_file() and (candidate / "meta.json").is_file():
            return candidate
    return None


class FolderView:
    """The sessions of a finished folder, as the page's `Sessions`."""

    def __init__(self, root: Path) -> None:
        self.root = root.resolve()
        self.sessions: dict[str, SessionLive] = {}
        self._folders: dict[str, Path] = {}
        self._episodes: dict[str, dict[int, dict[str, Any]]] = {}
        self.replays = ReplayFrames()
        self.manifest = self._manifest()
        folders = self._run_folders() if self.manifest is not None else [self.root]
        for folder in folders:
            server = _server_folder(folder)
            if server is not None:
                self._add_checked(folder, server)
        if not self.sessions and self.manifest is None:
            raise NotAViewableFolder(
                f"{root} holds no session (meta.json and tool_calls.jsonl), run (server/ inside) or batch "
                f"({MANIFEST}); give `faea view` one of those"
            )

    def _manifest(self) -> dict[str, Any] | None:
        path = self.root / MANIFEST
        return read_json_object(path) if path.is_file() else None

    def _run_folders(self) -> list[Path]:
        return [Path(row["folder"]) for row in collect_runs(self.root, self.manifest) if row["folder"]]

    def _add_checked(self, folder: Path, server: Path) -> None:
        """`_add`, with a folder whose files are not what faea writes refused in one line (never a traceback)."""
        try:
            self._add(folder, server)
        except (TypeError, ValueError, KeyError, AttributeError, RecursionError) as exc:
            raise NotAViewableFolder(
                f"{server} is not a session folder faea wrote (its meta.json or tool_calls.jsonl is malformed: "
                f"{type(exc).__name__}: {str(exc)[:200]}); give `faea view` a folder as faea left it"
            ) from None

    def _add(self, folder: Path, server: Path) -> None:
        meta = read_json_object(server / "meta.json")
        name = str(folder.relative_to(self.root)) if folder != self.root else folder.name
        key = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-") or "session"
        live = SessionLive(None, {"benchmark": meta.get("benchmark"), "task": meta.get("task")}, key)
        for record in _records(server / "tool_calls.jsonl"):
            entry = live.call_started(str(record["tool"]), record.get("arguments") or {})
            structured = _structured(record.get("result"))
            result = CallToolResult(content=[], structured_content=structured) if structured else None
            live.call_ended(entry, result, record.get("error"), (record.get("duration_ms") or 0) / 1000)
            if record.get("cancelled"):
                entry["cancelled"] = True
            if record.get("operator_notes"):
                entry["notes"] = record["operator_notes"]
        live.status["success"] = bool(meta.get("success"))
        self._episodes[key] = episodes_of(server)
        live.status["replayable"] = sorted(self._episodes[key])
        live.status["videos"] = self._videos(key, server, meta)
        if live.status.get("cameras"):
            live.camera = live.status["cameras"][0]
        self.sessions[key] = live
        self._folders[key] = server

    def _videos(self, key: str, server: Path, meta: dict[str, Any]) -> list[dict[str, Any]]:
        hz = _control_hz(server) or 1.0
        videos = []
        for relative in meta.get("videos") or []:
            found = _VIDEO.search(str(relative))
            if found and (server / relative).is_file():
                url = f"/files/{key}/{relative}"
                videos.append({"try": int(found[1]), "from_t": int(found[2]), "url": url, "hz": hz})
        return sorted(videos, key=lambda v: (v["try"], v["from_t"]))

    def get(self, session_id: str | None) -> SessionLive:
        if session_id is None:
            if not self.sessions:
                raise LookupError("this batch has no run with a server log yet")
            return list(self.sessions.values())[-1]
        if session_id not in self.sessions:
            raise LookupError(f"no session {session_id[:60]!r}; sessions: {', '.join(self.sessions) or 'none'}")
        return self.sessions[session_id]

    def file(self, session_id: str, relative: str) -> Path | None:
        """A session's recording, or (`BATCH`) a file of the batch's report and the videos it links;
        nothing outside the folder, nothing but those kinds of file."""
        folder = (
            (self.root if self.manifest is not None else None) if session_id == BATCH else self._folders.get(session_id)
        )
        kinds = _REPORT_FILES if session_id == BATCH else (".mp4",)
        if folder is None or not relative.endswith(kinds):
            return None
        path = (folder / relative).resolve()
        return path if path.is_file() and path.is_relative_to(folder) else None

    async def replay_frame(self, session_id: str, try_index: int, t: int, camera: str | None) -> tuple[bytes, int]:
        """The scene of a session's successful try after control step `t`, by deterministic replay."""
        episodes = self._episodes.get(self.get(session_id).id, {})
        episode = episodes.get(try_index)
        if episode is None:
            tries = ", ".join(map(str, episodes)) or "none"
            raise LookupError(f"try {try_index} of this session has no episode to replay; tries with one: {tries}")
        return await self.replays.frame(episode, t, camera)

    def overview(self) -> dict[str, Any] | None:
        """A batch's overview (`batch_overview`), with the runs that started since the page opened."""
        if self.manifest is None:
            return None
        for folder in self._run_folders():
            server = _server_folder(folder)
            if server is not None and server not in self._folders.values():
                self._add_checked(folder, server)
        return batch_overview(self.root, self.manifest)


def batch_overview(root: Path, manifest: dict[str, Any], parallel: int | None = None) -> dict[str, Any]:
    """A batch's counts (planned, done, solved, errored), an ETA while runs remain (`parallel` at a
    time), and its report."""
    rows = collect_runs(root, manifest)
    done = [r for r in rows if r["status"] in ("solved", "failed", "errored")]
    minutes = [r["minutes"] for r in done if r["minutes"] is not None]
    left = len(rows) - len(done)
    parallel = max(1, int(parallel or manifest.get("parallel") or 1))
    eta = round(sum(minutes) / len(minutes) * left / parallel, 1) if minutes and left else None
    return {
        "planned": len(rows),
        "done": len(done),
        "solved": sum(r["status"] == "solved" for r in rows),
        "errored": sum(r["status"] == "errored" for r in rows),
        "eta_min": eta,
        "report": f"/files/{BATCH}/report/report.html" if (root / "report" / "report.html").is_file() else None,
    }


def _records(path: Path) -> list[dict[str, Any]]:
    records = []
    for line in read_bounded(path, MAX_LOG_BYTES, "a tool-call log").decode("utf-8", "replace").splitlines():
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            continue
        if isinstance(record, dict) and isinstance(record.get("tool"), str):
            records.append(record)
    return records


def _structured(text: Any) -> dict[str, Any] | None:
    """A logged result's structured content: its first line is the result's compact JSON."""
    if not isinstance(text, str) or not text.startswith("{"):
        return None
    try:
        value = json.loads(text.split("\n", 1)[0])
    except (json.JSONDecodeError, RecursionError):
        return None
    return value if isinstance(value, dict) else None


def _control_hz(server: Path) -> float | None:
    for record in _records(server / "tool_calls.jsonl"):
        if record["tool"] == "reset":
            structured = _structured(record.get("result")) or {}
            hz = (structured.get("action") or {}).get("control_hz")
            if isinstance(hz, int | float):
                return float(hz)
    return None
