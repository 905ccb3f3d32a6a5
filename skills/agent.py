"""The scripted agent: the FAEA loop over the tools, with a strategy from the skill library.

It connects exactly as an agent would (an MCP client, `McpTools`), and plays the loop: reset,
observe, step, check success, and on failure reflect (the strategy reads how the try went) and try
again, up to `MAX_TRIES` (or the run's own limit: a server started with ``--max-tries`` says how many
tries are left in every reset, and the agent stops when none are, its run failed, not errored). The
episode limit (``--max-episode-steps``) is the server's: each try ends when its steps are spent. Under perturbed observations an object can be missing from a state (a
missed detection): the agent then keeps the object's last seen pose (`remembered`), as a tracker
would, and looks again while a pose the strategy needs was never seen (`NotSeen`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

from mcp.client import Client

from faea.skills import Chain, Strategy, TryReport, strategy_for
from faea.skills.goal_client import solve_goal
from faea.skills.mcp_tools import McpTools
from faea.skills.tools import ToolCallFailed, state_of
from faea.skills.world import LOOKS, NotSeen, Observed, remembered

MAX_TRIES = 3
# Whose reset states the goal in faea's vocabulary: with the skill tier, the scripted agent is the goal client.
GOAL_BENCHMARKS = frozenset({"libero", "maniskill", "robosuite", "metaworld"})
E = TypeVar("E", bound=BaseException)


def found_in(error: BaseException, kind: type[E]) -> E | None:
    """The first `kind` error in `error` or in the exception groups around it (an MCP client's task
    group wraps what a strategy raises), or None."""
    if isinstance(error, kind):
        return error
    for inner in getattr(error, "exceptions", ()):
        found = found_in(inner, kind)
        if found is not None:
            return found
    return None


async def play_try(
    tools: McpTools, strategy: Strategy, attempt: int, previous: TryReport | None, film: bool = False
) -> tuple[TryReport, str | None]:
    """One try: reset, then the strategy's moves until success, the episode limit, or it stops.

    Returns how it went and, when filmed, the session folder the video went to.
    """
    opening = await tools.reset()
    output_dir = None
    if film:
        started = await tools.record("start")
        output_dir = str(Path(str(started.path)).parent.parent)
    strategy.start(opening, attempt, previous)
    state, steps_left, success, steps = Observed(opening.state), opening.action.max_episode_steps, False, 0
    reason = "episode limit reached"
    while steps_left > 0 and not success:
        segments, state = await _next_move(tools, strategy, state)
        if segments is None:
            reason = str(strategy.failure) if strategy.failure else "the plan ran to its end without success"
            break
        try:
            result = await tools.step(segments)
        except ToolCallFailed as exc:
            reason = str(exc)
            break
        state = remembered(state, result.state)
        steps_left, success, steps = result.steps_left, result.success, result.t
    verdict = await tools.check_success()
    if film:
        await tools.record("stop")
    failure = None if verdict.success else strategy.failure
    reason = "" if verdict.success else reason
    report = TryReport(attempt, verdict.success, steps, state, reason, verdict.succeeded_at_step, failure)
    return report, output_dir


async def _next_move(tools: McpTools, strategy: Strategy, state: dict[str, Any]) -> tuple[Chain | None, dict[str, Any]]:
    """The strategy's move; while an object it needs has never been seen (missed detections), look again."""
    for _ in range(LOOKS):
        try:
            return strategy.next_move(state), state
        except NotSeen:
            state = remembered(state, state_of(await tools.get_obs()))
    return strategy.next_move(state), state


async def solve(
    client: Client,
    benchmark: str,
    task: str,
    *,
    video: bool = True,
    max_tries: int = MAX_TRIES,
    strategy: Strategy | None = None,
    tier: str = "primitives",
) -> dict[str, Any]:
    """Play tries until one succeeds or `max_tries` are spent; returns the run's real outcome,
    with why each failed try failed (`failed_tries`) and what the strategy learnt (`lessons`).

    With `tier` "skills" (a server started with --tools skills) on a benchmark whose reset gives a
    structured goal (`GOAL_BENCHMARKS`), the agent plans over the skill tools (`goal_client`)."""
    tools = McpTools(client)
    if tier == "skills" and strategy is None and benchmark in GOAL_BENCHMARKS:
        return await _solve_with_skills(tools, benchmark, task, video, max_tries)
    strategy = strategy or strategy_for(benchmark, task)
    report: TryReport | None = None
    output_dir = None
    failed: list[str] = []

    def outcome(success: bool, tries: int, stop_reason: str, steps: int | None) -> dict[str, Any]:
        return {**_outcome(benchmark, task, success, tries, tools, stop_reason, steps, output_dir),
                "failed_tries": failed, "lessons": list(strategy.notes)}  # fmt: skip

    attempt = 0
    while attempt < max_tries and tools.tries_left != 0:
        attempt += 1
        try:
            report, filmed_in = await play_try(tools, strategy, attempt, report, film=video)
        except ToolCallFailed as exc:
            return outcome(False, attempt, f"error: {exc}", None)
        output_dir = output_dir or filmed_in
        if report.success:
            return outcome(True, attempt, "solved", report.success_step)
        failed.append(report.reason)
    why = f"tries_exhausted: {report.reason}" if report is not None else "tries_exhausted"
    return outcome(False, attempt, why, None)


async def _solve_with_skills(tools: McpTools, benchmark: str, task: str, video: bool, max_tries: int) -> dict[str, Any]:
    try:
        run = await solve_goal(tools, max_tries, film=video)
    except ToolCallFailed as exc:
        return {**_outcome(benchmark, task, False, 0, tools, f"error: {exc}", None, None), "failed_tries": []}
    why = (
        "solved"
        if run.success
        else f"tries_exhausted: {run.failures[-1] if run.failures else 'the goal does not hold'}"
    )
    return {**_outcome(benchmark, task, run.success, run.tries, tools, why, run.success_step, run.output_dir),
            "failed_tries": run.failures, "lessons": [], "skill_calls": run.calls}  # fmt: skip


def _outcome(
    benchmark: str,
    task: str,
    success: bool,
    tries: int,
    tools: McpTools,
    stop_reason: str,
    steps: int | None,
    output_dir: str | None,
) -> dict[str, Any]:
    return {
        "benchmark": benchmark,
        "task": task,
        "success": success,
        "tries": tries,
        "tool_calls": tools.calls,
        "tool_errors": tools.errors,
        "stop_reason": stop_reason,
        "steps": steps,
        "output_dir": output_dir,
    }
