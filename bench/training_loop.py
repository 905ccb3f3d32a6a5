"""The data loop, measured: the scripted agent's demonstrations, a LeRobot policy trained on them, and
`faea eval` of that policy on seeds never used for data, beside the scripted agent on the same seeds.

Every stage is the real command line, as a user runs it (docs/training.md):

1. ``demos``: `faea batch --agent scripted` on the training seeds (`TRAIN_SEEDS`) of `TASKS`;
2. ``export``: per task and per number of demonstrations (`SIZES`: the first k solved training seeds,
   nested), `faea export --format lerobot --layout gym` (state-based: no cameras); ``quality``:
   `faea data` on each task's 50 demonstrations;
3. ``train``: LeRobot's own `lerobot-train`, an ACT policy per task and size (`ACT`, `TRAIN`), CPU,
   one thread; its wall time is recorded;
4. ``eval``: `faea eval` of each policy on `TEST_SEEDS` (held out: never demonstrated, never tuned on);
5. ``scripted``: `faea batch --agent scripted` on `TEST_SEEDS`, the rate the policies are set beside;
6. ``throughput``: `faea eval` at --parallel 1 and 2 (the 50-demonstration policy of `SPEED_TASK`, and
   a callable that holds still, to part the policy's cost from the env's), against MetaWorld's own
   env stepping in the same run;
7. ``table``: the tables, from what the stages left (``<out>/loop.md``, ``loop.json``).

The training budget (`TRAIN`) was chosen on `VALIDATION_SEEDS` (``--stage tune``), not on the test
seeds. Each stage skips what is already there, so an interrupted loop resumes. Run it under
``nice -n 10`` on a shared machine: ``nice -n 10 .venv/bin/python bench/training_loop.py``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from faea.server.files import write_json

ROOT = Path(__file__).resolve().parents[1]
FAEA = [sys.executable, "-m", "faea.cli"]
LEROBOT = ROOT / ".venv-lerobot" / "bin" / "python"
TASKS = ["reach-v3", "push-v3", "pick-place-v3", "drawer-open-v3", "button-press-topdown-v3"]
TRAIN_SEEDS = list(range(60))  # the demonstrations: the first 50 solved of these
SIZES = (10, 25, 50)
VALIDATION_SEEDS = list(range(500, 510))  # where the training budget was chosen
TEST_SEEDS = list(range(1000, 1020))  # held out: reported on
SPEED_TASK, SPEED_SEEDS, HOLD_STEPS = "push-v3", list(range(2000, 2016)), 300  # the throughput stage's
# A small ACT on the gym layout's state (no images, so no vision backbone): 0.4M parameters.
ACT = {
    "policy.type": "act", "policy.device": "cpu", "policy.push_to_hub": "false", "policy.dim_model": "128",
    "policy.n_heads": "4", "policy.dim_feedforward": "512", "policy.n_encoder_layers": "2",
    "policy.n_decoder_layers": "1", "policy.use_vae": "false", "policy.chunk_size": "20",
    "policy.n_action_steps": "10", "policy.optimizer_lr": "3e-4", "policy.dropout": "0.0",
    # ACT normalizes no ENV feature by default: the objects' and goals' positions are scaled too.
    "policy.normalization_mapping": json.dumps({k: "MEAN_STD" for k in ("VISUAL", "STATE", "ENV", "ACTION")}),
}  # fmt: skip
TRAIN = {"steps": "400", "batch_size": "32", "num_workers": "0", "seed": "1000"}  # steps: `--stage tune`
TUNE_TASKS, TUNE_STEPS = ("push-v3", "pick-place-v3"), (200, 400, 600)  # what `--stage tune` trains and evaluates


def run(command: list[str], log: Path, env: dict[str, str] | None = None) -> float:
    """Run `command` (output into `log`), fail loudly if it fails; returns its wall time in seconds."""
    log.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with open(log, "a") as out:
        out.write(f"$ {' '.join(command)}\n")
        out.flush()
        done = subprocess.run(
            command, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT, env={**os.environ, **(env or {})}
        )
    if done.returncode != 0:
        raise SystemExit(f"failed ({done.returncode}): {' '.join(command)}; see {log}")
    return round(time.perf_counter() - started, 1)


def rows(batch: Path) -> list[dict[str, str]]:
    with open(batch / "report" / "runs.csv") as f:
        return list(csv.DictReader(f))


def demos(out: Path) -> None:
    run([*FAEA, "batch", "--benchmark", "metaworld", "--tasks", *TASKS, "--seeds", *map(str, TRAIN_SEEDS),
         "--agent", "scripted", "--parallel", "2", "--out", str(out / "demos")], out / "logs" / "demos.log")  # fmt: skip


def solved_runs(out: Path, task: str) -> list[Path]:
    """The task's solved training runs, in seed order (the first k make the k-demonstration set)."""
    solved = [r for r in rows(out / "demos") if r["task"] == task and r["status"] == "solved"]
    return [Path(r["folder"]) for r in sorted(solved, key=lambda r: int(r["seed"]))]


