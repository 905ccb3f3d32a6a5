"""The three hosts side by side, offline: `faea batch --agent claude/codex/gemini` over real CLIs, each
against a local fake of its own model API whose "model" is the tests' scripted policy for the task its
prompt names (tests/launcher/hosts/). The model costs nothing and answers at once, so what differs is
the host: its start, its requests and their size (input tokens as the fakes count them: a flat 100 per
request), and what it reports. Writes the batch (one folder per host, each with its report) and the
comparison (comparison.md / .html / .csv) under --out, and prints seconds per run by host.

    python bench/hosts_offline.py --benchmark metaworld --tasks pick-place-v3 reach-v3 --seeds 0 1
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import save

HOSTS = ("claude", "codex", "gemini")


def main() -> int:
    from faea.launcher.offline.conversations import EachConversation
    from faea.launcher.offline.hosts import all_hosts

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--benchmark", default="metaworld")
    parser.add_argument("--tasks", nargs="+", default=["pick-place-v3", "reach-v3"])
    parser.add_argument("--seeds", nargs="+", default=["0", "1"])
    parser.add_argument("--out", default=f"bench/results/hosts-{time.strftime('%Y%m%d-%H%M%S')}")
    args = parser.parse_args()
    out = Path(args.out).resolve()
    models = {host: EachConversation() for host in HOSTS}
    with ExitStack() as fakes:
        _, proxy, env = all_hosts(fakes, models, out / "home")
        command = [sys.executable, "-m", "faea.cli", "batch", "--benchmark", args.benchmark, "--tasks", *args.tasks]
        command += ["--seeds", *args.seeds, "--agent", "/".join(HOSTS), "--model", "fake-model", "--parallel", "1"]
        began = time.perf_counter()
        done = subprocess.run([*command, "--out", str(out / "batch")], env=env, stdin=subprocess.DEVNULL)
        wall = time.perf_counter() - began
    per_host = {}
    for host in HOSTS:
        metas = [
            json.loads(p.read_text()) for p in sorted((out / "batch" / f"agent-{host}").glob("*/*/seed-*/meta.json"))
        ]
        per_host[host] = {
            "runs": len(metas),
            "solved": sum(bool(m.get("success")) for m in metas),
            "seconds_per_run": round(sum(m["wall_s"] for m in metas) / max(1, len(metas)), 1),
            "requests": len([b for _, _, m in models[host].conversations for b in m.requests]),
            "version": metas[0].get("host_version") if metas else None,
        }
        print(f"{host}: {per_host[host]}")
    print(f"batch wall {wall:.0f} s (load average {os.getloadavg()[0]:.1f}); proxy attempts: {len(proxy.attempts)}")
    save("hosts_offline", {"args": vars(args), "hosts": per_host, "wall_s": round(wall, 1), "out": str(out)})
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
