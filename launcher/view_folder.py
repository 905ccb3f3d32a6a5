"""`faea view FOLDER`: a finished session, run or batch folder, or a folder holding them, on the live
view's page (docs/view.md).

A session's timeline comes from its server log (``tool_calls.jsonl``: the server's own, whole results),
its frames from its recordings (choose a call: the video of that try seeks to the call's step) or, for
a try without one, by deterministic replay of its episode (`faea.launcher.view_replay`): every try has
one (``episodes/try-N.json``), failed ones too, except in folders written before faea kept them. Each
try's entry in the status (``try_views``) says where its frames come from and, when they cannot be
had, why, in words; the page opens a finished session on the end of its last try. A batch's overview
(planned, done, solved, errored, an ETA while it runs) comes from its manifest and meta.json files,
read again at every request, so a running batch's page keeps up. A folder that is none of these but
holds some (``runs/``) lists every session, run and batch under it.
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
from faea.server.files import MAX_LOG_BYTES, UnreadableFileError, read_bounded, read_json_object
from faea.server.live.hub import SessionLive
from faea.server.worker.handle import WorkerError

_VIDEO = re.compile(r"try-(\d+)-t(\d+)(?:-\d+)?\.mp4$")
BATCH = "_batch"  # the files route's name for a batch's own files (its report)
_REPORT_FILES = (".html", ".png", ".csv", ".md", ".mp4")
MAX_LISTED = 500  # sessions a parent folder's page lists (the newest)


class NotAViewableFolder(FaeaError):
    """A folder that holds no session, run or batch; the message says what `faea view` takes."""


def _server_folder(folder: Path) -> Path | None:
    """Where a run's or session's server log is: the folder itself, or its ``server/`` (a `faea run` folder)."""
    for candidate in (folder / "server", folder):
        if (candidate / "tool_calls.jsonl").is_file() and (candidate / "meta.json").is_file():
            return candidate
    return None


def folders_under(root: Path) -> list[Path]:
    """Every session and run folder under `root` (a run's own ``server/`` is part of the run), oldest first."""
    found: dict[Path, float] = {}
    for log in root.rglob("tool_calls.jsonl"):
        folder = log.parent
        if folder.name == "server" and (folder.parent / "meta.json").is_file():
            folder = folder.parent
        if _server_folder(folder) is not None:
            found[folder] = log.stat().st_mtime
    return sorted(found, key=lambda f: (found[f], str(f)))


class FinishedSession(SessionLive):
    """A session of a finished folder: the page's `SessionLive`, and where it lies under the view's root."""

    def __init__(self, title: dict[str, Any], key: str, folder: str) -> None:
        super().__init__(None, title, key)
        self.folder = folder

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "folder": self.folder}


