"""Every verified success replays: the scripted agent in `faea batch` (warm workers, as batches run) on
each benchmark, at seeds it was not tuned on, and each success its server saw replayed in a fresh
simulator (what `faea run` does). Counts, per benchmark, the runs whose server saw success and those
whose success also replayed; any run where the two differ is listed.

Prints the table and writes bench/results/replay_sweep.json. ``--quick`` runs a few tasks each.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench.common import save

# (benchmark, tasks, seeds): seeds above the reporting ones (0-9), so none was tuned on.
SWEEP = [
    ("metaworld", ["all"], ["100", "101"]),
    (
        "maniskill",
        [
            "PickCube-v1",
            "PushCube-v1",
            "PullCube-v1",
            "LiftPegUpright-v1",
            "StackCube-v1",
            "PokeCube-v1",
            "RollBall-v1",
            "PlaceSphere-v1",
            "StackPyramid-v1",
            "PegInsertionSide-v1",
            "PlugCharger-v1",
        ],
        ["100", "101", "102"],
    ),
    ("robosuite", ["all"], ["100", "101"]),
    ("libero", ["libero_object", "libero_goal"], ["11"]),
]
QUICK = [
    ("metaworld", ["pick-place-v3", "door-open-v3", "drawer-close-v3"], ["100"]),
    ("maniskill", ["PickCube-v1", "PlugCharger-v1"], ["100"]),
    ("robosuite", ["Lift", "Door"], ["100"]),
    ("libero", ["libero_object/0"], ["11"]),
]


def sweep_one(benchmark: str, tasks: list[str], seeds: list[str], out: Path, parallel: int) -> dict[str, Any]:
    started = time.perf_counter()
    command = [sys.executable, "-m", "faea.cli", "batch", "--benchmark", benchmark, "--agent", "scripted"]
    command += ["--tasks", *tasks, "--seeds", *seeds, "--parallel", str(parallel), "--out", str(out)]
    subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    runs = [json.loads(p.read_text()) | {"folder": str(p.parent)} for p in out.glob("*/*/seed-*/meta.json")]
    seen = [r for r in runs if r.get("server_success")]
    replayed = [r for r in seen if r.get("replay_success")]
    return {
        "benchmark": benchmark,
        "runs": len(runs),
        "server_successes": len(seen),
        "replayed": len(replayed),
        "later_try_successes": sum(1 for r in seen if (r.get("tries_to_success") or 1) > 1),
        "not_replayed": [
            {"folder": r["folder"], "differences": r.get("replay_differences"), "note": r.get("note")}
            for r in seen
            if not r.get("replay_success")
        ],
        "minutes": round((time.perf_counter() - started) / 60, 1),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--parallel", type=int, default=2)
    parser.add_argument("--only", nargs="+", help="only these benchmarks")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as root:
        for benchmark, tasks, seeds in QUICK if args.quick else SWEEP:
            if args.only and benchmark not in args.only:
                continue
            row = sweep_one(benchmark, tasks, seeds, Path(root) / benchmark, args.parallel)
            rows.append(row)
            print(
                f"{benchmark:<10} runs {row['runs']:>4}  server successes {row['server_successes']:>4}  replayed "
                f"{row['replayed']:>4}  (successes on a later try: {row['later_try_successes']})  {row['minutes']} min",
                flush=True,
            )
            for missed in row["not_replayed"]:
                print("   not replayed:", missed, flush=True)
    total = {k: sum(r[k] for r in rows) for k in ("runs", "server_successes", "replayed")}
    print(
        f"all        runs {total['runs']:>4}  server successes {total['server_successes']:>4}  replayed {total['replayed']:>4}"
    )
    save("replay_sweep", {"benchmarks": rows, "total": total})
    return 0 if total["server_successes"] == total["replayed"] else 1


if __name__ == "__main__":
    sys.exit(main())
