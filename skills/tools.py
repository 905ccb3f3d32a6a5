"""The seam between the skill library and a simulator session: the tools of the FAEA loop.

Skills and the scripted agent drive a session only through `Tools`: over MCP for the scripted agent
(`faea.skills.mcp_tools`), in-process for the server's skill tier (`faea.server.mcp.skill_tools`). Each
method returns the tool's result as the contract gives it (`faea.contract`), as a dict.
"""

from __future__ import annotations

from typing import Any, Protocol


class ToolCallFailed(RuntimeError):
    """A tool call the server refused or failed; the message is the server's."""


class Tools(Protocol):
    async def reset(self, seed: int | None = None) -> dict[str, Any]:
        """A new try: the opening (`ResetResult`)."""

    async def get_obs(self) -> dict[str, Any]:
        """The state of the current try (`Observation`)."""

    async def step(self, arguments: dict[str, Any]) -> dict[str, Any]:
        """Run one `step` call with these arguments (target, gripper, max_steps, ..., waypoints): `StepResult`."""

    async def check_success(self) -> dict[str, Any]:
        """The benchmark's own verdict (`SuccessResult`)."""
