"""What a host does with the MCP features of our server, measured: each host's real CLI, attached as a
user attaches it (`faea mcp-config --host H`), runs one scripted session against its fake model API
while `mcp_recorder` taps the stdio connection.

`ProbeModel` plays reset, get_obs with a camera, a step longer than the host's tool timeout (the
``slow`` fake task: 20 ms a control step), a resource read where the host offers a tool for one, then
stops. `measure` reads the tap's log and the model's requests back into one row of docs/hosts.md's table.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from faea.launcher.offline.messages import ScriptedModel
from tests.launcher.hosts.mcp_recorder import MARK

RECORDER = Path(__file__).with_name("mcp_recorder.py")
PNG_BASE64 = "iVBORw0KGgo"  # the PNG signature, base64-encoded: image bytes the model was sent
LONG_STEP = {  # 1000 control steps: 20 s at 20 ms a step, past every host's tool timeout below
    "target": [0.25, 0.25, 0.35],
    "gripper": -1,
    "max_steps": 500,
    "waypoints": [{"target": [-0.25, -0.25, 0.05], "gripper": -1, "max_steps": 500}],
}
EPISODE_STEPS = "1200"  # the server's limit of control steps a try, so that the long step fits
# Past this a host cancels a tool call. Gemini's timeout covers every request, the server's start too.
TOOL_TIMEOUT_S = {"claude": 4, "codex": 4, "gemini": 10}
READERS = {"ReadMcpResourceTool": {"server": "sim"}, "read_mcp_resource": {"server": "sim"}}  # host tool -> its args
PLAN = [("reset", {}), ("get_obs", {"camera": "top"}), ("step", LONG_STEP)]


class ProbeModel(ScriptedModel):
    def __init__(self) -> None:
        super().__init__("fake", "slow")
        self.results: list[tuple[str | None, str, bool]] = []

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        self.requests.append(body)
        done = sum(
            1
            for m in body["messages"]
            if isinstance(m["content"], list)
            for b in m["content"]
            if b.get("type") == "tool_result"
        )
        if done:
            self.results.append(self._last_tool_result(body["messages"]))
        if done < len(PLAN):
            tool, arguments = PLAN[done]
            return self._use(tool, arguments)
        offered = {t["name"] for t in body.get("tools", [])}
        reader = next((name for name in READERS if name in offered), None)
        if done == len(PLAN) and reader is not None:
            block = {"type": "tool_use", "id": f"toolu_read{done}", "name": reader}
            block["input"] = {**READERS[reader], "uri": "faea://tasks"}
            self.tool_uses.append(block)
            return [block], "tool_use"
        return [{"type": "text", "text": "Probe done."}], "end_turn"


def tapped(server_argv: list[str], log: Path, python: str) -> list[str]:
    """`server_argv` run behind the tap."""
    return [python, str(RECORDER), str(log), "--", *server_argv]


def _messages(log: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in log.read_text().splitlines()]


def measure(log: Path, model: ProbeModel, raw_requests: list[Any]) -> dict[str, str]:
    """One row of docs/hosts.md's table, from the tap's log and what the model was sent."""
    records = _messages(log)
    sent = [r["message"] for r in records if r["from"] == "client" and r["message"]]
    methods = {m.get("method") for m in sent}
    step = next(m for m in sent if m.get("method") == "tools/call" and m["params"]["name"] == "step")
    cancelled = [m for m in sent if m.get("method") == "notifications/cancelled"]
    after_obs = json.dumps(raw_requests[2])  # the request that follows get_obs's result
    reset_text = model.results[0][1]
    structured = "text" if MARK.strip() in reset_text else "structured" if reset_text.lstrip().startswith("{") else "?"
    read = any(m.get("method") == "resources/read" for m in sent)
    listed = "resources/list" in methods
    offered, declared = [], set()
    for m in sent:  # initialize (a session), or server/discover's metadata (2026-07-28, stateless)
        params = m.get("params") or {}
        meta = params.get("_meta") or {}
        if m.get("method") == "initialize":
            offered.append(params["protocolVersion"])
            declared |= set(params.get("capabilities", {}))
        elif m.get("method") == "server/discover":
            offered.append(meta["io.modelcontextprotocol/protocolVersion"])
            declared |= set(meta.get("io.modelcontextprotocol/clientCapabilities", {}))
    return {
        "newest protocol offered": max(offered),
        "client capabilities": ", ".join(sorted(declared - {"experimental"})) or "none",
        "images in tool results": "yes" if PNG_BASE64 in after_obs else "no",
        "structured content": f"the model reads the {structured} content",
        "prompts": "listed" if "prompts/list" in methods else "not listed",
        "resources": ("listed" if listed else "not listed") + (", read by the model" if read else ""),
        "progress": "asks (progress token)" if "progressToken" in step["params"].get("_meta", {}) else "no",
        "cancellation": "cancels at its tool timeout"
        if any(c["params"].get("requestId") == step.get("id") for c in cancelled)
        else "no",
    }
