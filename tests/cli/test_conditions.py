"""--perturb, --observation and --safety from the command line, and the robustness sweep of `faea batch`."""

from __future__ import annotations

import json
from pathlib import Path

from faea.adapters.safety import SafetyLimits
from faea.agent_config import AgentSettings, serve_args
from faea.cli.main import build_parser
from faea.server.session.perturb import Perturbation
from tests.cli.test_agent_commands import faea


def test_serve_args_carry_the_conditions_to_serve():
    settings = AgentSettings(perturb="noise=0.01,latency=2", observation="vision", safety="speed=1,force=80")
    argv = serve_args("metaworld", "pick-place-v3", **settings.serve_options())
    parsed = build_parser().parse_args(argv[3:])  # after `python -m faea.cli`
    assert parsed.perturb == Perturbation(noise=0.01, latency=2) and parsed.observation == "vision"
    assert parsed.safety == SafetyLimits(speed=1.0, force=80.0)
    assert "--perturb" not in serve_args("fake", "reach", **AgentSettings().serve_options())


def test_bad_values_are_refused_before_anything_starts(tmp_path: Path):
    perturb = faea("serve", "--benchmark", "fake", "--task", "reach", "--perturb", "noise=lots")
    assert perturb.returncode == 2 and "noise='lots' is not a number" in perturb.stderr
    grid = faea("run", "--benchmark", "fake", "--task", "reach", "--perturb", "noise=0/0.01", "--out", str(tmp_path))
    assert grid.returncode == 2 and "a grid ('/' between values) is for faea batch" in grid.stderr
    safety = faea("serve", "--benchmark", "fake", "--task", "reach", "--safety", "torque=3")
    assert safety.returncode == 2 and "'torque=3' is not a limit" in safety.stderr


def test_run_records_the_conditions_the_safety_count_and_the_audit(tmp_path: Path):
    done = faea(
        "run", "--benchmark", "fake", "--task", "pick-place", "--perturb", "bias=0.001", "--safety", "on",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    folder = tmp_path / "fake" / "pick-place" / "seed-0"
    meta = json.loads((folder / "meta.json").read_text())
    server = json.loads((folder / "server" / "meta.json").read_text())
    assert meta["perturbation"] == "bias=0.001" and meta["safety_limits"] == "speed=2,force=250,collision=100"
    assert server["perturbation"] == {"bias": 0.001, "seed": 0} and server["safety_limits"]["force"] == 250
    assert meta["safety_violations"] == 0 and meta["audit"]["passed"] is True and meta["success"]


def test_batch_sweeps_a_perturbation_grid_and_plots_success_against_it(tmp_path: Path):
    done = faea(
        "batch", "--benchmark", "fake", "--tasks", "pick-place", "--seeds", "0", "1", "--parallel", "2",
        "--perturb", "noise=0/0.001", "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "perturb-none" / "fake" / "pick-place" / "seed-1" / "meta.json").exists()
    point = json.loads((tmp_path / "perturb-noise=0.001" / "fake" / "pick-place" / "seed-0" / "meta.json").read_text())
    assert point["perturbation"] == "noise=0.001"
    rows = (tmp_path / "robustness-fake.csv").read_text().splitlines()
    assert rows[0] == "perturbation,noise,runs,success_rate,audit_flagged,safety_violations"
    assert rows[1] == "none,0,2,1.0,0,0" and rows[2].startswith("noise=0.001,0.001,2,")
    svg = (tmp_path / "robustness-fake.svg").read_text()
    assert svg.startswith("<svg") and "noise (m)" in svg and svg.count("<circle") == 2