def dataset(out: Path, task: str, k: int) -> Path:
    return out / "data" / f"{task}-{k}" / "metaworld" / task


def export(out: Path) -> None:
    for task in TASKS:
        solved = solved_runs(out, task)
        for k in SIZES:
            if len(solved) < k:
                raise SystemExit(f"{task}: {len(solved)} solved training runs, fewer than {k}: add TRAIN_SEEDS")
            if dataset(out, task, k).exists():
                continue
            folders = [str(f) for f in solved[:k]]
            target = str(out / "data" / f"{task}-{k}")
            run([*FAEA, "export", *folders, "--format", "lerobot", "--layout", "gym", "--out", target],
                out / "logs" / "export.log")  # fmt: skip


def quality(out: Path) -> None:
    """`faea data` on each task's 50 demonstrations: what the training sets hold."""
    for task in TASKS:
        target = out / "quality" / task
        if not (target / "quality.json").exists():
            folders = [str(f) for f in solved_runs(out, task)[: SIZES[-1]]]
            run([*FAEA, "data", *folders, "--out", str(target)], out / "logs" / "quality.log")


def policy_folder(out: Path, task: str, k: int) -> Path:
    return out / "policies" / f"{task}-{k}"


def train_one(
    out: Path, task: str, k: int, steps: str | None = None, folder: Path | None = None, save_freq: int | None = None
) -> float:
    """`lerobot-train` on one dataset; its wall time (s)."""
    folder = folder or policy_folder(out, task, k)
    shutil.rmtree(folder, ignore_errors=True)  # an interrupted training starts over
    settings = {**ACT, **TRAIN, **({"steps": steps} if steps else {})}
    arguments = [f"--{key}={value}" for key, value in settings.items()]
    command = [str(LEROBOT), "-m", "lerobot.scripts.lerobot_train", f"--dataset.repo_id=faea/metaworld-{task}",
               f"--dataset.root={dataset(out, task, k).resolve()}", *arguments, "--eval_freq=0", "--log_freq=200",
               f"--save_freq={save_freq or settings['steps']}", "--wandb.enable=false", f"--output_dir={folder.resolve()}"]  # fmt: skip
    return run(command, out / "logs" / f"train-{folder.name}.log", {"OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"})


def train(out: Path) -> None:
    record = out / "train.jsonl"
    for task in TASKS:
        for k in SIZES:
            if (policy_folder(out, task, k) / "checkpoints" / "last" / "pretrained_model").exists():
                continue
            seconds = train_one(out, task, k)
            frames = json.loads((dataset(out, task, k) / "meta" / "info.json").read_text())["total_frames"]
            with open(record, "a") as f:
                f.write(json.dumps({"task": task, "demos": k, "frames": frames, "seconds": seconds, **TRAIN}) + "\n")


def evaluate(policy: Path, task: str, seeds: list[int], target: Path, log: Path, parallel: int = 2) -> float:
    return run([*FAEA, "eval", "--benchmark", "metaworld", "--tasks", task, "--seeds", *map(str, seeds),
                "--policy", str(policy), "--parallel", str(parallel), "--no-video", "--out", str(target)], log)  # fmt: skip


def eval_all(out: Path) -> None:
    for task in TASKS:
        for k in SIZES:
            target = out / "eval" / f"{task}-{k}"
            if not (target / "report" / "runs.csv").exists():
                evaluate(policy_folder(out, task, k), task, TEST_SEEDS, target, out / "logs" / "eval.log")


def scripted(out: Path) -> None:
    run([*FAEA, "batch", "--benchmark", "metaworld", "--tasks", *TASKS, "--seeds", *map(str, TEST_SEEDS),
         "--agent", "scripted", "--parallel", "2", "--out", str(out / "scripted-test")], out / "logs" / "scripted.log")  # fmt: skip


def tune(out: Path) -> None:
    """The training budget, chosen on the validation seeds: one longer training per tuning task on its
    50 demonstrations, its checkpoints (ACT's learning rate is constant: a checkpoint at step s is a
    training of s steps) each evaluated on `VALIDATION_SEEDS`."""
    for task in TUNE_TASKS:
        folder = out / "tune" / f"{task}-50"
        if not (folder / "checkpoints" / "last").exists():
            seconds = train_one(out, task, 50, str(TUNE_STEPS[-1]), folder, save_freq=TUNE_STEPS[0])
            (out / "tune" / f"{task}-seconds.txt").write_text(str(seconds))
        for checkpoint in TUNE_STEPS:
            target = out / "tune" / f"eval-{task}-{checkpoint}"
            if not (target / "report" / "runs.csv").exists():
                where = folder / "checkpoints" / f"{checkpoint:06d}"
                evaluate(where, task, VALIDATION_SEEDS, target, out / "logs" / "tune.log")
            solved = sum(r["status"] == "solved" for r in rows(target))
            print(
                f"tune: {task}, 50 demos, {checkpoint} steps: {solved}/{len(VALIDATION_SEEDS)} on the validation seeds"
            )


