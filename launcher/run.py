"""One agent run on one task: prompt, server, agent, verification, results.

The agent is a host of a model (`faea.launcher.hosts`: Claude through the Claude Agent SDK, the
Codex CLI, the Gemini CLI) with our server attached over stdio, or faea's scripted agent; `auto`
is Claude when an Anthropic API key is configured and the scripted agent otherwise, so the main
job always runs and the results say which agent ran. Success in meta.json is what the server
saw and what `faea replay` reproduces in a fresh simulator, never the agent's say-so.

A task folder holds: prompt.md, meta.json, episode.json and video.mp4 (of the successful try),
tool_calls.jsonl (every tool call: from the SDK hooks for Claude, from the CLI's events for the
other hosts, the server's own log for the scripted agent), transcript.jsonl (the host's messages in
its own format; the scripted agent has no transcript) beside transcript.normalized.jsonl (the same
for every host), cli_stderr.log, and server/ (the server's own session folder and log).

Given a warm `faea.server.worker.pool.WorkerPool` (a batch passes one), the scripted agent talks to the
server in this process (the same tools, over the SDK's in-memory transport rather than stdio) and
the session and the replay take their simulator from the pool: no process starts and no simulator
is imported per run. A host keeps its own `faea serve` over stdio (its CLI runs it) with a fresh
worker; only its replay uses the pool.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import anyio

from faea.adapters.registry import check_task
from faea.agent_config import AgentSettings, serve_args
from faea.launcher.hosts import SCRIPTED, get_host
from faea.prompts import PILOT_MAX_TRIES, render, skill_tier
from faea.server.files import now, read_json_object, write_json
from faea.server.session.config import ServerConfig
from faea.server.worker.pool import COLD, WorkerSource
from faea.skills import NoSkillError

AgentChoice = Literal["auto", "claude", "codex", "gemini", "scripted"]
FailureVideos = Literal["last", "all", "none"]
API_KEY_VARIABLES = ("ANTHROPIC_API_KEY", "ANTHROPIC_AUTH_TOKEN", "CLAUDE_CODE_OAUTH_TOKEN")
VIDEO_SIZE = (480, 480)


@dataclass(frozen=True)
class RunRequest:
    benchmark: str
    task: str
    seed: int = 0
    prompt: str = "baseline"
    settings: AgentSettings = field(default_factory=AgentSettings)
    agent: AgentChoice = "auto"
    # A run that fails films its tries by replay once it is over (`film_failures`): the last, all, or none.
    failure_videos: FailureVideos = "last"


def task_folder(out_root: Path, request: RunRequest) -> Path:
    return out_root / request.benchmark / request.task.replace("/", "_") / f"seed-{request.seed}"


def fresh_folder(folder: Path) -> Path:
    """`folder`, or `folder.run-2`, `folder.run-3`, ... if it already holds something: never overwrite
    (``seed-0.run-2`` is the second run on seed 0, not a range of seeds)."""
    candidate, n = folder, 1
    while candidate.exists() and any(candidate.iterdir()):
        n += 1
        candidate = folder.with_name(f"{folder.name}.run-{n}")
    candidate.mkdir(parents=True, exist_ok=True)
    return candidate


def api_key_configured(env: dict[str, str] | None = None) -> bool:
    env = os.environ if env is None else env
    return any(env.get(name) for name in API_KEY_VARIABLES)


def describe_error(exc: BaseException) -> str:
    """The innermost message of an exception (task groups wrap the one that matters)."""
    while getattr(exc, "exceptions", None):  # an exception group (the builtin is 3.11+)
        exc = exc.exceptions[0]  # type: ignore[attr-defined]
    return f"{type(exc).__name__}: {exc}"


async def _run_scripted(request: RunRequest, server: list[str] | Any) -> dict[str, Any]:
    """The scripted agent against `server`: a `faea serve` command line (stdio) or a server object."""
    from mcp.client import Client

    from faea.launcher.scripted import server_parameters
    from faea.skills.agent import MAX_TRIES, found_in, solve

    target = server_parameters(server) if isinstance(server, list) else server
    tries, tier = request.settings.max_tries or MAX_TRIES, request.settings.tools
    try:
        async with Client(target) as client:
            report = await solve(client, request.benchmark, request.task, video=False, max_tries=tries, tier=tier)
    except BaseException as exc:  # a goal without a skill, found at reset: say which, without the task group
        missing = found_in(exc, NoSkillError)
        if missing is None:
            raise
        raise missing from None
    return {
        "agent": "scripted",
        "stop_reason": report["stop_reason"],
        "turns": None,
        "tool_calls": report["tool_calls"],
        "tool_errors": report["tool_errors"],
        "input_tokens": 0,
        "output_tokens": 0,
        "cost_usd": 0.0,
    }


def choose_agent(choice: AgentChoice) -> tuple[str, str | None]:
    """The agent to run and, when falling back, why."""
    if choice == "auto":
        if api_key_configured():
            return "claude", None
        return "scripted", f"no API key configured ({' / '.join(API_KEY_VARIABLES)}): running the scripted agent"
    if choice != SCRIPTED:
        get_host(choice)  # an unknown name lists the valid ones
    return choice, None


def check_host(agent: str, settings: AgentSettings) -> str | None:
    """Fail before anything starts when `agent`'s host cannot reach a model (its own reason, what to
    do); returns a notice of the limits it cannot keep, if any."""
    if agent == SCRIPTED:
        return None
    host = get_host(agent)
    host.check_ready({**os.environ, **settings.env})
    if host.reports_cost or settings.max_budget_usd is None:
        return None
    return f"{host.label} reports no cost: --max-budget is not enforced (the turn and time limits are)"


def check_scripted(benchmark: str, task: str) -> None:
    """Fail before starting anything when the scripted agent has no skill for the task."""
    from faea.adapters.registry import get_benchmark
    from faea.skills import covers

    instruction = next((t.instruction for t in get_benchmark(benchmark).tasks() if t.id == task), "")
    if not covers(benchmark, task, instruction):
        raise NoSkillError(
            f"no scripted skill for {benchmark} task {task!r}; set ANTHROPIC_API_KEY to run Claude on it"
        )


def _scripted_server(
    request: RunRequest, serve: dict[str, Any], argv: list[str], workers: WorkerSource | None, live: Any
) -> Any:
    """The scripted agent's server: `faea serve` over stdio (`argv`), or, on a warm pool, built in this
    process (its session on the batch's live view, with `live`)."""
    if workers is None:
        return argv
    from faea.server.mcp.server import build_server

    return build_server(server_config_for(request.benchmark, request.task, **serve), workers=workers, live=live)


def server_config_for(benchmark: str, task: str, **serve: Any) -> ServerConfig:
    """The `ServerConfig` that ``faea serve`` builds from `serve_args(benchmark, task, **serve)`, built here
    without the command line (tests/launcher/test_run.py checks that the two agree)."""
    from faea.adapters.safety import parse_limits
    from faea.server.session.perturb import parse_perturbation

    perturb, safety = serve.pop("perturb", None), serve.pop("safety", None)
    observation = serve.pop("observation", None) or "state"
    out = serve.pop("out", None)
    return ServerConfig(
        benchmark=benchmark,
        task=task,
        out_root=Path(out) if out is not None else ServerConfig.out_root,
        observation=observation,
        perturbation=parse_perturbation(perturb) if perturb else None,
        safety=parse_limits(safety) if safety else None,
        **{k: v for k, v in serve.items() if v is not None},
    )


def _initial_meta(request: RunRequest, agent: str, max_tries: int | None) -> dict[str, Any]:
    """meta.json as a run starts: what was asked and under which limits and conditions."""
    settings = request.settings
    return {
        "benchmark": request.benchmark,
        "task": request.task,
        "seed": request.seed,
        "prompt": request.prompt,
        "model": settings.model if agent != SCRIPTED else None,
        "agent": agent,
        "max_tries": max_tries,
        "max_episode_steps": settings.max_episode_steps,
        "coding_tools": settings.coding_tools,
        "limits": {
            "max_turns": settings.max_turns,
            "time_limit_s": settings.time_limit_s,
            "max_budget_usd": settings.max_budget_usd,
            "max_tries": max_tries,
        },
        "observation": settings.observation,
        "tools": settings.tools,
        "perturbation": settings.perturb,
        "safety_limits": settings.safety,
        "finished": False,
        "started_at": now(),
    }


async def run_task(
    request: RunRequest, folder: Path, on_notice: Any = print, workers: WorkerSource | None = None, live: Any = None
) -> dict[str, Any]:
    """Run one agent session on one task into `folder` (empty or new); returns meta.json's content.

    `workers`: a warm pool to take simulators from (see the module docstring); None runs everything
    in fresh processes, as `faea run` does. `live`: the batch's live-view hub (scripted runs on a pool).
    """
    agent, notice = choose_agent(request.agent)
    if agent == "scripted":
        check_scripted(request.benchmark, request.task)
    if notice:
        on_notice(notice)
    folder.mkdir(parents=True, exist_ok=True)
    settings = request.settings
    max_tries = PILOT_MAX_TRIES if request.prompt == "pilot" else settings.max_tries
    prompt = render(
        request.prompt,
        task_description=check_task(request.benchmark, request.task).instruction,
        benchmark=request.benchmark,
        task_id=request.task,
        max_tries=max_tries,
        skill_tier=skill_tier(settings.tools),
    )
    (folder / "prompt.md").write_text(prompt)
    server_dir = folder / "server"
    serve = {
        "seed": request.seed,
        "session_dir": server_dir,
        "max_tries": max_tries,
        "max_episode_steps": settings.max_episode_steps,
        "agent": agent,
        **settings.serve_options(),
    }
    server_argv = serve_args(request.benchmark, request.task, **serve)
    meta = _initial_meta(request, agent, max_tries)
    write_json(folder / "meta.json", meta)
    wall = time.perf_counter()
    try:
        if agent != SCRIPTED:
            outcome = await get_host(agent).run(settings, folder, prompt, server_argv)
            if outcome.get("cost_usd") is None and not get_host(agent).reports_cost:
                meta["limits"]["unenforced"] = ["max_budget_usd"]  # no cost reported: no budget to keep
        else:
            outcome = await _run_scripted(request, _scripted_server(request, serve, server_argv, workers, live))
            # No SDK hooks without the SDK: the server's own log is this run's tool-call log.
            shutil.copyfile(server_dir / "tool_calls.jsonl", folder / "tool_calls.jsonl")
    except BaseException as exc:  # interrupted or failed: say so, keep what exists
        interrupted = isinstance(exc, KeyboardInterrupt | anyio.get_cancelled_exc_class())
        meta.update(
            stop_reason="interrupted" if interrupted else f"error: {describe_error(exc)}",
            wall_s=round(time.perf_counter() - wall, 2),
        )
        with anyio.CancelScope(shield=True):
            meta.update(await verify(folder, server_dir, workers=workers or COLD))
        write_json(folder / "meta.json", meta)
        raise
    meta.update(outcome)
    meta["wall_s"] = round(time.perf_counter() - wall, 2)
    meta.update(await verify(folder, server_dir, workers=workers or COLD, failures=request.failure_videos))
    write_json(folder / "meta.json", meta)  # the audit reads the run's outcome from it
    meta["audit"] = audit_summary(folder)
    meta["finished"] = True
    meta["finished_at"] = now()
    write_json(folder / "meta.json", meta)
    return meta


def audit_summary(folder: Path) -> dict[str, Any]:
    """`faea audit`'s verdict on the run, for meta.json (``audit``); an audit that fails says so."""
    from faea.launcher.audit import audit_run

    try:
        return audit_run(folder).summary()
    except Exception as exc:  # the audit must never cost a run its results
        return {"passed": None, "error": describe_error(exc)}


async def verify(
    folder: Path, server_dir: Path, video: bool = True, workers: WorkerSource = COLD, failures: FailureVideos = "none"
) -> dict[str, Any]:
    """Success as the server recorded it, confirmed by replaying the episode in a fresh simulator
    (a new process, or a warm pool's simulator reset to a state proven equal to a new one's); a run
    that did not succeed has its `failures` filmed by replay (`film_failures`)."""
    from faea.server.replay import replay
    from faea.server.session.episode import EpisodeFormatError, load_episode

    unverified = {"success": False, "server_success": None, "replay_success": None, "num_tries": 0}
    server_meta_path = server_dir / "meta.json"
    if not server_meta_path.exists():
        return {**unverified, "note": "the server wrote no meta.json (did it start?); see cli_stderr.log"}
    server_meta = read_json_object(server_meta_path)
    if "num_tries" not in server_meta:
        return {**unverified, "note": f"{server_meta_path} was not written by this run's server"}
    verified: dict[str, Any] = {
        "server_success": server_meta["success"],
        "num_tries": server_meta["num_tries"],
        "tries_to_success": server_meta["tries_to_success"],
        "steps": server_meta["steps"],
        "server_tool_calls": server_meta["tool_calls"],
        "simulator_crashes": server_meta["simulator_crashes"],
        "safety_violations": server_meta.get("safety_violations", 0),
        "operator_notes": server_meta.get("operator_notes", 0),  # a coached run (the live view's notes)
        "episode_digest": server_meta.get("episode_digest"),
        "replay_success": None,
    }
    episode_path = server_dir / "episode.json"
    if server_meta["success"] and episode_path.exists():
        shutil.copyfile(episode_path, folder / "episode.json")
        try:
            episode = load_episode(episode_path)
            report = await replay(
                episode,
                video=folder / "video.mp4" if video else None,
                size=VIDEO_SIZE,
                claimed_digest=server_meta.get("episode_digest"),
                workers=workers,
            )
        except EpisodeFormatError as exc:
            verified["note"] = str(exc)
        else:
            verified["replay_success"] = bool(report["reproduced"])
            if report["differences"]:
                verified["replay_differences"] = report["differences"]
            if video:
                verified["video"] = "video.mp4"
                verified["video_camera"] = report.get("camera")
                verified["video_playback"] = report.get("playback")
    elif video and failures != "none":
        verified["failure_videos"] = await film_failures(folder, server_dir, server_meta, failures, workers)
    verified["success"] = bool(server_meta["success"] and verified["replay_success"])
    return verified


async def film_failures(
    folder: Path, server_dir: Path, server_meta: dict[str, Any], which: FailureVideos, workers: WorkerSource
) -> list[dict[str, Any]]:
    """Film a failed run's tries (`which`: the last, or all) by replaying their episodes once the run
    is over, so the agent's time is not spent on it: ``videos/try-N.mp4``, each with whether its replay
    ended in the try's own final state (``reproduced``), its camera and how it plays."""
    from faea.server.replay import replay
    from faea.server.session.episode import EpisodeFormatError, load_episode
    from faea.server.worker.handle import WorkerError

    tries = [t["try"] for t in server_meta.get("tries") or [] if isinstance(t, dict) and isinstance(t.get("try"), int)]
    films = []
    for number in tries[-1:] if which == "last" else tries:
        entry: dict[str, Any] = {"try": number, "video": f"videos/try-{number}.mp4"}
        try:
            report = await replay(
                load_episode(server_dir, number), video=folder / entry["video"], size=VIDEO_SIZE, workers=workers
            )
        except (EpisodeFormatError, WorkerError) as exc:
            films.append({"try": number, "error": str(exc)})
            continue
        films.append(entry | {"camera": report["camera"], "reproduced": report["reproduced"], **report["playback"]})
    return films
