"""`faea batch` keeps what an interrupted run left and runs the task again (the real command)."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

from faea.launcher.run import API_KEY_VARIABLES
from tests.conftest import faea_command, import_or_skip


def test_an_unfinished_run_is_set_aside_and_run_again(tmp_path: Path):
    runs = tmp_path / "fake" / "reach"
    # seed 0: a run cut off mid-way (meta.json says it has not finished); seed 1: a meta.json cut
    # off mid-write. Neither may be skipped as done, and neither may be lost.
    (runs / "seed-0").mkdir(parents=True)
    unfinished = {"benchmark": "fake", "task": "reach", "seed": 0, "finished": False}
    (runs / "seed-0" / "meta.json").write_text(json.dumps(unfinished))
    (runs / "seed-0" / "prompt.md").write_text("the prompt of the interrupted run")
    (runs / "seed-1").mkdir()
    (runs / "seed-1" / "meta.json").write_text('{"benchmark": "fa')
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    command = faea_command("batch", "--benchmark", "fake", "--tasks", "reach", "--seeds", "0", "1", "--parallel", "1")
    done = subprocess.run(
        [*command, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr.count(" ok ") == 2 and " skip " not in done.stderr
    for seed, kept in ((0, json.dumps(unfinished)), (1, '{"benchmark": "fa')):
        (aside,) = runs.glob(f"seed-{seed}.interrupted-*")
        assert re.fullmatch(rf"seed-{seed}\.interrupted-\d{{8}}-\d{{6}}", aside.name)
        assert (aside / "meta.json").read_text() == kept, "what the interrupted run wrote is kept as it was"
        meta = json.loads((runs / f"seed-{seed}" / "meta.json").read_text())
        assert meta["finished"] and meta["success"] and meta["seed"] == seed
    (aside,) = runs.glob("seed-0.interrupted-*")
    assert (aside / "prompt.md").read_text() == "the prompt of the interrupted run"
    assert sorted(p.name.split(".")[0] for p in runs.iterdir()) == ["seed-0", "seed-0", "seed-1", "seed-1"]


def _batch(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    command = faea_command("batch", "--benchmark", "fake", "--parallel", "1", *args)
    return subprocess.run(
        command, capture_output=True, text=True, timeout=300, env=env, stdin=subprocess.DEVNULL, cwd=cwd
    )


def test_a_batch_gets_its_own_folder_and_its_report_counts_only_its_runs(tmp_path: Path):
    stray = tmp_path / "runs" / "fake" / "pick-place" / "seed-0"  # a run `make demo` or another batch left
    stray.mkdir(parents=True)
    (stray / "meta.json").write_text(json.dumps({"benchmark": "fake", "task": "pick-place", "finished": True}))
    done = _batch(tmp_path, "--tasks", "reach", "--seeds", "0")
    assert done.returncode == 0, done.stderr
    (folder,) = (tmp_path / "runs").glob("batch-*")
    assert (
        re.fullmatch(r"batch-\d{8}-\d{6}", folder.name)
        and (folder / "fake" / "reach" / "seed-0" / "meta.json").exists()
    )
    # Into a folder that holds other runs: said, and the report counts only the planned ones.
    mixed = _batch(tmp_path, "--tasks", "reach", "--seeds", "0", "--out", str(tmp_path / "runs"))
    assert mixed.returncode == 0 and "already holds 1 run(s) this batch does not plan" in mixed.stderr, mixed.stderr
    rows = (tmp_path / "runs" / "report" / "runs.csv").read_text().splitlines()
    assert len(rows) == 2 and ",reach," in rows[1], "one planned run: the stray pick-place run is not counted"


def test_a_batchs_failed_runs_are_filmed_by_replay_after_the_run(tmp_path: Path):
    """MetaWorld (80 Hz control) with the scripted agent held to one try of 20 control steps: the run fails,
    runs out of tries (failed, not errored), and its try is filmed by replay after it, every control step
    a frame, slowed to last 2 s (10 fps: 8x slower than real time), said in the file's metadata and in
    meta.json."""
    import_or_skip("metaworld", "MetaWorld is not installed")
    from faea.server.session.recordings import MIN_FPS
    from tests.server.video_probe import probe

    env = {k: v for k, v in os.environ.items() if k not in API_KEY_VARIABLES}
    command = ("batch", "--benchmark", "metaworld", "--tasks", "pick-place-v3", "--agent", "scripted")
    limits = ("--max-episode-steps", "20", "--max-tries", "1", "--out", str(tmp_path))
    done = subprocess.run(faea_command(*command, *limits), capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    run = tmp_path / "metaworld" / "pick-place-v3" / "seed-0"
    meta = json.loads((run / "meta.json").read_text())
    assert not meta["success"] and meta["stop_reason"] == "tries_exhausted: episode limit reached"
    assert meta["audit"]["passed"], "the agent kept to its try limit: no budget overrun"
    (film,) = meta["failure_videos"]
    assert (film["try"], film["video"], film["reproduced"]) == (1, "videos/try-1.mp4", True)
    assert (film["fps"], film["steps_per_s"], film["slowdown"]) == (MIN_FPS, 10.0, 8.0)
    video = probe(run / film["video"])
    assert video["codec"] == "h264" and video["fps"] == 10.0 and video["frames"] == 21, video  # the reset and 20 steps
    assert video["comment"] == "faea: every control step a frame, 80 Hz control at 10 fps: 8x slower than real time"
    report = (tmp_path / "report" / "report.html").read_text()
    assert "videos/try-1.mp4" in report, "the report shows the failed run's film"
