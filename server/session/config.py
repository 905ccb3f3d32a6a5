"""What one `faea serve` runs: the benchmark task, its limits, and the conditions it runs under."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faea.adapters.safety import SafetyLimits
from faea.server import protocol
from faea.server.session.perturb import Perturbation


@dataclass(frozen=True)
class ServerConfig:
    benchmark: str
    task: str
    seed: int = 0
    out_root: Path = Path("runs")
    allow_task_switch: bool = False
    step_timeout: float = 120.0
    start_timeout: float = 300.0
    agent: str = "unknown"
    max_tries: int | None = None
    max_episode_steps: int | None = None  # None: the benchmark's own per-try limit
    session_dir: Path | None = None  # stdio: write the one session here instead of under out_root
    observation: str = "state"  # "vision": proprioception, the goal, and cameras (`faea.server.observation`)
    perturbation: Perturbation | None = None  # what the tools' states go through (`faea.server.session.perturb`)
    safety: SafetyLimits | None = None  # the supervisor's limits (`faea.adapters.safety`); None: none
    view_port: int | None = None  # the live view's loopback port (0: any free one); None: no view
    tools: str = "primitives"  # "skills": the skill tier beside the five primitives (`faea.server.mcp.skill_tools`)

    def conditions(self) -> dict[str, Any]:
        """The observation mode, perturbation and safety limits, for meta.json and episode.json."""
        conditions: dict[str, Any] = {"observation": self.observation}
        if self.tools != "primitives":
            conditions["tools"] = self.tools
        if self.perturbation is not None and self.perturbation.active:
            conditions["perturbation"] = {**self.perturbation.describe(), "seed": self.perturbation_seed}
        if self.safety is not None and self.safety.active:
            conditions["safety_limits"] = self.safety.describe()
        return conditions

    def tries_left(self, tries: int) -> int | None:
        """How many more resets `--max-tries` allows after `tries` (None: no limit)."""
        return None if self.max_tries is None else max(0, self.max_tries - tries)

    def start_request(self, task: str, log_path: str) -> protocol.Start:
        """What starts this server's simulator on `task`, its output going to `log_path`."""
        spec, safety = self.perturbation, self.safety
        return protocol.Start(
            self.benchmark,
            task,
            self.max_episode_steps,
            observation=self.observation,
            latency=spec.latency if spec is not None and spec.active else 0,
            safety=safety if safety is not None and safety.active else None,
            log_path=log_path,
        )

    @property
    def perturbation_seed(self) -> int:
        spec = self.perturbation
        return spec.seed if spec is not None and spec.seed is not None else self.seed
