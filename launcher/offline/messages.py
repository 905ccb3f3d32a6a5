"""An offline model for the real Claude Code CLI: a local stand-in for the Anthropic Messages API whose
"model" is a policy, so that faea runs end to end through the real host with no key and no network.

Point the CLI at it (``ANTHROPIC_BASE_URL=http://127.0.0.1:PORT``, `offline_env`) and it calls our MCP
tools for real; the model reads the tool results the CLI sends back and answers with the next tool
call. Two models: `ScriptedModel` plays faea's scripted strategy for a task it is told; `GoalModel`
knows no task, only what the tools return (it plays `reset`'s structured goal). Also a recording
proxy, to prove that nothing tries to leave the machine. All are stdlib HTTP servers on 127.0.0.1.
The tests and the benches (bench/model_tokens.py, bench/skill_tier.py) run the hosts over these.

`ScriptedModel` scenarios: ``solve`` (reset, steps until success, check_success, done),
``bad_step_first`` (the first step has a 2-number target, so a tool error must reach the model),
``wander`` (never stops stepping: for the turn limit), ``slow`` (each reply takes a while: for the
time limit), ``unknown_model`` (every request is refused as the real API refuses a model it does
not have: the host must say so in its own words).
"""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from typing_extensions import Self

from faea.contract import ResetResult
from faea.skills import TryReport, step_arguments, strategy_for
from faea.skills.goals import GoalStrategy
from faea.skills.plan import plan
from faea.skills.world import Observed, World

TOOL_PREFIX = "mcp__sim__"


class ScriptedModel:
    def __init__(self, benchmark: str, task: str, scenario: str = "solve") -> None:
        self.strategy = strategy_for(benchmark, task)
        self.scenario = scenario
        self.requests: list[dict[str, Any]] = []
        self.tool_uses: list[dict[str, Any]] = []
        self.errors_seen: list[str] = []
        self._lock = threading.Lock()

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        """The content blocks and stop reason answering one request."""
        with self._lock:
            self.requests.append(body)
            if self.scenario == "slow":
                time.sleep(1.0)
            tool, result, is_error = self._last_tool_result(body["messages"])
            if is_error:
                self.errors_seen.append(result)
            if tool is None:
                if not any(t["name"].startswith(TOOL_PREFIX) for t in body.get("tools", [])):
                    return [{"type": "text", "text": "I have no simulator tools."}], "end_turn"
                return self._use("reset", {})
            if tool == "check_success" and json.loads(result).get("success"):
                return [{"type": "text", "text": "The task is solved."}], "end_turn"
            if tool in ("reset", "step") and not is_error:
                payload = json.loads(result)
                if tool == "reset":  # as the scripted agent does: the plan reads reset's typed result
                    self.strategy.start(ResetResult.model_validate(payload), 1, None)
                if payload.get("success") and self.scenario != "wander":
                    return self._use("check_success", {})
                self._state = Observed(payload["state"])
            if tool == "reset" and self.scenario == "bad_step_first":
                return self._use("step", {"target": [0.0, 0.6], "gripper": -1})
            if self.scenario == "wander":
                return self._use("step", {"target": self._state["hand_pos"], "gripper": -1, "max_steps": 1})
            move = self.strategy.next_move(self._state)
            return self._use("step", step_arguments(move))

    def _use(self, tool: str, arguments: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        block = {
            "type": "tool_use",
            "id": f"toolu_{len(self.tool_uses):04d}",
            "name": TOOL_PREFIX + tool,
            "input": arguments,
        }
        self.tool_uses.append(block)
        return [block], "tool_use"

    @staticmethod
    def _last_tool_result(messages: list[dict[str, Any]]) -> tuple[str | None, str, bool]:
        names: dict[str, str] = {}
        last: tuple[str | None, str, bool] = (None, "", False)
        for message in messages:
            content = message["content"]
            if isinstance(content, str):
                continue
            for block in content:
                if block.get("type") == "tool_use":
                    names[block["id"]] = block["name"].removeprefix(TOOL_PREFIX)
                elif block.get("type") == "tool_result":
                    parts = block.get("content")
                    text = parts if isinstance(parts, str) else "".join(p.get("text", "") for p in parts or [])
                    last = (names.get(block["tool_use_id"]), text, bool(block.get("is_error")))
        return last


NOT_FOUND = "model: no-such-model is not available to this key"  # what the fake refuses with


def refuse(handler: BaseHTTPRequestHandler, error: dict[str, Any]) -> None:
    """A 404 with the API's own error body."""
    body = json.dumps(error).encode()
    handler.send_response(404)
    handler.send_header("content-type", "application/json")
    handler.send_header("content-length", str(len(body)))
    handler.end_headers()
    handler.wfile.write(body)


def _sse(event: str, data: dict[str, Any]) -> bytes:
    return f"event: {event}\ndata: {json.dumps(data)}\n\n".encode()


class QuietHandler(BaseHTTPRequestHandler):
    """A request handler that writes no access log (the stand-ins record what they are asked instead)."""

    def log_message(self, *args: Any) -> None:
        pass


class LocalServer:
    """A threaded HTTP server on a free 127.0.0.1 port, running while used as a context manager."""

    def _serve(self, handler: type[BaseHTTPRequestHandler]) -> None:
        self._server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}"

    def __enter__(self) -> Self:
        threading.Thread(target=self._server.serve_forever, daemon=True).start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._server.shutdown()
        self._server.server_close()


