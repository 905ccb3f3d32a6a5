"""`Tools` over an MCP client: what the scripted agent calls, counted as a model's calls would be."""

from __future__ import annotations

import json
from typing import Any

from mcp.client import Client

from faea.skills.tools import ToolCallFailed


class McpTools:
    """The tool calls of one scripted run over `client`, counted (calls and errors)."""

    def __init__(self, client: Client) -> None:
        self.client = client
        self.calls = 0
        self.errors = 0
        self.tries_left: int | None = None  # what the latest reset said (None: the server sets no limit)

    async def call(self, tool: str, arguments: dict[str, Any]) -> dict[str, Any]:
        """Any tool by name (the five primitives, or the skill tier's); its JSON result."""
        self.calls += 1
        result = await self.client.call_tool(tool, arguments)
        text = result.content[0].text if result.content else ""
        if result.is_error:
            self.errors += 1
            raise ToolCallFailed(f"{tool} failed: {text}")
        return json.loads(text)

    async def reset(self, seed: int | None = None) -> dict[str, Any]:
        opening = await self.call("reset", {} if seed is None else {"seed": seed})
        self.tries_left = opening.get("tries_left")
        return opening

    async def get_obs(self) -> dict[str, Any]:
        return await self.call("get_obs", {})

    async def step(self, arguments: dict[str, Any]) -> dict[str, Any]:
        return await self.call("step", arguments)

    async def check_success(self) -> dict[str, Any]:
        return await self.call("check_success", {})

    async def record(self, action: str) -> dict[str, Any]:
        return await self.call("record", {"action": action})
