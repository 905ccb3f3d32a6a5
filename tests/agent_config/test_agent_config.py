from __future__ import annotations

import json
from pathlib import Path

import pytest

from faea.agent_config import SIM_TOOLS, AgentSettings, allowed_tool_names, mcp_config, sdk_options, serve_args
from faea.cli.main import build_parser

ROOT = Path(__file__).parents[2]


def test_the_example_config_is_a_valid_serve_command():
    server = json.loads((ROOT / "agent_config" / "claude-mcp.example.json").read_text())["mcpServers"]["sim"]
    args = build_parser().parse_args(server["args"])
    assert (args.command, args.benchmark, args.task, args.transport) == ("serve", "metaworld", "pick-place-v3", "stdio")


def test_mcp_config_and_serve_args_agree(tmp_path: Path):
    options = {"seed": 3, "max_tries": 5, "out": tmp_path, "max_episode_steps": 900, "allow_task_switch": True}
    config = mcp_config("fake", "reach", step_timeout=30.0, **options)
    server = config["mcpServers"]["sim"]
    assert [server["command"], *server["args"]] == serve_args("fake", "reach", step_timeout=30.0, **options)
    parsed = build_parser().parse_args(server["args"][2:])  # after `python -m faea.cli`
    assert (parsed.seed, parsed.max_tries, parsed.out, parsed.max_episode_steps) == (3, 5, str(tmp_path), 900)
    assert parsed.allow_task_switch and parsed.step_timeout == 30.0


@pytest.mark.anyio
async def test_the_allowed_tools_are_the_tools_the_server_registers(tmp_path: Path):
    from mcp.client import Client

    from faea.server.mcp.server import build_server
    from faea.server.session.session import ServerConfig

    async with Client(build_server(ServerConfig("fake", "reach", out_root=tmp_path))) as client:
        registered = {tool.name for tool in (await client.list_tools()).tools}
    assert set(SIM_TOOLS) == registered
    assert allowed_tool_names() == [f"mcp__sim__{name}" for name in SIM_TOOLS]


def test_sdk_options_offer_only_the_simulator_by_default(tmp_path: Path):
    options = sdk_options(AgentSettings(), serve_args("fake", "reach"), cwd=tmp_path)
    assert options.allowed_tools == allowed_tool_names()
    assert options.tools == [] and options.strict_mcp_config and options.setting_sources == []
    assert options.mcp_servers["sim"]["args"][:3] == ["-m", "faea.cli", "serve"]
    coding = sdk_options(AgentSettings(coding_tools=True), serve_args("fake", "reach"), cwd=tmp_path)
    assert {"Bash", "Read"} <= set(coding.allowed_tools) and "Bash" in coding.tools
    assert coding.allowed_tools[: len(SIM_TOOLS)] == options.allowed_tools
