"""`faea run`'s in-process server (a batch on a warm pool) is the one `faea serve` would run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from faea.agent_config import serve_args
from faea.cli.main import build_parser
from faea.cli.server_commands import server_config
from faea.launcher.run import server_config_for


@pytest.mark.parametrize(
    "serve",
    [
        {"seed": 0, "agent": "scripted"},
        {
            "seed": 3,
            "session_dir": Path("/tmp/a-session"),
            "max_tries": 4,
            "max_episode_steps": 120,
            "agent": "claude",
            "perturb": "noise=0.01,latency=2,seed=5",
            "observation": "vision",
            "safety": "on",
            "view_port": 8765,
        },
        {"seed": 1, "agent": "scripted", "tools": "skills"},
    ],
)
def test_the_in_process_server_is_the_one_faea_serve_builds_from_the_same_options(serve: dict[str, Any]):
    argv = serve_args("metaworld", "reach-v3", **serve)
    parsed = server_config(build_parser().parse_args(argv[argv.index("faea.cli") + 1 :]))
    assert server_config_for("metaworld", "reach-v3", **serve) == parsed