class FolderView:
    """The sessions of a finished folder, as the page's `Sessions`."""

    def __init__(self, root: Path) -> None:
        self.root = root.resolve()
        self.sessions: dict[str, SessionLive] = {}
        self._folders: dict[str, Path] = {}
        self._runs: dict[str, Path] = {}  # a `faea run` folder around its server's (films of whole tries)
        self._episodes: dict[str, dict[int, dict[str, Any]]] = {}
        self.replays = ReplayFrames()
        self.manifest = self._manifest()
        self.parent = self.manifest is None and _server_folder(self.root) is None
        if self.manifest is not None:
            folders = self._run_folders()
        else:
            folders = folders_under(self.root)[-MAX_LISTED:] if self.parent else [self.root]
        for folder in folders:
            server = _server_folder(folder)
            if server is not None:
                self._add_checked(folder, server)
        if not self.sessions and self.manifest is None:
            raise NotAViewableFolder(
                f"{root} holds no session (meta.json and tool_calls.jsonl), run (server/ inside) or batch "
                f"({MANIFEST}), nor any folder below it that does; give `faea view` one of those"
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
        title = {"benchmark": meta.get("benchmark"), "task": meta.get("task"), "seed": meta.get("seed")}
        live = FinishedSession(title, key, name)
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
        self._episodes[key], unreadable = episodes_of(server)
        live.status["replayable"] = sorted(self._episodes[key])
        live.status["videos"] = self._videos(key, server, meta) + _run_videos(key, folder, server, meta)
        live.status["try_views"] = try_views(
            live.status, self._episodes[key], unreadable, (server / "episodes").is_dir()
        )
        if live.status.get("cameras"):
            live.camera = live.status["cameras"][0]
        self.sessions[key] = live
        self._folders[key] = server
        self._runs[key] = folder

    def _videos(self, key: str, server: Path, meta: dict[str, Any]) -> list[dict[str, Any]]:
        hz = _control_hz(server) or 1.0
        playback = meta.get("video_playback") if isinstance(meta.get("video_playback"), dict) else {}
        videos = []
        for relative in meta.get("videos") or []:
            found = _VIDEO.search(str(relative))
            if found and (server / relative).is_file():
                url = f"/files/{key}/{relative}"
                # Control steps a second of the video plays, and how much slower than real time that is
                # (videos before the slow-down was recorded play every step at the control rate).
                timing = playback.get(relative) if isinstance(playback.get(relative), dict) else {}
                steps_per_s = float(timing.get("steps_per_s") or hz)
                entry = {"try": int(found[1]), "from_t": int(found[2]), "url": url, "hz": steps_per_s}
                videos.append(entry | {"slowdown": round(hz / steps_per_s, 2)})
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
        kinds = _REPORT_FILES if session_id == BATCH else (".mp4",)
        batch = [self.root] if self.manifest is not None else []  # a batch's own files, only in a batch's view
        folders = batch if session_id == BATCH else [self._folders.get(session_id), self._runs.get(session_id)]
        for folder in folders:
            if folder is None or not relative.endswith(kinds):
                continue
            path = (folder / relative).resolve()
            if path.is_file() and path.is_relative_to(folder):
                return path
        return None

    async def replay_frame(self, session_id: str, try_index: int, t: int, camera: str | None) -> tuple[bytes, int]:
        """The scene of a session's try after control step `t`, by deterministic replay of its episode."""
        live = self.get(session_id)
        episodes = self._episodes.get(live.id, {})
        episode = episodes.get(try_index)
        if episode is None:
            view = next((v for v in live.status.get("try_views", []) if v["try"] == try_index), None)
            why = view["why"] if view and view.get("why") else "it has no episode to replay"
            raise LookupError(f"try {try_index} of this session cannot be shown: {why}")
        try:
            return await self.replays.frame(episode, t, camera)
        except WorkerError as exc:  # the simulator cannot run here (not installed, crashed): say so
            raise LookupError(f"try {try_index} cannot be replayed here: {exc}") from None

    def overview(self) -> dict[str, Any] | None:
        """A batch's overview (`batch_overview`), with the runs that started since the page opened; for a
        parent folder, the batches under it, each with its overview."""
        if self.parent:
            return {"folder": str(self.root), "batches": batches_under(self.root), "sessions": len(self.sessions)}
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


def _run_videos(key: str, folder: Path, server: Path, server_meta: dict[str, Any]) -> list[dict[str, Any]]:
    """A `faea run` folder's films of whole tries, made by replay: the successful try (``video.mp4``) and
    a failed run's tries (``failure_videos``), each from the try's reset."""
    if folder == server or not (folder / "meta.json").is_file():
        return []
    try:
        meta = read_json_object(folder / "meta.json")
    except UnreadableFileError:
        return []
    films = [dict(f) for f in meta.get("failure_videos") or [] if isinstance(f, dict) and f.get("video")]
    if meta.get("video") and isinstance(server_meta.get("tries_to_success"), int):
        films.append(
            {"try": server_meta["tries_to_success"], "video": meta["video"], **(meta.get("video_playback") or {})}
        )
    videos = []
    for film in films:
        if isinstance(film.get("try"), int) and (folder / str(film["video"])).is_file():
            hz = float(film.get("steps_per_s") or _control_hz(server) or 1.0)
            entry = {"try": film["try"], "from_t": 0, "url": f"/files/{key}/{film['video']}", "hz": hz}
            videos.append(entry | {"slowdown": film.get("slowdown", 1.0)})
    return videos


def batches_under(root: Path) -> list[dict[str, Any]]:
    """Each batch folder under `root` (a manifest inside), with its overview, or why it has none."""
    batches = []
    for manifest_path in sorted(root.rglob(MANIFEST)):
        folder = manifest_path.parent
        entry: dict[str, Any] = {"folder": str(folder.relative_to(root))}
        try:
            overview = batch_overview(folder, read_json_object(manifest_path))
        except (UnreadableFileError, FaeaError) as exc:
            entry["error"] = str(exc)
        else:
            entry |= {k: v for k, v in overview.items() if k != "report"}
        batches.append(entry)
    return batches


def try_views(
    status: dict[str, Any], episodes: dict[int, dict[str, Any]], unreadable: dict[int, str], kept_episodes: bool
) -> list[dict[str, Any]]:
    """For each try of a finished session: its last step, where its frames come from (``video``, ``replay``,
    or None) and, without frames, why, in words."""
    videos = {v["try"] for v in status.get("videos", [])}
    numbers = sorted({t["try"] for t in status.get("tries", []) if isinstance(t.get("try"), int)} | set(episodes))
    views = []
    for number in numbers:
        seen = next((t for t in status.get("tries", []) if t.get("try") == number), {})
        episode = episodes.get(number)
        end = int(episode["steps"] or 0) if episode and episode.get("steps") is not None else int(seen.get("t") or 0)
        source = "video" if number in videos else "replay" if episode is not None else None
        why = None
        if source is None:
            if number in unreadable:
                why = f"it was not recorded, and its episode cannot be replayed ({unreadable[number]})"
            elif kept_episodes:
                why = f"it was not recorded, and its episode (episodes/try-{number}.json) is missing"
            else:
                why = "it was not recorded, and the session was written before faea kept every try's episode"
        views.append({"try": number, "end_t": end, "source": source, "why": why})
    return views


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
