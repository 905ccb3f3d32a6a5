"""`step` speed now against a baseline commit (default: round 1's last, 724e0dd), in one run.

Both servers run over MCP stdio side by side; their `step(max_steps=20)` calls are interleaved so
both see the same machine load. The baseline is checked out into a temporary git worktree and put
first on PYTHONPATH through a `faea` namespace shim (its folders under their installed names).
Goal (tool contract v2): no more than 5 % slower.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import anyio
from mcp.client import Client
from mcp.client.stdio import StdioServerParameters

sys.path.insert(0, str(Path(__file__).parent))
from common import save

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("server", "adapters", "launcher", "agent_config", "prompts", "cli")
SEGMENT = 20


def baseline_tree(commit: str, into: Path) -> Path:
    """A worktree of `commit` plus a shim folder whose `faea/<pkg>` point at its packages."""
    tree = into / "tree"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit], check=True, capture_output=True
    )
    shim = into / "shim" / "faea"
    shim.mkdir(parents=True)
    for package in PACKAGES:
        if (tree / package).is_dir():
            (shim / package).symlink_to(tree / package)
    return into / "shim"


def server(python_path: str | None, module: str, task: str, out: Path) -> StdioServerParameters:
    env = dict(os.environ)
    if python_path:
        env["PYTHONPATH"] = python_path
    args = ["-m", module, "serve", "--benchmark", "metaworld", "--task", task, "--out", str(out)]
    return StdioServerParameters(command=sys.executable, args=args, env=env)


async def measure(shim: Path, task: str, repeats: int) -> dict:
    timings: dict[str, list[float]] = {"baseline": [], "now": []}
    with tempfile.TemporaryDirectory() as out:
        old = server(str(shim), "faea.server.cli", task, Path(out) / "old")
        new = server(None, "faea.cli", task, Path(out) / "new")
        async with Client(old) as baseline, Client(new) as now:
            clients = {"baseline": baseline, "now": now}
            hands: dict[str, list[float]] = {}
            for i in range(repeats):
                for name, client in clients.items():
                    if i % 20 == 0:  # stay inside the 500-step episode
                        opening = json.loads((await client.call_tool("reset", {})).content[0].text)
                        hands[name] = opening["state"]["hand_pos"]
                    hand = hands[name]
                    target = [hand[0] + (0.05 if i % 2 else -0.05), hand[1], hand[2]]
                    started = time.perf_counter()
                    result = await client.call_tool("step", {"target": target, "gripper": -1, "max_steps": SEGMENT})
                    timings[name].append(time.perf_counter() - started)
                    hands[name] = json.loads(result.content[0].text)["state"]["hand_pos"]
    medians = {name: statistics.median(samples) * 1000 for name, samples in timings.items()}
    return {
        "task": task,
        "segment_steps": SEGMENT,
        "repeats": repeats,
        "median_ms": {k: round(v, 3) for k, v in medians.items()},
        "ratio_now_over_baseline": round(medians["now"] / medians["baseline"], 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--baseline", default="724e0dd")
    parser.add_argument("--task", default="pick-place-v3")
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        shim = baseline_tree(args.baseline, Path(scratch))
        try:
            result = anyio.run(measure, shim, args.task, args.repeats)
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(Path(scratch) / "tree")],
                check=False,
                capture_output=True,
            )
    result["baseline_commit"] = args.baseline
    print(
        f"step(max_steps={SEGMENT}) on MetaWorld {args.task}: now {result['median_ms']['now']} ms, "
        f"baseline {args.baseline} {result['median_ms']['baseline']} ms: "
        f"{result['ratio_now_over_baseline']}x (goal <= 1.05x)"
    )
    save("step_speed", result)


if __name__ == "__main__":
    main()
