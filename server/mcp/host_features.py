"""What MCP hosts offer their users beside the tools: the task prompts, and the server's resources.

* **Prompts** `baseline`, `coaching`, `pilot` (`faea.prompts`), filled from the task this server
  serves: its instruction, benchmark and id, and the try limit (pilot: the given one, default 10;
  the others: the server's own, when it has one). Claude Code lists each as the slash command
  ``/mcp__<server>__<prompt>``.
* **Resources**: ``faea://tasks`` (the benchmark's task catalogue, JSON), ``faea://docs/tools``
  (the tool contract, docs/tools.md, where the source tree is installed), and the caller's own
  session folder: ``faea://session/{name}`` (meta.json, tool_calls.jsonl, episode.json, worker.log)
  and ``faea://session/videos/{name}`` (its recordings, as `record` stop links them).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mcp.server.mcpserver import Context
from mcp.server.mcpserver.exceptions import ResourceError

from faea.server.session.config import ServerConfig

if TYPE_CHECKING:
    from faea.server.mcp.arguments import StrictServer

SESSION_FILES = ("meta.json", "tool_calls.jsonl", "episode.json", "worker.log")
DOCS = Path(__file__).resolve().parents[2] / "docs"
VIDEO_URI = "faea://session/videos/{name}"


def _instruction(config: ServerConfig) -> str:
    from faea.adapters.registry import check_task

    return check_task(config.benchmark, config.task).instruction


def add_prompts(app: StrictServer, config: ServerConfig) -> None:
    from faea.prompts import PILOT_MAX_TRIES, render, skill_tier

    def filled(variant: str, max_tries: int | None) -> str:
        return render(
            variant,
            task_description=_instruction(config),
            benchmark=config.benchmark,
            task_id=config.task,
            max_tries=max_tries if max_tries is not None else "no limit",
            skill_tier=skill_tier(config.tools),
        )

    @app.prompt(name="baseline", description=f"Solve {config.benchmark} task {config.task}: the FAEA paper's prompt")
    def baseline() -> str:
        return filled("baseline", config.max_tries)

    @app.prompt(name="coaching", description=f"Solve {config.benchmark} task {config.task}, with the coaching tips")
    def coaching() -> str:
        return filled("coaching", config.max_tries)

    @app.prompt(name="pilot", description=f"Solve {config.benchmark} task {config.task} in at most N tries")
    def pilot(max_tries: str = str(PILOT_MAX_TRIES)) -> str:
        try:
            tries = int(max_tries)
        except ValueError:
            raise ValueError(f"max_tries must be a whole number of tries, got {max_tries!r}") from None
        return filled("pilot", tries)


def add_resources(app: StrictServer, config: ServerConfig) -> None:
    @app.resource(
        "faea://tasks", name="tasks", description=f"every {config.benchmark} task", mime_type="application/json"
    )
    def tasks() -> str:
        from faea.adapters.registry import get_benchmark

        catalogue = get_benchmark(config.benchmark).tasks()
        return json.dumps([{"id": t.id, "suite": t.suite, "instruction": t.instruction} for t in catalogue])

    @app.resource("faea://docs/tools", name="tool contract", description="docs/tools.md", mime_type="text/markdown")
    def tool_contract() -> str:
        path = DOCS / "tools.md"
        if not path.is_file():
            raise ResourceError("docs/tools.md is not installed here (it ships with faea's source tree)")
        return path.read_text()

    @app.resource(
        "faea://session/{name}",
        name="session file",
        description=f"this session's own files: {', '.join(SESSION_FILES)}",
    )
    async def session_file(name: str, ctx: Context) -> str:
        if name not in SESSION_FILES:
            raise ResourceError(f"no session file {name!r}; valid: {', '.join(SESSION_FILES)}")
        return (await _session_folder(ctx) / name).read_text()

    @app.resource(VIDEO_URI, name="session video", description="a recording of this session", mime_type="video/mp4")
    async def session_video(name: str, ctx: Context) -> bytes:
        folder = (await _session_folder(ctx)) / "videos"
        videos = sorted(p.name for p in folder.glob("*.mp4")) if folder.is_dir() else []
        if name not in videos:
            raise ResourceError(f"no video {name!r} in this session; its videos: {', '.join(videos) or 'none yet'}")
        return (folder / name).read_bytes()


async def _session_folder(ctx: Context) -> Path:
    from faea.server.mcp.tool_calls import session_for

    session = await session_for(ctx, ctx.request_context.lifespan_context)
    if not session.folder.exists:
        raise ResourceError("this session has no folder yet: call reset first")
    return session.out_dir


def video_link(path: str) -> dict[str, Any]:
    """A `record` stop's video as an MCP resource link (the content block beside its path)."""
    name = Path(path).name
    return {"uri": VIDEO_URI.format(name=name), "name": name, "mime_type": "video/mp4"}