class FakeMessagesAPI(LocalServer):
    """Serve `model` on 127.0.0.1; use as a context manager."""

    def __init__(self, model: ScriptedModel) -> None:
        self.model = model
        self.paths: list[str] = []
        api = self

        class Handler(QuietHandler):
            def do_HEAD(self) -> None:
                api.paths.append(f"HEAD {self.path}")
                self.send_response(200)
                self.end_headers()

            def do_POST(self) -> None:
                api.paths.append(f"POST {self.path}")
                body = json.loads(self.rfile.read(int(self.headers["content-length"])))
                if getattr(api.model, "scenario", None) == "unknown_model":
                    refuse(self, {"type": "error", "error": {"type": "not_found_error", "message": NOT_FOUND}})
                    return
                blocks, stop_reason = api.model.reply(body)
                self.send_response(200)
                self.send_header("content-type", "text/event-stream")
                self.end_headers()
                self.wfile.write(api._stream(body.get("model", "fake"), blocks, stop_reason))

        self._serve(Handler)

    @staticmethod
    def _stream(model: str, blocks: list[dict[str, Any]], stop_reason: str) -> bytes:
        usage = {"input_tokens": 100, "output_tokens": 20}
        out = _sse(
            "message_start",
            {
                "type": "message_start",
                "message": {
                    "id": f"msg_{time.monotonic_ns()}",
                    "type": "message",
                    "role": "assistant",
                    "model": model,
                    "content": [],
                    "stop_reason": None,
                    "stop_sequence": None,
                    "usage": {**usage, "output_tokens": 1},
                },
            },
        )
        out += _sse("ping", {"type": "ping"})
        for index, block in enumerate(blocks):
            if block["type"] == "text":
                out += _sse(
                    "content_block_start",
                    {"type": "content_block_start", "index": index, "content_block": {"type": "text", "text": ""}},
                )
                delta = {"type": "text_delta", "text": block["text"]}
            else:
                out += _sse(
                    "content_block_start",
                    {
                        "type": "content_block_start",
                        "index": index,
                        "content_block": {"type": "tool_use", "id": block["id"], "name": block["name"], "input": {}},
                    },
                )
                delta = {"type": "input_json_delta", "partial_json": json.dumps(block["input"])}
            out += _sse("content_block_delta", {"type": "content_block_delta", "index": index, "delta": delta})
            out += _sse("content_block_stop", {"type": "content_block_stop", "index": index})
        out += _sse(
            "message_delta",
            {"type": "message_delta", "delta": {"stop_reason": stop_reason, "stop_sequence": None}, "usage": usage},
        )
        return out + _sse("message_stop", {"type": "message_stop"})


