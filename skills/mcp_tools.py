"""`Tools` over an MCP client: what the scripted agent calls, counted as a model's calls would be.

Each result is read from the call's structured content (the tool's output schema is the contract's
model) and returned as that model.
"""

from __future__ import annotations

import json
from typing import Any, TypeVar

from mcp.client import Client
from pydantic import BaseModel

from faea.contract import Observation, RecordResult, ResetResult, StepResult, SuccessResult
from faea.contract.segment import Segment
from faea.contract.skills import SkillResult
from faea.skills import step_arguments
from faea.skills.tools import ToolCallFailed

M = TypeVar("M", bound=BaseModel)


class McpTools:
    """The tool calls of one scripted run over `client`, counted (calls and errors)."""

    def __init__(self, client: Client) -> None:
        self.client = client
        self.calls = 0
        self.errors = 0
        self.tries_left: int | None = None  # what the latest reset said (None: the server sets no limit)

    async def call(self, tool: str, arguments: dict[str, Any], model: type[M]) -> M:
        """Any tool by name (the five primitives, or the skill tier's), its result as `model`."""
        self.calls += 1
        result = await self.client.call_tool(tool, arguments)
        if result.is_error:
            self.errors += 1
            text = result.content[0].text if result.content else ""
            raise ToolCallFailed(f"{tool} failed: {text}")
        data = result.structured_content
        if data is None:  # a host that strips structured content still has the same JSON as text
            data = json.loads(result.content[0].text if result.content else "{}")
        return model.model_validate(data)

    async def reset(self, seed: int | None = None) -> ResetResult:
        opening = await self.call("reset", {} if seed is None else {"seed": seed}, ResetResult)
        self.tries_left = opening.tries_left
        return opening

    async def get_obs(self) -> Observation:
        return await self.call("get_obs", {}, Observation)

    async def step(self, segments: list[Segment]) -> StepResult:
        return await self.call("step", step_arguments(segments), StepResult)

    async def check_success(self) -> SuccessResult:
        return await self.call("check_success", {}, SuccessResult)

    async def record(self, action: str) -> RecordResult:
        return await self.call("record", {"action": action}, RecordResult)

    async def skill(self, tool: str, arguments: dict[str, Any]) -> SkillResult:
        """One skill tool call (`faea serve --tools skills`)."""
        return await self.call(tool, arguments, SkillResult)
