"""The Codex and Gemini attach configs: each host's own format, merged into a file without touching the rest."""

from __future__ import annotations

import json

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: pytest brings tomli
    import tomli as tomllib

from faea.agent_config import serve_args
from faea.agent_config.host_configs import codex_config, merge_codex_config, merge_gemini_settings, toml_value

ARGV = serve_args("metaworld", "pick-place-v3", agent="codex", python='/opt/py "3"/bin/python')


def test_the_codex_table_is_toml_that_starts_the_server_and_requires_it():
    table = tomllib.loads(codex_config(ARGV))["mcp_servers"]["sim"]
    assert [table["command"], *table["args"]] == ARGV
    assert table["required"] is True and table["startup_timeout_sec"] >= 60 and table["tool_timeout_sec"] >= 600
    assert tomllib.loads("x = " + toml_value({"a b": [1, 2.5, "é\n"], "ok": False}))["x"] == {
        "a b": [1, 2.5, "é\n"],
        "ok": False,
    }


def test_merging_into_a_codex_config_replaces_only_our_table():
    existing = (
        'model = "gpt-x"\n\n[mcp_servers.other]\ncommand = "other"\n\n'
        '[mcp_servers.sim]\ncommand = "old"\n\n[mcp_servers.sim.env]\nA = "1"\n\n[profiles.fast]\nmodel = "y"\n'
    )
    merged = tomllib.loads(merge_codex_config(existing, ARGV))
    assert merged["model"] == "gpt-x" and merged["mcp_servers"]["other"] == {"command": "other"}
    assert merged["profiles"] == {"fast": {"model": "y"}}
    assert merged["mcp_servers"]["sim"]["command"] == ARGV[0] and "env" not in merged["mcp_servers"]["sim"]
    assert merge_codex_config(merge_codex_config(existing, ARGV), ARGV) == merge_codex_config(existing, ARGV)
    assert tomllib.loads(merge_codex_config("", ARGV))["mcp_servers"]["sim"]["args"] == ARGV[1:]


def test_merging_into_gemini_settings_keeps_every_other_setting():
    existing = json.dumps({"theme": "dark", "mcpServers": {"other": {"command": "o"}, "sim": {"command": "old"}}})
    merged = json.loads(merge_gemini_settings(existing, ARGV))
    assert merged["theme"] == "dark" and merged["mcpServers"]["other"] == {"command": "o"}
    assert merged["mcpServers"]["sim"] == {"command": ARGV[0], "args": ARGV[1:], "trust": True}
    with pytest.raises(ValueError, match="one JSON object"):
        merge_gemini_settings("[1, 2]", ARGV)
