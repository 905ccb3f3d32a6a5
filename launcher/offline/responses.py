"""A local stand-in for OpenAI's Responses API (what the Codex CLI speaks), streamed as SSE.

The "model" is one of the Anthropic-speaking policies of `faea.launcher.offline.messages` (a scripted
strategy, or `GoalModel`): each request is translated into the Messages API's shape (tools named
``mcp__sim__<tool>``, tool calls and results as content blocks), the policy answers in content blocks,
and those go back as Responses API output items: ``response.created``, then per item
``response.output_item.added`` / deltas / ``response.output_item.done``, then ``response.completed``
with the usage. Codex offers an MCP server's tools as a ``namespace`` tool (``mcp__sim``) and calls
them with ``namespace`` + ``name``; it returns a tool's text as ``function_call_output`` (prefixed
with "Wall time: ... Output:") or, with an image, as a list of input items.
"""

from __future__ import annotations

import json
import re
import time
from typing import Any

from faea.launcher.offline.api import FakeModelAPI
from faea.launcher.offline.messages import NOT_FOUND

USAGE = {"input_tokens": 100, "output_tokens": 20}
_WALL_TIME = re.compile(r"^Wall time: [0-9.]+ seconds\nOutput:\n", re.S)


def claude_name(namespace: str | None, name: str) -> str:
    """``mcp__sim`` (or ``mcp__sim__``, as Codex names it in some configurations) + ``reset``: ``mcp__sim__reset``."""
    return f"{namespace.rstrip('_')}__{name}" if namespace else name


def offered_tools(body: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, tuple[str | None, str]]]:
    """The request's tools with Claude-style names, and each such name's (namespace, name) as offered."""
    tools, names = [], {}
    for tool in body.get("tools", []):
        inner = tool.get("tools", []) if tool.get("type") == "namespace" else [tool] if tool.get("name") else []
        namespace = tool["name"] if tool.get("type") == "namespace" else None
        for t in inner:
            full = claude_name(namespace, t["name"])
            tools.append({**t, "name": full})
            names[full] = (namespace, t["name"])
    return tools, names


def output_text(output: Any) -> tuple[str, list[dict[str, Any]]]:
    """A function_call_output's text (Codex's wall-time preamble removed) and its other items (images)."""
    if isinstance(output, str):
        return _WALL_TIME.sub("", output), []
    items = output if isinstance(output, list) else []
    text = "".join(i.get("text", "") for i in items if i.get("type") == "input_text")
    return _WALL_TIME.sub("", text), [i for i in items if i.get("type") != "input_text"]


def as_messages(body: dict[str, Any]) -> list[dict[str, Any]]:
    """The Responses API input as Messages API messages (only what the policies read)."""
    messages: list[dict[str, Any]] = []
    for item in body.get("input", []):
        kind = item.get("type")
        if kind == "message" and item.get("role") in ("user", "developer"):
            texts = [c["text"] for c in item.get("content", []) if c.get("type") == "input_text"]
            messages.append({"role": "user", "content": [{"type": "text", "text": t} for t in texts]})
        elif kind == "function_call":
            name = claude_name(item.get("namespace"), item["name"])
            block = {"type": "tool_use", "id": item["call_id"], "name": name, "input": json.loads(item["arguments"])}
            messages.append({"role": "assistant", "content": [block]})
        elif kind == "function_call_output":
            text, _ = output_text(item.get("output"))
            failed = not text.lstrip().startswith(("{", "["))  # Codex gives an MCP tool error as its bare message
            block = {"type": "tool_result", "tool_use_id": item["call_id"], "content": text, "is_error": failed}
            messages.append({"role": "user", "content": [block]})
    return messages


def _sse(event: str, data: dict[str, Any]) -> bytes:
    return f"event: {event}\ndata: {json.dumps({'type': event, **data})}\n\n".encode()


def stream(blocks: list[dict[str, Any]], response_id: str, names: dict[str, tuple[str | None, str]]) -> bytes:
    out = _sse("response.created", {"response": {"id": response_id, "status": "in_progress", "output": []}})
    for index, block in enumerate(blocks):
        if block["type"] == "text":
            item = {"type": "message", "id": f"msg_{response_id}_{index}", "role": "assistant", "status": "completed"}
            done = {**item, "content": [{"type": "output_text", "text": block["text"], "annotations": []}]}
            out += _sse("response.output_item.added", {"output_index": index, "item": {**item, "content": []}})
            out += _sse(
                "response.output_text.delta",
                {"item_id": item["id"], "output_index": index, "content_index": 0, "delta": block["text"]},
            )
        else:
            namespace, name = names.get(block["name"], (None, block["name"]))
            item = {"type": "function_call", "id": f"fc_{block['id']}", "call_id": block["id"], "name": name}
            item |= {"namespace": namespace} if namespace else {}
            done = {**item, "arguments": json.dumps(block["input"]), "status": "completed"}
            out += _sse("response.output_item.added", {"output_index": index, "item": {**item, "arguments": ""}})
            out += _sse(
                "response.function_call_arguments.delta",
                {"item_id": item["id"], "output_index": index, "delta": done["arguments"]},
            )
        out += _sse("response.output_item.done", {"output_index": index, "item": done})
    usage = {
        **USAGE,
        "input_tokens_details": {"cached_tokens": 0},
        "output_tokens_details": {"reasoning_tokens": 0},
        "total_tokens": sum(USAGE.values()),
    }
    return out + _sse("response.completed", {"response": {"id": response_id, "status": "completed", "usage": usage}})


class FakeResponsesAPI(FakeModelAPI):
    """Serve `model` as ``POST /v1/responses`` on 127.0.0.1 (``OPENAI_BASE_URL=<url>/v1``)."""

    def serves(self, path: str) -> bool:
        return path == "/v1/responses"

    def not_found(self) -> dict[str, Any]:
        return {"error": {"message": NOT_FOUND, "type": "invalid_request_error", "code": "model_not_found"}}

    def answer(self, path: str, body: dict[str, Any]) -> list[bytes]:
        tools, names = offered_tools(body)
        blocks, _ = self.model.reply({"model": body.get("model"), "messages": as_messages(body), "tools": tools})
        return [stream(blocks, f"resp_{time.monotonic_ns()}", names)]
