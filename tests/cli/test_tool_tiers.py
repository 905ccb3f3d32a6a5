"""--tools from the command line: the skill tier on serve, run, mcp-config, and as a batch grid dimension."""

from __future__ import annotations

import json
from pathlib import Path

from faea.agent_config import SIM_TOOLS, SKILL_TOOLS, AgentSettings, allowed_tool_names, serve_args
from faea.cli.main import build_parser
from tests.cli.test_agent_commands import faea


def test_the_tier_travels_from_the_settings_to_serve_and_the_agents_allowed_tools():
    settings = AgentSettings(tools="skills")
    argv = serve_args("libero", "libero_goal/0", **settings.serve_options())
    assert build_parser().parse_args(argv[3:]).tools == "skills"
    assert "--tools" not in serve_args("fake", "reach", **AgentSettings().serve_options())
    assert allowed_tool_names(tools="skills") == [f"mcp__sim__{t}" for t in (*SIM_TOOLS, *SKILL_TOOLS)]
    assert allowed_tool_names() == [f"mcp__sim__{t}" for t in SIM_TOOLS], "the paper's setting stays the default"


def test_mcp_config_with_the_skill_tier_serves_it(tmp_path: Path):
    done = faea("mcp-config", "--benchmark", "fake", "--task", "reach", "--tools", "skills")
    assert done.returncode == 0, done.stderr
    args = json.loads(done.stdout)["mcpServers"]["sim"]["args"]
    assert args[args.index("--tools") + 1] == "skills"


def test_bad_tiers_are_refused_with_the_valid_ones():
    unknown = faea("serve", "--benchmark", "fake", "--task", "reach", "--tools", "macros")
    assert unknown.returncode == 2 and "unknown tool tier 'macros'; valid: primitives, skills" in unknown.stderr
    grid = faea("run", "--benchmark", "fake", "--task", "reach", "--tools", "primitives/skills")
    assert grid.returncode == 2 and "a grid of tiers ('/' between them) is for faea batch" in grid.stderr
    vision = faea(
        "serve", "--benchmark", "metaworld", "--task", "reach-v3", "--tools", "skills", "--observation", "vision"
    )
    assert vision.returncode == 2 and "the skill tier plans from privileged state" in vision.stderr


def test_a_batch_compares_the_tool_tiers(tmp_path: Path):
    done = faea(
        "batch", "--benchmark", "fake", "--tasks", "pick-place", "--seeds", "0", "--agent", "scripted",
        "--tools", "primitives/skills", "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    for tier in ("primitives", "skills"):
        folder = tmp_path / f"tools-{tier}"
        assert json.loads((folder / "batch.json").read_text())["tools"] == tier
        meta = json.loads((folder / "fake" / "pick-place" / "seed-0" / "meta.json").read_text())
        assert meta["tools"] == tier and meta["success"]
        assert f"- **tools**: {tier}" in (folder / "report" / "report.md").read_text()
    comparison = (tmp_path / "comparison.md").read_text()
    (row,) = [line for line in comparison.splitlines() if line.startswith("| tools")]
    assert "primitives" in row and "skills" in row


def test_faea_solve_with_the_skill_tier_plans_over_the_skill_tools(tmp_path: Path):
    done = faea(
        "solve", "--benchmark", "libero", "--task", "libero_goal/7", "--seed", "7", "--tools", "skills",
        "--no-video", "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["success"] and [c["tool"] for c in report["skill_calls"]] == ["turn_on"]
    assert report["tool_calls"] == 3, "reset, turn_on, check_success"
