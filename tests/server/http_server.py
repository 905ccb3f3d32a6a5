"""The HTTP tests' helpers: calls and token sessions on a served `faea serve --transport http`. The
server itself and its clients (`serve_http`, `connect`...) ship in `faea.launcher.offline.served`."""

from __future__ import annotations

import json
from typing import Any

import httpx2
from mcp.client import Client

from faea.launcher.offline.served import Served, bearer, connect, serve_http, view_url

__all__ = [
    "MODERN",
    "Served",
    "bearer",
    "call",
    "connect",
    "new_token_session",
    "ok",
    "serve_http",
    "solve_fake",
    "view_url",
]

MODERN = "2026-07-28"  # the stateless protocol


async def call(client: Client, tool: str, **arguments: Any) -> tuple[bool, str]:
    """(is_error, text) of one tool call."""
    result = await client.call_tool(tool, arguments)
    return bool(result.is_error), result.content[0].text


async def ok(client: Client, tool: str, **arguments: Any) -> dict[str, Any]:
    failed, text = await call(client, tool, **arguments)
    assert not failed, text
    return json.loads(text)


async def new_token_session(base: str, token: str | None = None) -> str:
    """A stateless session token from ``POST /mcp/sessions``."""
    async with httpx2.AsyncClient(headers=bearer(token)) as http:
        response = await http.post(f"{base}/mcp/sessions")
    assert response.status_code == 201, response.text
    return response.json()["session"]


def solve_fake(state: dict[str, Any]) -> list[dict[str, Any]]:
    """The fake pick-and-place as step calls: to the cube, grasp, to the goal."""
    cube, goal = state["cube_pos"], state["goal_pos"]
    return [
        {"target": cube, "gripper": -1, "max_steps": 100, "tolerance": 0.001},
        {"target": cube, "gripper": 1, "max_steps": 2},
        {"target": goal, "gripper": 1, "max_steps": 100, "tolerance": 0.001},
    ]
