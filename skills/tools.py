"""The seam between the skill library and a simulator session: the tools of the FAEA loop.

Skills and the scripted agent drive a session only through `Tools`: over MCP for the scripted agent
(`faea.skills.mcp_tools`, read from each result's structured content), in-process for the server's
skill tier (`faea.server.mcp.skill_tools`). Each method returns the tool's result as the contract's model
(`faea.contract`); a step takes the contract's segments.
"""

from __future__ import annotations

from typing import Any, Protocol

from faea.contract import Observation, ResetResult, StepResult, SuccessResult
from faea.contract.segment import Segment


class ToolCallFailed(RuntimeError):
    """A tool call the server refused or failed; the message is the server's."""


class Tools(Protocol):
    async def reset(self, seed: int | None = None) -> ResetResult:
        """A new try: the opening."""

    async def get_obs(self) -> Observation:
        """The state of the current try."""

    async def step(self, segments: list[Segment]) -> StepResult:
        """Run one `step` call: the first segment, the rest as its waypoints."""

    async def check_success(self) -> SuccessResult:
        """The benchmark's own verdict."""


def state_of(observation: Observation) -> dict[str, Any]:
    """The state fields of an observation (what it holds beside `t` and its camera's)."""
    return dict(observation.model_extra or {})