class RecordingProxy(LocalServer):
    """An HTTP(S) proxy that forwards nothing and records every attempt to go through it."""

    def __init__(self) -> None:
        self.attempts: list[str] = []
        proxy = self

        class Handler(QuietHandler):
            def _refuse(self) -> None:
                proxy.attempts.append(f"{self.command} {self.path}")
                self.send_response(403)
                self.end_headers()

            do_CONNECT = do_GET = do_POST = do_HEAD = _refuse

        self._serve(Handler)


def offline_env(home: Path, api: FakeMessagesAPI, proxy: RecordingProxy) -> dict[str, str]:
    """Environment for the CLI: our fake API, isolated folders, and a proxy that records escapes."""
    for sub in ("config", "cache", "tmp"):
        (home / sub).mkdir(parents=True, exist_ok=True)
    return {
        "ANTHROPIC_BASE_URL": api.url,
        "ANTHROPIC_API_KEY": "offline-test-key",
        "CLAUDE_CODE_DISABLE_NONESSENTIAL_TRAFFIC": "1",
        "ENABLE_TOOL_SEARCH": "false",
        "CLAUDE_CODE_MAX_RETRIES": "0",
        "CLAUDE_CONFIG_DIR": str(home / "config"),
        "HOME": str(home),
        "XDG_CACHE_HOME": str(home / "cache"),
        "TMPDIR": str(home / "tmp"),
        "CLAUDE_CODE_TMPDIR": str(home / "tmp"),
        "HTTPS_PROXY": proxy.url,
        "HTTP_PROXY": proxy.url,
        "NO_PROXY": "127.0.0.1,localhost",
    }


# --- a generic model: it knows no task, only what the tools return ------------------------------

DONE = [{"type": "text", "text": "The task is solved."}], "end_turn"


class GoalModel(ScriptedModel):
    """Plays `reset`'s structured goal, either over the skill tier (``GoalModel("skills")``: the skill
    calls `faea.skills.plan.plan` derives from the goal, one tool call each) or over the five primitives
    (``GoalModel("primitives")``: the library's goal plan, `GoalStrategy`, as one `step` call per move).
    Then `check_success`; solved: done; not: reset and play again, up to `tries`. It counts the
    characters of every request body (what a model would read: each request resends the conversation)."""

    def __init__(self, tier: str, tries: int = 3) -> None:
        super().__init__("fake", "pick-place")  # the base's strategy is unused: the plan comes from the goal
        self.tier, self.tries = tier, tries
        self.request_chars = 0
        self.largest_result = 0  # the longest tool result it was sent (characters)
        self.resets = 0
        self._pending: list[tuple[str, dict[str, Any]]] = []
        self._plan: GoalStrategy | None = None

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        self.request_chars += len(json.dumps(body))
        self.requests.append(body)
        tool, result, is_error = self._last_tool_result(body["messages"])
        self.largest_result = max(self.largest_result, len(result))
        if tool is None:
            return self._reset()
        payload = json.loads(result) if not is_error else {}
        if tool == "check_success":
            if payload.get("success"):
                return DONE
            return (
                self._reset() if self.resets < self.tries else ([{"type": "text", "text": "Out of tries."}], "end_turn")
            )
        if tool == "reset":
            self._start(payload)
        elif is_error or payload.get("success") or payload.get("outcome") == "failed":
            return self._use("check_success", {})
        return self._next(payload)

    def _reset(self) -> tuple[list[dict[str, Any]], str]:
        self.resets += 1
        return self._use("reset", {})

    def _start(self, payload: dict[str, Any]) -> None:
        opening = ResetResult.model_validate(payload)
        if self.tier == "skills":
            self._pending = [(c.call.tool, dict(c.call.arguments)) for c in plan(World(opening))]
        else:
            previous = None if self._plan is None else TryReport(self.resets - 1, False, 0, {})
            self._plan = self._plan or GoalStrategy("")
            self._plan.start(opening, self.resets, previous)

    def _next(self, payload: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        if self.tier == "skills":
            if not self._pending:
                return self._use("check_success", {})
            tool, arguments = self._pending.pop(0)
            return self._use(tool, arguments)
        assert self._plan is not None
        move = self._plan.next_move(Observed(payload["state"]))
        return self._use("check_success", {}) if move is None else self._use("step", step_arguments(move))
