"""`faea batch --engine ray` against a real Ray cluster that this module starts on loopback and stops.

The cluster is `ray start --head --block --num-cpus 2` bound to 127.0.0.1, with token
authentication on (Ray's default) and a token made for this module alone. Every batch runs as a
user runs it: the `faea` command in a subprocess. Teardown checks that no process of the cluster
(GCS, raylet, Ray workers, simulator workers) is left.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from faea.launcher.run import API_KEY_VARIABLES
from tests.conftest import faea_command, skip_unless_installed

FAKE = ["--benchmark", "fake", "--tasks", "pick-place", "reach", "--seeds", "0", "1", "2"]
METAWORLD = ["reach-v3", "button-press-v3", "door-open-v3", "drawer-close-v3", "pick-place-v3", "window-open-v3"]
TIMES = {"started_at", "finished_at", "updated_at", "wall_s", "written_at"}


@dataclass
class Cluster:
    address: str
    env: dict[str, str]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _session_processes(sid: int) -> list[int]:
    """Live processes of the cluster's session (`ray start` runs in its own)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if os.getsid(int(entry.name)) == sid:
                    found.append(int(entry.name))
            except (ProcessLookupError, PermissionError):
                continue
    return found


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    if importlib.util.find_spec("ray") is None:
        skip_unless_installed("Ray is not installed (pip install 'faea[ray]')")
    temp = tempfile.mkdtemp(prefix="faea-ray-", dir="/tmp")  # short: Ray's socket paths live under it
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES and not k.startswith("RAY_")}
    env |= {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    port = _free_port()
    command = [str(Path(sys.executable).parent / "ray"), "start", "--head", "--block", "--num-cpus", "2"]
    command += ["--port", str(port), "--include-dashboard", "false", "--temp-dir", temp, "--disable-usage-stats"]
    log = open(Path(temp) / "head.log", "w")  # noqa: SIM115 - closed at teardown
    head = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        while "Ray runtime started" not in (Path(temp) / "head.log").read_text():
            assert head.poll() is None and time.monotonic() < deadline, (Path(temp) / "head.log").read_text()
            time.sleep(0.5)
        yield Cluster(f"127.0.0.1:{port}", env)
    finally:
        head.send_signal(signal.SIGTERM)  # `ray start --block` stops what it started
        head.wait(timeout=60)
        deadline = time.monotonic() + 30
        while (left := _session_processes(head.pid)) and time.monotonic() < deadline:
            time.sleep(0.5)
        for pid in left:
            os.kill(pid, signal.SIGKILL)
        log.close()
        shutil.rmtree(temp, ignore_errors=True)
        assert not left, f"processes of the Ray cluster outlived it: {left}"


def batch(env: dict[str, str], *args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        faea_command("batch", *args), env=env, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )


def start_batch(env: dict[str, str], *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        faea_command("batch", *args),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
    )


def runs(root: Path) -> dict[str, Any]:
    """Every run folder under `root`: its files, and its meta and episode without timestamps."""
    found = {}
    for meta_path in sorted(root.glob("*/*/seed-*/meta.json")):
        folder = meta_path.parent
        if not folder.name.removeprefix("seed-").isdigit():  # a run set aside (`.interrupted-<time>`)
            continue
        files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
        meta = {k: v for k, v in json.loads(meta_path.read_text()).items() if k not in TIMES}
        episode = folder / "episode.json"
        steps = (
            {k: v for k, v in json.loads(episode.read_text()).items() if k not in TIMES} if episode.exists() else None
        )
        found[str(folder.relative_to(root))] = {"files": files, "meta": meta, "episode": steps}
    return found


def summary(root: Path) -> list[dict[str, str]]:
    """The batch report's summary table (`faea.launcher.report`), without its times."""
    with (root / "report" / "summary.csv").open() as rows:
        return [{k: v for k, v in row.items() if k != "minutes_per_run"} for row in csv.DictReader(rows)]


def progress(stderr: str) -> list[str]:
    """The finished-run lines of the progress output, as 'status label', in any order."""
    lines = [line.split("] ", 1)[1] for line in stderr.splitlines() if "] ok=" in line]
    return sorted(" ".join(line.split()[1:]) for line in lines)


def counted(stderr: str, done: int, total: int, ok: int) -> str | None:
    """The progress line that says `done` of `total` runs are over, `ok` of them solved (None if none does)."""
    pattern = re.compile(rf"(^|\s){done}/{total} \[[^\]]*\] ok={ok} ")
    return next((line for line in stderr.splitlines() if pattern.search(line)), None)


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory: pytest.TempPathFactory, cluster: Cluster) -> Path:
    out = tmp_path_factory.mktemp("local")
    done = batch(cluster.env, *FAKE, "--parallel", "2", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize("results", ["driver", "shared"])
def test_six_runs_on_ray_match_the_local_engine(cluster: Cluster, local_reference: Path, tmp_path: Path, results: str):
    done = batch(
        cluster.env,
        *FAKE,
        "--engine",
        "ray",
        "--address",
        cluster.address,
        "--results",
        results,
        "--out",
        str(tmp_path),
    )
    assert done.returncode == 0, done.stderr
    assert counted(done.stderr, 6, 6, ok=6) and "Ray dashboard:" in done.stderr and "(ray engine)" in done.stderr
    assert len(runs(tmp_path)) == 6
    assert runs(tmp_path) == runs(local_reference)
    assert summary(tmp_path) == summary(local_reference)
    assert (tmp_path / "report" / "report.md").exists()
    local_lines = batch(cluster.env, *FAKE, "--out", str(local_reference)).stderr  # resumes: all skipped
    again = batch(cluster.env, *FAKE, "--engine", "ray", "--address", cluster.address, "--out", str(tmp_path))
    assert again.returncode == 0 and progress(again.stderr) == progress(local_lines)
    assert all(line.startswith("skip ") for line in progress(again.stderr))


def test_a_run_no_node_can_hold_is_refused_not_queued_forever(cluster: Cluster, tmp_path: Path):
    args = ["--benchmark", "fake", "--tasks", "reach", "--engine", "ray", "--address", cluster.address]
    done = batch(cluster.env, *args, "--gpus-per-run", "1", "--out", str(tmp_path), timeout=120)
    assert "no node of the Ray cluster has 1 CPU, 0.5 GB of memory and 1 GPU for a fake run" in done.stderr
    line = counted(done.stderr, 1, 1, ok=0)
    assert line and " fail reach seed 0" in line, done.stderr
    assert not (tmp_path / "fake").exists(), "nothing ran"


def _mid_run_simulator(out: Path, deadline: float) -> tuple[int, Path]:
    """A simulator worker that is serving a session under `out`, and that session's run folder.

    A warm worker's stdout is its current session's worker.log (a replay sends it back to the
    Ray worker's own log), so one that points into `out` is in the middle of a run.
    """
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            try:
                if not entry.name.isdigit() or b"faea.server.child" not in (entry / "cmdline").read_bytes():
                    continue
                log = Path(os.readlink(entry / "fd" / "1"))
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                owner = Path(f"/proc/{parent}/cmdline").read_bytes()
            except (OSError, ValueError):
                continue
            if log.is_relative_to(out) and log.name == "worker.log" and owner.startswith(b"ray::"):
                return parent, log.parent.parent
        time.sleep(0.02)
    raise AssertionError("no run was seen in progress")


def test_a_ray_worker_killed_mid_run_is_retried_and_nothing_is_lost_or_doubled(cluster: Cluster, tmp_path: Path):
    args = ["--benchmark", "metaworld", "--tasks", *METAWORLD, "--engine", "ray", "--address", cluster.address]
    args += ["--results", "shared", "--parallel", "2", "--out", str(tmp_path)]
    process = start_batch(cluster.env, *args)
    try:
        ray_worker, folder = _mid_run_simulator(tmp_path, time.monotonic() + 180)
        os.kill(ray_worker, signal.SIGKILL)
        _, stderr = process.communicate(timeout=300)
    finally:
        process.kill()
    assert process.returncode == 0, stderr
    assert progress(stderr) == sorted(f"ok {task} seed 0" for task in METAWORLD), "each run reported exactly once"
    metas = [run["meta"] for run in runs(tmp_path).values()]
    assert len(metas) == 6 and all(m["finished"] and m["success"] and m["replay_success"] for m in metas)
    (aside,) = folder.parent.glob(f"{folder.name}.interrupted-*")  # the killed attempt, kept beside the rerun
    assert not json.loads((aside / "meta.json").read_text())["finished"]
    assert summary(tmp_path)[-1]["runs"] == "6" and summary(tmp_path)[-1]["tasks"] == "6"


def test_a_driver_stopped_with_ctrl_c_resumes(cluster: Cluster, tmp_path: Path):
    args = ["--benchmark", "fake", "--tasks", "pick-place", "--seeds", *"012345", "--engine", "ray"]
    args += ["--address", cluster.address, "--parallel", "1", "--out", str(tmp_path)]
    process = start_batch(cluster.env, *args)
    first = tmp_path / "fake" / "pick-place" / "seed-0" / "meta.json"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and not (first.exists() and json.loads(first.read_text())["finished"]):
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and "Run the same command again to resume" in stderr, stderr
    kept = json.loads(first.read_text())
    assert kept["finished"] and kept["success"]
    resumed = batch(cluster.env, *args)
    assert resumed.returncode == 0, resumed.stderr
    assert "skip pick-place seed 0" in resumed.stderr
    assert json.loads(first.read_text()) == kept
    metas = runs(tmp_path)
    assert len(metas) == 6 and all(m["meta"]["finished"] for m in metas.values())


RAY_BLOCKED = "import sys; sys.modules['ray'] = None; from faea.cli.main import main; sys.exit(main(sys.argv[1:]))"


def without_ray(*args: str) -> subprocess.CompletedProcess[str]:
    """`faea` in an interpreter where `import ray` fails, as where Ray is not installed."""
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    command = [sys.executable, "-c", RAY_BLOCKED, *args]
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def test_engine_ray_without_ray_says_how_to_install_it(tmp_path: Path):
    done = without_ray(
        "batch", "--benchmark", "fake", "--tasks", "reach", "--engine", "ray", "--out", str(tmp_path / "x")
    )
    assert done.returncode == 2, done.stderr
    assert "--engine ray needs Ray" in done.stderr and "pip install 'faea[ray]'" in done.stderr
    assert not (tmp_path / "x").exists(), "nothing starts"
    local = without_ray("batch", "--benchmark", "fake", "--tasks", "reach", "--out", str(tmp_path / "local"))
    assert local.returncode == 0 and counted(local.stderr, 1, 1, ok=1), "the local engine needs no Ray"
    flags = without_ray("batch", "--benchmark", "fake", "--tasks", "reach", "--address", "auto", "--out", str(tmp_path))
    assert flags.returncode == 2 and "--address: for --engine ray only" in flags.stderr


def test_an_evaluation_on_ray_matches_the_local_one(cluster: Cluster, tmp_path: Path):
    """`faea eval --engine ray`: each rollout a Ray task, the policy loaded on the node; the same folders."""
    root = Path(__file__).parents[2]  # where the test policy imports from
    policy = ["--policy", "tests.launcher.eval_policies:fake", "--max-episode-steps", "60", "--no-video"]
    common = ["eval", "--benchmark", "fake", "--tasks", "pick-place", "reach", "--seeds", "0", "1", *policy]
    outs = {}
    for engine in (["--parallel", "2"], ["--engine", "ray", "--address", cluster.address]):
        outs[engine[1]] = out = tmp_path / engine[1]
        done = subprocess.run(
            faea_command(*common, *engine, "--out", str(out)),
            env=cluster.env,
            capture_output=True,
            text=True,
            timeout=240,
            cwd=root,
            stdin=subprocess.DEVNULL,
        )
        assert done.returncode == 0, done.stderr[-3000:]
    local, remote = runs(outs["2"]), runs(outs["ray"])
    assert sorted(local) == sorted(remote) and len(local) == 4
    for key, run in local.items():
        assert run["files"] == remote[key]["files"] and run["episode"] == remote[key]["episode"], key
        keys = ("success", "stop_reason", "rollout_steps", "steps", "agent", "policy")
        assert {k: run["meta"].get(k) for k in keys} == {k: remote[key]["meta"].get(k) for k in keys}, key
    assert summary(outs["2"]) == summary(outs["ray"])