def hold(observation: dict[str, Any]) -> list[float]:
    """A policy that costs nothing: the hand stays where it is (the throughput stage's baseline)."""
    return [*observation["hand_pos"], -1.0]


RAW_STEPS = """
import sys, time, gymnasium, metaworld, numpy as np
env = gymnasium.make("Meta-World/MT1", env_name=sys.argv[1], seed=0)
env.reset(seed=0)
action = np.zeros(4, dtype=np.float32)
started, steps = time.perf_counter(), int(sys.argv[2])
for i in range(steps):
    _, _, terminated, truncated, _ = env.step(action)
    if terminated or truncated:
        env.reset()
print(steps / (time.perf_counter() - started))
"""


def raw_steps_per_second(task: str, steps: int = 3000) -> float:
    """MetaWorld's own env, stepped in a loop with no faea around it (its `truncated` ends each 500 steps)."""
    done = subprocess.run(
        [sys.executable, "-c", RAW_STEPS, task, str(steps)], capture_output=True, text=True, check=True
    )
    return round(float(done.stdout.strip().splitlines()[-1]), 1)


def throughput(out: Path) -> None:
    """Rollouts per minute and env steps per second of `faea eval` at --parallel 1 and 2, and the raw
    simulator's steps per second, measured one after the other in this run: the callable that holds
    still (rollouts of exactly `HOLD_STEPS` steps: the env's own cost) and the 50-demonstration ACT
    policy (rollouts that end at success, each success replayed to verify it)."""
    results = []
    raw_before = raw_steps_per_second(SPEED_TASK)
    policies = {
        "hold still (callable)": ("bench.training_loop:hold", ["--max-episode-steps", str(HOLD_STEPS)]),
        "ACT (50 demos)": (str(policy_folder(out, SPEED_TASK, 50)), []),
    }
    for label, (policy, extra) in policies.items():
        for parallel in (1, 2):
            target = out / "throughput" / f"{label.split()[0].lower()}-p{parallel}"
            shutil.rmtree(target, ignore_errors=True)
            command = [*FAEA, "eval", "--benchmark", "metaworld", "--tasks", SPEED_TASK, "--seeds", *map(str, SPEED_SEEDS),
                       "--policy", policy, "--parallel", str(parallel), "--no-video", "--out", str(target), *extra]  # fmt: skip
            seconds = run(command, out / "logs" / "throughput.log")
            metas = [json.loads((Path(r["folder"]) / "meta.json").read_text()) for r in rows(target)]
            steps = sum(m["rollout_steps"] for m in metas)
            in_rollouts = sum(m["wall_s"] for m in metas)
            results.append({"policy": label, "parallel": parallel, "rollouts": len(metas), "seconds": seconds,
                            "steps": steps, "solved": sum(bool(m["success"]) for m in metas),
                            "rollouts_per_minute": round(60 * len(metas) / seconds, 2),
                            "env_steps_per_second": round(steps / seconds, 1),
                            "steps_per_second_in_a_rollout": round(steps / in_rollouts, 1)})  # fmt: skip
    raw_after = raw_steps_per_second(SPEED_TASK)
    raw = round((raw_before + raw_after) / 2, 1)
    for result in results:
        result["raw_steps_per_second"] = raw
        result["ratio_to_raw"] = round(result["env_steps_per_second"] / raw, 4)
    record = {"raw_steps_per_second": [raw_before, raw_after], "runs": results, "load_average": os.getloadavg()}
    write_json(out / "throughput.json", record, indent=1)


def machine() -> dict[str, Any]:
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor())  # fmt: skip
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return {"cpu": model, "cores": os.cpu_count(), "memory_gb": round(memory, 1), "load_average": os.getloadavg(),
            "python": platform.python_version(), "started": time.strftime("%Y-%m-%d %H:%M:%S")}  # fmt: skip


def tables(out: Path) -> None:
    from training_loop_tables import write_tables

    print(write_tables(out, TASKS, SIZES, TEST_SEEDS).read_text())


STAGES = {
    "demos": demos,
    "export": export,
    "quality": quality,
    "train": train,
    "eval": eval_all,
    "scripted": scripted,
    "throughput": throughput,
    "table": tables,
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "bench" / "results" / "loop"))
    parser.add_argument("--stage", choices=["all", "tune", *STAGES], default="all")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "machine.json").exists():
        write_json(out / "machine.json", machine(), indent=1)
    if args.stage == "tune":
        tune(out)
        return 0
    for name, stage in STAGES.items():
        if args.stage in ("all", name):
            started = time.perf_counter()
            stage(out)
            print(f"loop: {name} done in {time.perf_counter() - started:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))  # training_loop_tables
    sys.exit(main())
