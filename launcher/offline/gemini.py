"""A local stand-in for the Gemini API (what the Gemini CLI speaks): ``POST /v1beta/models/M:streamGenerateContent?alt=sse``.

As `faea.launcher.offline.responses` does for Codex, it puts an Anthropic-speaking policy behind
the CLI's own wire format: the request's ``functionDeclarations`` (``mcp_sim_<tool>``) become tools
named ``mcp__sim__<tool>``, its ``functionCall`` / ``functionResponse`` parts become tool-use and
tool-result blocks, and the policy's answer goes back as server-sent events, one
``GenerateContentResponse`` per ``data:`` line: a text reply in two pieces (streamed), a tool call
as a ``functionCall`` part, the last chunk with ``finishReason`` and ``usageMetadata``. The CLI wraps
a tool's text in ``<untrusted_context>``; a failed call comes back as ``{"error": ...}``.
"""

from __future__ import annotations

import json
import re
from typing import Any

from faea.launcher.offline.api import FakeModelAPI
from faea.launcher.offline.messages import NOT_FOUND

USAGE = {"promptTokenCount": 100, "candidatesTokenCount": 20, "totalTokenCount": 120}
_UNTRUSTED = re.compile(r"^<untrusted_context>\n?(.*?)\n?</untrusted_context>$", re.S)


def claude_name(name: str) -> str:
    return "mcp__sim__" + name.removeprefix("mcp_sim_") if name.startswith("mcp_sim_") else name


def gemini_name(name: str) -> str:
    return "mcp_sim_" + name.removeprefix("mcp__sim__") if name.startswith("mcp__sim__") else name


def offered_tools(body: dict[str, Any]) -> list[dict[str, Any]]:
    return [
        {**f, "name": claude_name(f["name"])}
        for tool in body.get("tools", [])
        for f in tool.get("functionDeclarations", [])
    ]


def response_text(response: dict[str, Any]) -> tuple[str, bool]:
    """A functionResponse's text (the CLI's wrapper removed) and whether it is an error."""
    if "error" in response:
        return str(response["error"]), True
    output = response.get("output", response.get("content", ""))
    text = output if isinstance(output, str) else json.dumps(output)
    found = _UNTRUSTED.match(text.strip())
    return (found.group(1) if found else text), False


def as_messages(body: dict[str, Any]) -> list[dict[str, Any]]:
    messages = []
    for content in body.get("contents", []):
        blocks = []
        for part in content.get("parts", []):
            if "functionCall" in part:
                call = part["functionCall"]
                blocks.append(
                    {
                        "type": "tool_use",
                        "id": call["id"],
                        "name": claude_name(call["name"]),
                        "input": call.get("args", {}),
                    }
                )
            elif "functionResponse" in part:
                reply = part["functionResponse"]
                text, failed = response_text(reply.get("response") or {})
                blocks.append({"type": "tool_result", "tool_use_id": reply["id"], "content": text, "is_error": failed})
            elif "text" in part:
                blocks.append({"type": "text", "text": part["text"]})
        messages.append({"role": "assistant" if content.get("role") == "model" else "user", "content": blocks})
    return messages


def chunks(blocks: list[dict[str, Any]], model: str) -> list[dict[str, Any]]:
    parts: list[dict[str, Any]] = []
    out = []
    for block in blocks:
        if block["type"] == "text":
            half = len(block["text"]) // 2
            out.append({"role": "model", "parts": [{"text": block["text"][:half]}]})
            parts = [{"text": block["text"][half:]}]
        else:
            parts.append({"functionCall": {"name": gemini_name(block["name"]), "args": block["input"]}})
    out.append({"role": "model", "parts": parts})
    candidates = [{"candidates": [{"content": c, "index": 0}], "modelVersion": model} for c in out]
    candidates[-1]["candidates"][0]["finishReason"] = "STOP"
    candidates[-1]["usageMetadata"] = USAGE
    return candidates


class FakeGeminiAPI(FakeModelAPI):
    """Serve `model` on 127.0.0.1 (``GOOGLE_GEMINI_BASE_URL=<url>``)."""

    def serves(self, path: str) -> bool:
        return path.endswith(":streamGenerateContent")

    def not_found(self) -> dict[str, Any]:
        return {"error": {"code": 404, "message": NOT_FOUND, "status": "NOT_FOUND"}}

    def answer(self, path: str, body: dict[str, Any]) -> list[bytes]:
        name = path.rsplit("/", 1)[-1].split(":")[0]
        blocks, _ = self.model.reply({"model": name, "messages": as_messages(body), "tools": offered_tools(body)})
        return [f"data: {json.dumps(chunk)}\r\n\r\n".encode() for chunk in chunks(blocks, name)]
