"""Re-run a saved episode in a fresh simulator and say whether it reproduces.

This is the independent check of any success claim: it uses only the episode and the
benchmark, none of the session that produced it. An episode of a successful try up to its success
(``episode.json``) reproduces when success first holds at its recorded step; any try's episode
(``episodes/try-N.json``, `faea.server.session.episode.TRY_FORMAT`) when, besides, its success (or its
absence) repeats and the replay ends in the same simulator state (the same digest,
`faea.server.child.state_digest`); a different end names the state fields that differ. The simulator runs in its own worker process,
as in a session, through the same reset-and-settle and segment code; the run is bounded by the
episode's own limit (`faea.server.session.episode` refuses a file that exceeds it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from faea.adapters.driver import Segment
from faea.contract.errors import FaeaError
from faea.server import protocol
from faea.server.files import RefusedFileError, UnreadableFileError, capped, read_json_object
from faea.server.session.episode import TRY_FORMAT, EpisodeFormatError, actions_digest
from faea.server.session.recordings import Playback, playback
from faea.server.worker.handle import Worker
from faea.server.worker.pool import COLD, WorkerSource


class UnknownCameraError(FaeaError):
    """`--camera` names no camera of the episode's benchmark; the message lists the valid ones."""


VIDEO_SIZE = (480, 480)
START_TIMEOUT_S = 300.0
# A replay is one worker call; this much per control step, on top of a minute, is generous on any
# simulator here (LIBERO with a filmed 480x480 camera costs about 0.05 s a step).
SECONDS_PER_STEP = 0.5


def segments(episode: dict[str, Any]) -> tuple[Segment, ...]:
    """The episode's actions as segments that run exactly their recorded number of steps."""
    return tuple(
        Segment(
            target=tuple(float(v) for v in action["target"]),  # type: ignore[arg-type]
            gripper=float(action["gripper"]),
            max_steps=int(action["steps"]),
            orientation=tuple(float(v) for v in action["orientation"]) if "orientation" in action else None,  # type: ignore[arg-type]
        )
        for action in episode["actions"]
        if int(action["steps"]) > 0
    )


async def replay(
    episode: dict[str, Any],
    video: Path | None = None,
    camera: str | None = None,
    size: tuple[int, int] = VIDEO_SIZE,
    claimed_digest: str | None = None,
    workers: WorkerSource = COLD,
) -> dict[str, Any]:
    """Run the episode's actions control step by control step; report where success first held.

    With `video`, the replay is filmed (H.264) from `camera` (default: the adapter's first).
    `claimed_digest` (meta.json's ``episode_digest``) is compared with the episode's actions.
    `workers`: a fresh process by default; a batch passes its warm pool, whose simulator starts the
    replay from a reset proven equal to a new one (`faea.server.worker.pool`).
    """
    run = segments(episode)
    total = sum(s.max_steps for s in run)
    start = protocol.Start(episode["benchmark"], episode["task"], episode.get("max_episode_steps"))
    worker = await workers.acquire(start, START_TIMEOUT_S)
    try:
        reset: protocol.ResetReply = await worker.call(protocol.Reset(int(episode["seed"])), timeout=START_TIMEOUT_S)
        filmed = None if video is None else await _start_filming(worker, episode, video, camera, size)
        result: protocol.ReplayReply = await worker.call(protocol.Replay(run), timeout=60.0 + SECONDS_PER_STEP * total)
        if video is not None:
            await worker.call(protocol.StopRecording(), timeout=START_TIMEOUT_S)
    finally:
        await workers.release(worker)
    report = _report(episode, reset, result, claimed_digest)
    if filmed is not None:
        report["video"] = str(video)
        report["camera"], report["playback"] = filmed[0], filmed[1].describe()
    return report


async def _start_filming(
    worker: Worker, episode: dict[str, Any], video: Path, camera: str | None, size: tuple[int, int]
) -> tuple[str, Playback]:
    """Film the replay into `video` from `camera` (default: the adapter's first), every control step a
    frame (`faea.server.session.recordings.playback`); returns the camera and how the video plays."""
    assert worker.info is not None
    if camera is not None and camera not in worker.info.cameras:
        raise UnknownCameraError(
            f"unknown camera {capped(camera)!r} for {episode['benchmark']}/{episode['task']}; "
            f"valid cameras: {', '.join(worker.info.cameras)}"
        )
    camera = camera or worker.info.cameras[0]
    pace = playback(worker.info.action_spec.control_hz, sum(int(a["steps"]) for a in episode["actions"]))
    request = protocol.StartRecording(str(video), camera, *size, pace.every, pace.fps, 10**6, note=pace.note())
    await worker.call(request, timeout=START_TIMEOUT_S)
    return camera, pace


