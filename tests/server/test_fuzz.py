"""A bounded property-based fuzz of every tool's arguments, over stdio and over HTTP (both protocols).

Hypothesis draws sequences of tool calls whose arguments mix valid values, values just outside the
schema's limits, wrong types, unknown names and long strings. Every call must come back as a tool
result (an error is fine): no protocol error, no internal error, no simulator crash, and the same
session still solves the fake pick-and-place afterwards.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from collections.abc import Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path
from typing import Any

import pytest
from anyio.from_thread import start_blocking_portal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

from tests.server.http_server import MODERN, connect, new_token_session, serve_http, solve_fake

EXAMPLES = 60  # per transport; with up to 6 calls each, a few hundred calls

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=40),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
long_text = st.integers(200, 20_000).map(lambda n: "ç" * n)
numbers = st.floats(-2.0, 2.0) | st.sampled_from([0, -1, 1, 1e300, -1e300, 2**63, 0.5])
vectors = st.lists(st.floats(-1.0, 1.0), min_size=0, max_size=5) | st.lists(numbers, min_size=3, max_size=3)
sizes = st.sampled_from([16, 17, 32, 64, 224, 15, 1025, 0, -4])
cameras = st.sampled_from(["top", "nope", "", "--help"]) | st.text(max_size=20) | long_text


def _segment() -> dict[str, st.SearchStrategy[Any]]:
    return {
        "target": st.lists(st.floats(-0.4, 0.5), min_size=3, max_size=3) | vectors,
        "gripper": st.floats(-1.0, 1.0) | numbers,
        "max_steps": st.integers(1, 40) | st.integers(-3, 600),
        "tolerance": st.none() | st.floats(-0.1, 0.6),
        "orientation": st.none() | st.lists(st.floats(-400, 400), min_size=0, max_size=4),
        "angle_tolerance": st.none() | st.floats(-5, 120),
    }


# Values near or past the schema's limits (junk of any type is mixed in by `_call`).
ARGUMENTS: dict[str, dict[str, st.SearchStrategy[Any]]] = {
    "reset": {
        "seed": st.integers(0, 2**31 - 1) | st.sampled_from([-1, 2**31, 2**70]),
        "task": st.sampled_from(["pick-place", "reach", "--help", "fail-start"]) | long_text,
    },
    "get_obs": {"camera": cameras, "width": sizes, "height": sizes},
    "step": {
        **_segment(),
        "waypoints": st.none()
        | st.lists(
            st.fixed_dictionaries(
                {k: v for k, v in _segment().items() if k in ("target", "gripper")},
                optional={k: v for k, v in _segment().items() if k not in ("target", "gripper")},
            ),
            max_size=22,
        ),
    },
    "check_success": {},
    "record": {
        "action": st.sampled_from(["start", "start", "stop", "pause", ""]),
        "camera": cameras,
        "width": st.sampled_from([16, 32, 64, 17, 2000]),
        "height": st.sampled_from([16, 32, 64, 17, 2000]),
    },
}
REQUIRED = {"step": {"target", "gripper"}, "record": {"action"}}


def _call(name: str) -> st.SearchStrategy[tuple[str, dict[str, Any]]]:
    """Arguments for `name`: near-valid ones, ones with junk of any type in any field, unknown names."""

    def arguments(junk: bool) -> st.SearchStrategy[dict[str, Any]]:
        fields = {k: st.one_of(v, json_values) if junk else v for k, v in ARGUMENTS[name].items()}
        required = {k: v for k, v in fields.items() if k in REQUIRED.get(name, set())}
        return st.fixed_dictionaries(required, optional={k: v for k, v in fields.items() if k not in required})

    unknown = st.dictionaries(st.sampled_from(["speed", "Target", "", "x" * 300]), json_values, min_size=1, max_size=2)
    with_unknown = st.tuples(arguments(False), unknown).map(lambda pair: {**pair[0], **pair[1]})
    return st.tuples(st.just(name), st.one_of(arguments(False), arguments(False), arguments(True), with_unknown))


calls = st.lists(st.sampled_from(sorted(ARGUMENTS)).flatmap(_call), min_size=1, max_size=6)
openings = st.sampled_from([[("reset", {})], []])  # most sequences run against a live try


def _fuzz_then_solve(open_client: Callable[[], AbstractAsyncContextManager[Client]]) -> Counter[str]:
    """Fuzz one session through `open_client`, then solve the task in it; counts of outcomes."""
    outcomes: Counter[str] = Counter()
    with start_blocking_portal() as portal, portal.wrap_async_context_manager(open_client()) as client:

        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        )
        @given(opening=openings, sequence=calls)
        def fuzz(opening: list[tuple[str, dict[str, Any]]], sequence: list[tuple[str, dict[str, Any]]]) -> None:
            for name, arguments in opening + sequence:
                result = portal.call(client.call_tool, name, arguments)  # a protocol error raises here
                assert result.content, f"{name}({arguments}) returned no content"
                outcomes["error" if result.is_error else "ok"] += 1

        fuzz()
        opening = json.loads(portal.call(client.call_tool, "reset", {"seed": 3}).content[0].text)
        for move in solve_fake(opening["state"]):
            portal.call(client.call_tool, "step", move)
        verdict = portal.call(client.call_tool, "check_success", {})
    outcomes["solved"] = int(json.loads(verdict.content[0].text)["success"])
    return outcomes


def _no_crashes(out: Path) -> None:
    logs = [json.loads(line) for p in out.rglob("tool_calls.jsonl") for line in p.read_text().splitlines()]
    internal = [line for line in logs if (line["error"] or "").startswith("internal")]
    assert logs and not internal, internal[:3]
    metas = [json.loads(p.read_text()) for p in out.rglob("meta.json")]
    assert metas and all(m["simulator_crashes"] == 0 for m in metas)


def test_fuzz_every_tool_over_stdio(tmp_path: Path):
    command = ["-m", "faea.cli", "serve", "--benchmark", "fake", "--task", "pick-place", "--out", str(tmp_path)]
    outcomes = _fuzz_then_solve(lambda: Client(StdioServerParameters(command=sys.executable, args=command)))
    assert outcomes["solved"] == 1 and outcomes["ok"] and outcomes["error"], outcomes
    _no_crashes(tmp_path)


@pytest.mark.parametrize("protocol", ["handshake", "stateless"])
def test_fuzz_every_tool_over_http(tmp_path: Path, protocol: str):
    out = tmp_path / "out"
    with serve_http(out) as served:
        if protocol == "handshake":
            outcomes = _fuzz_then_solve(lambda: connect(served.url))
        else:
            with start_blocking_portal() as portal:
                token = portal.call(new_token_session, served.base)
            headers = {"x-faea-session": token}
            outcomes = _fuzz_then_solve(lambda: connect(served.url, mode=MODERN, headers=headers))
        assert served.process.poll() is None, "the server is still running"
    assert outcomes["solved"] == 1 and outcomes["ok"] and outcomes["error"], outcomes
    _no_crashes(out)
