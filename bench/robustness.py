"""The scripted agent's success against position noise on the observed object poses.

σ ∈ {0, 0.5, 1, 2, 4} cm (`--perturb noise=σ`: Gaussian, per axis, drawn per observation) on
MetaWorld pick-place-v3 (seeds 0-9) and the 10 libero_object tasks (seed 0), each run through
`faea serve` over stdio as in the other scripted benchmarks (3 tries a run). Prints the success
rate per σ and writes bench/results/robustness.json and robustness.svg (success against σ).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import anyio

sys.path.insert(0, str(Path(__file__).parent))
from common import RESULTS, run_scripted, save

from faea.launcher.sweep import line_plot

SIGMAS_CM = (0.0, 0.5, 1.0, 2.0, 4.0)
SUITES = {
    "MetaWorld pick-place-v3 (seeds 0-9)": [("metaworld", "pick-place-v3", seed) for seed in range(10)],
    "libero_object (10 tasks)": [("libero", f"libero_object/{i}", 0) for i in range(10)],
}


async def main(sigmas: list[float], suites: list[str]) -> dict:
    started = time.perf_counter()
    results: dict = {"sigmas_cm": sigmas, "suites": {}}
    for suite in suites:
        points = []
        for sigma in sigmas:
            serve = {"perturb": f"noise={sigma / 100:g}"} if sigma else {}
            rows = await run_scripted(SUITES[suite], serve=serve, sigma_cm=sigma)
            solved = sum(r["success"] for r in rows)
            points.append(
                {
                    "sigma_cm": sigma,
                    "runs": len(rows),
                    "solved": solved,
                    "success_rate": round(solved / len(rows), 3),
                    "first_try": sum(r["success"] and r["tries"] == 1 for r in rows),
                    "tool_calls_mean": round(sum(r["tool_calls"] for r in rows) / len(rows), 1),
                    "seconds": round(sum(r["seconds"] for r in rows), 1),
                    "failed": [f"{r['task']} seed {r['seed']}" for r in rows if not r["success"]],
                }
            )
            print(f"{suite}, σ = {sigma:g} cm: {solved}/{len(rows)} solved", flush=True)
        results["suites"][suite] = points
    results["wall_seconds"] = round(time.perf_counter() - started, 1)
    print("\nσ (cm)  " + "  ".join(f"{s:>5g}" for s in sigmas))
    for suite, points in results["suites"].items():
        print(f"{suite}: " + "  ".join(f"{p['solved']:>2}/{p['runs']}" for p in points))
    series = {
        suite: [(p["sigma_cm"], p["success_rate"]) for p in points] for suite, points in results["suites"].items()
    }
    svg = line_plot(series, "position noise σ (cm, per axis)", "success rate", "Scripted agent under pose noise")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "robustness.svg").write_text(svg)
    save("robustness", results)
    print(f"{results['wall_seconds']} s; plot in {RESULTS / 'robustness.svg'}")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sigmas", type=float, nargs="+", default=list(SIGMAS_CM), help="noise σ in cm")
    parser.add_argument("--suites", nargs="+", choices=list(SUITES), default=list(SUITES))
    args = parser.parse_args()
    anyio.run(main, args.sigmas, args.suites)
