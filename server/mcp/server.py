"""The MCP server of one task: the primitive tools (`faea.server.mcp.tools`), the skill tier's where
asked (`faea.server.mcp.skill_tools`), the prompts and resources, and the lifespan that holds the
sessions (`faea.server.mcp.lifespan`)."""

from __future__ import annotations

import inspect
from collections.abc import Iterable
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from mcp_types import ToolAnnotations

from faea.server.mcp.arguments import StrictServer
from faea.server.mcp.host_features import add_prompts, add_resources
from faea.server.mcp.lifespan import Lifespan
from faea.server.mcp.tool_calls import LateCancels, refused_call
from faea.server.mcp.tools import PRIMITIVES, Registered
from faea.server.session.registry import COLD, SessionRegistry, WorkerSource
from faea.server.session.session import ServerConfig

INSTRUCTIONS = """\
Robot manipulation simulator. Solve the task by trial and error on {source}:
reset → get_obs → step (absolute end-effector targets + gripper, optionally an orientation and
waypoints) → check_success; reflect and reset for another try. Every try starts from the same
initial state unless you pass a new seed.
"""
SKILLS_NOTE = """\
Skill tools (pick, place, push, insert, upright, reach, wipe, open, close, turn_on, turn_off, press) run
whole motions as step calls in the same try: name objects, regions and fixtures as reset's geometry and
goal name them; each returns outcome done, or failed with reason, detail and next. Resource
faea://skills/table says which calls bring each goal predicate about.
"""
# Appended to the descriptions of the tools that return a state, when the server perturbs them.
NOISY_NOTE = (
    "Object poses in the state come from a simulated perception stack: they may be noisy, biased, a few "
    "control steps old, or missing from a state. The hand and gripper readings are exact."
)
VISION_NOTE = (
    "Vision-only: the state holds the hand, the gripper and the task's goal, not the objects; find them in "
    "camera images (get_obs with camera returns RGB, depth and the camera's intrinsics and extrinsics)."
)


def _server_version() -> str:
    try:
        return version("faea")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "0+unknown"


def build_server(
    config: ServerConfig,
    *,
    max_sessions: int = 1,
    idle_timeout: float | None = None,
    prewarm: bool = False,
    exit_on_signal: bool = False,
    registry: SessionRegistry | None = None,
    workers: WorkerSource = COLD,
    live: Any = None,
) -> StrictServer:
    """An MCP server for one benchmark task (see `Lifespan` for `prewarm`, `exit_on_signal`, `registry`,
    `workers`, `live`)."""
    lifespan = Lifespan(config, max_sessions, idle_timeout, prewarm, exit_on_signal, registry, workers, live)
    vision = config.observation == "vision"
    source = "camera images and the robot's own sensing" if vision else "privileged state"
    instructions = INSTRUCTIONS.format(source=source) + (SKILLS_NOTE if config.tools == "skills" else "")
    notes = [VISION_NOTE] if vision else []
    if config.perturbation is not None and config.perturbation.active:
        notes.append(NOISY_NOTE)
    app = StrictServer(
        "faea", version=_server_version(), instructions=instructions, lifespan=lifespan, log_level="WARNING"
    )
    register(app, PRIMITIVES, notes)
    if config.tools == "skills":
        from faea.server.mcp.skill_tools import SKILLS, add_skill_table

        register(app, SKILLS, notes)
        add_skill_table(app)
    app.on_refusal = refused_call
    app._lowlevel_server.middleware.append(LateCancels())  # what a late-cancelled result carried goes out again
    app.seal_schemas()
    add_prompts(app, config)
    add_resources(app, config)
    return app


def register(app: StrictServer, tools: Iterable[Registered], notes: list[str]) -> None:
    """Register `tools`: each one's docstring, dedented, is what the model reads, and its return annotation
    (``Annotated[CallToolResult, <a faea.contract model>]``) its output schema; a tool that returns a
    state also says how it is observed (`notes`), when that is not exactly."""
    for tool in tools:
        annotations = ToolAnnotations(read_only_hint=tool.read_only, destructive_hint=False, open_world_hint=False)
        description = inspect.cleandoc(tool.fn.__doc__ or "")
        if tool.states and notes:
            description += "\n\n" + " ".join(notes)
        app.tool(description=description, annotations=annotations)(tool.fn)
