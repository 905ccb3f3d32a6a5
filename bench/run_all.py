"""Run every benchmark in turn; each prints its own ratios and writes bench/results/<name>.json."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHMARKS = [
    "stdio_overhead.py",
    "call_layers.py",
    "tools_list_floor.py",
    "recording_memory.py",
    "episode_cost.py",
    "metaworld_scripted.py",
    "libero_speed.py",
    "libero_scripted.py",
    "maniskill_speed.py",
    "maniskill_scripted.py",
    "batch_throughput.py",
    "safety_peaks.py",
    "robustness.py",
    "export_speed.py",
    "scripted_maniskill_robosuite.py",
]

if __name__ == "__main__":
    failed = [name for name in BENCHMARKS if subprocess.run([sys.executable, str(HERE / name)]).returncode]
    sys.exit(1 if failed else 0)
