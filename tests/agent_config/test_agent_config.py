from __future__ import annotations

import json
from pathlib import Path

from faea.agent_config import AgentSettings, allowed_tool_names, mcp_config, sdk_options, serve_args
from faea.server.cli import build_parser

ROOT = Path(__file__).parents[2]


def test_the_example_config_is_a_valid_serve_command():
    server = json.loads((ROOT / "agent_config" / "claude-mcp.example.json").read_text())["mcpServers"]["sim"]
    args = build_parser().parse_args(server["args"])
    assert (args.command, args.benchmark, args.task, args.transport) == ("serve", "metaworld", "pick-place-v3", "stdio")


def test_mcp_config_and_serve_args_agree():
    config = mcp_config("fake", "reach", seed=3, max_tries=5)
    server = config["mcpServers"]["sim"]
    assert [server["command"], *server["args"]] == serve_args("fake", "reach", seed=3, max_tries=5)
    parsed = build_parser().parse_args(server["args"][2:])  # after `python -m faea.server.cli`
    assert (parsed.seed, parsed.max_tries) == (3, 5)


def test_sdk_options_offer_only_the_simulator_by_default(tmp_path: Path):
    options = sdk_options(AgentSettings(), serve_args("fake", "reach"), cwd=tmp_path)
    assert options.allowed_tools == [f"mcp__sim__{t}" for t in ("reset", "get_obs", "step", "check_success", "record")]
    assert options.tools == [] and options.strict_mcp_config and options.setting_sources == []
    assert options.mcp_servers["sim"]["args"][:3] == ["-m", "faea.server.cli", "serve"]
    coding = sdk_options(AgentSettings(coding_tools=True), serve_args("fake", "reach"), cwd=tmp_path)
    assert "Bash" in coding.allowed_tools and "Bash" in coding.tools
    assert allowed_tool_names(True)[:5] == options.allowed_tools