def _report(
    episode: dict[str, Any], reset: protocol.ResetReply, result: protocol.ReplayReply, claimed_digest: str | None
) -> dict[str, Any]:
    digest = actions_digest(episode["actions"])
    whole_try = episode["format"] == TRY_FORMAT
    report: dict[str, Any] = {
        "benchmark": episode["benchmark"],
        "task": episode["task"],
        "seed": episode["seed"],
        **({"try": episode["try"], "outcome": episode["outcome"]} if whole_try else {}),
        "steps": result.steps,
        "success": result.success_step is not None,
        "success_step": result.success_step,
        "recorded_success_step": episode.get("success_step" if whole_try else "steps"),
        "final_success": result.final_success,
        "settle_steps": reset.settle_steps,
        "actions_digest": digest,
    }
    if "settle_steps" in episode:
        report["settle_steps_match"] = reset.settle_steps == episode["settle_steps"]
    if episode.get("actions_digest") is not None:
        report["actions_digest_match"] = episode["actions_digest"] == digest
    if claimed_digest is not None:
        report["matches_claim"] = claimed_digest == digest
    if whole_try:
        report["final_state_match"] = result.state_digest == episode["final_state_digest"]
        report["state_digest"] = result.state_digest
        if not report["final_state_match"]:
            report["state_differences"] = state_differences(episode["final_state"], result.state)
    report["differences"] = differences(report)
    # A try's episode reproduces its own outcome, a failure too; an episode up to a success, that success.
    report["reproduced"] = (whole_try or report["success"]) and not report["differences"]
    return report


def state_differences(recorded: dict[str, Any], replayed: dict[str, Any], limit: int = 8) -> list[str]:
    """The state fields in which the replay's end differs from the try's, largest first, in words."""
    found: list[tuple[float, str]] = []
    for name in sorted(set(recorded) & set(replayed)):
        a, b = recorded[name], replayed[name]
        try:
            gap = float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))))
        except (TypeError, ValueError):  # names, lists of different lengths: compare as they are
            if a != b:
                found.append((math.inf, f"{name}: {capped(str(a), 60)} recorded, {capped(str(b), 60)} replayed"))
            continue
        if gap > 0:
            found.append((gap, f"{name} differs by {gap:.4g}"))
    found.sort(key=lambda item: -item[0])
    return [text for _, text in found[:limit]] or ["the state fields agree; the simulator's full state does not"]


def differences(report: dict[str, Any]) -> list[str]:
    """What a replay did otherwise than the episode records (empty: it reproduced exactly)."""
    found = []
    if report.get("outcome") is not None and report["success"] != (report["recorded_success_step"] is not None):
        found.append(
            f"success held at step {report['success_step']} in the replay; the try never succeeded"
            if report["success"]
            else "success never held in the replay; the try succeeded"
        )
    recorded = report.get("recorded_success_step")
    if report["success"] and recorded is not None and report["success_step"] != recorded:
        found.append(f"success first held at step {report['success_step']}, the episode records step {recorded}")
    if report.get("settle_steps_match") is False:
        found.append(f"the reset settled in {report['settle_steps']} steps, not the episode's recorded number")
    if report.get("matches_claim") is False:
        claim = "records for this try" if "try" in report else "claims success for"
        found.append(f"the episode's actions differ from the ones meta.json {claim}")
    if report.get("actions_digest_match") is False:
        found.append("the episode's actions do not match its own actions_digest (edited after it was written)")
    if report.get("final_state_match") is False:
        found.append("the replay ended in another state than the try: " + "; ".join(report["state_differences"]))
    return found


def claimed_digest_near(episode_path: Path, episode: dict[str, Any] | None = None) -> str | None:
    """What the session's meta.json records for an episode's actions, if it is there: ``episode_digest``
    beside ``episode.json``; for a try's episode (``episodes/try-N.json``), that try's ``actions_digest``."""
    episode_path = Path(episode_path)
    whole_try = episode is not None and episode.get("format") == TRY_FORMAT
    meta = (episode_path.parent.parent if whole_try else episode_path.parent) / "meta.json"
    if not meta.exists():
        return None
    try:
        recorded = read_json_object(meta)
    except RefusedFileError:
        raise
    except UnreadableFileError as exc:
        raise EpisodeFormatError(f"the meta.json beside the episode cannot be read: {exc}") from None
    if whole_try:
        assert episode is not None
        tries = recorded.get("tries") if isinstance(recorded.get("tries"), list) else []
        entry = next((t for t in tries if isinstance(t, dict) and t.get("try") == episode["try"]), {})
        value = entry.get("actions_digest")
    else:
        value = recorded.get("episode_digest")
    return value if isinstance(value, str) else None
