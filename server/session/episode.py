"""The saved episodes: what a try did, enough to run it again.

Two kinds, one validation: ``episode.json`` (format ``faea.episode/2``) is the latest successful
try up to the step where success first held, the episode a success is claimed for (meta.json's
``episode_digest``) and the one `faea export` takes; ``episodes/try-N.json`` (``faea.episode/3``)
is every try, successful or not: its reset, every control step it ran (a step its client cancelled
included, its action marked ``cancelled``), its outcome (`OUTCOMES`), and a digest of the simulator's
whole state after its last call (`faea.server.child.state_digest`), so that a replay can say it ended in
the same state. It is written at the try's reset and after each of its calls, so a server killed
mid-try leaves it up to its last call (outcome ``running``). Older session folders hold
``episodes/try-N.json`` in format 2, for successful tries only; they replay as before.

An episode holds the benchmark, task and seed, the settle steps its reset ran, the conditions the
agent worked under (observation mode, perturbation, safety limits: for the reader), and the actions
as the simulator received them: per motion segment the clipped target, the gripper command, the
orientation when one was commanded, and the number of control steps it held. ``actions_digest``
is a SHA-256 of the actions; meta.json records it, so a replay can say whether the episode it
ran is the one the success was claimed for.

`load_episode` validates a file before anything runs it: a malformed or oversized episode is an
`EpisodeFormatError` with the reason, never a traceback and never an unbounded run.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

from faea.adapters.base import ActionSpec
from faea.adapters.driver import SETTLE_CAP
from faea.contract.errors import FaeaError
from faea.server.files import UnreadableFileError, capped, now, read_json

EPISODE_FORMAT = "faea.episode/2"
TRY_FORMAT = "faea.episode/3"
READABLE_FORMATS = (TRY_FORMAT, EPISODE_FORMAT, "faea.episode/1")
# success: success held at `success_step`; failed: the try ended (a reset, the session's end) without
# it; spoiled: the simulator failed (crash, hang, divergence), and the call that failed is not in the
# actions; running: the try had not ended when the file was last written (a server killed mid-try).
OUTCOMES = ("success", "failed", "spoiled", "running")
# No benchmark here allows more; a limit past this is a malformed (or hostile) file.
MAX_EPISODE_STEPS = 100_000
MAX_EPISODE_BYTES = 64 << 20  # far more than MAX_EPISODE_STEPS one-step actions take as JSON
MAX_SEED = 2**31 - 1  # what reset's seed accepts


class EpisodeFormatError(FaeaError):
    """A file that is not a valid faea episode; the message says what is wrong."""


def actions_digest(actions: list[dict[str, Any]]) -> str:
    canonical = json.dumps(actions, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def episode_record(
    *,
    benchmark: str,
    task: str,
    seed: int,
    try_index: int,
    success_step: int | None,
    spec: ActionSpec,
    settle_steps: int,
    actions: list[dict[str, Any]],
    conditions: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The episode of a successful try: its actions up to the step where success first held.

    `conditions` (the observation mode, perturbation with its seed and try, safety limits) are kept
    for the reader; replay ignores them: they changed what the agent saw, never what the simulator ran.
    """
    kept: list[dict[str, Any]] = []
    remaining = success_step or sum(a["steps"] for a in actions)
    for action in actions:
        if remaining <= 0:
            break
        kept.append({**action, "steps": min(action["steps"], remaining)})
        remaining -= action["steps"]
    return {
        "format": EPISODE_FORMAT,
        "benchmark": benchmark,
        "task": task,
        "seed": seed,
        "try": try_index,
        "steps": success_step,
        "control_hz": spec.control_hz,
        "max_episode_steps": spec.max_episode_steps,
        "settle_steps": settle_steps,
        **(conditions or {}),
        "actions": kept,
        "actions_digest": actions_digest(kept),
        "written_at": now(),
    }


def try_record(
    *,
    benchmark: str,
    task: str,
    spec: ActionSpec,
    try_state: dict[str, Any],
    conditions: dict[str, Any] | None = None,
    digest: str | None = None,
) -> dict[str, Any]:
    """The episode of any try (`TRY_FORMAT`): `try_state` is `faea.server.session.tries.Try.record`'s account
    (`digest`: its actions' `actions_digest`, where the caller keeps it up to date)."""
    actions = try_state["actions"]
    return {
        "format": TRY_FORMAT,
        "benchmark": benchmark,
        "task": task,
        "seed": try_state["seed"],
        "try": try_state["try"],
        "outcome": try_state["outcome"],
        "ended_by": try_state["ended_by"],
        "steps": sum(a["steps"] for a in actions),
        "success_step": try_state["success_step"],
        "final_success": try_state["final_success"],
        "control_hz": spec.control_hz,
        "max_episode_steps": spec.max_episode_steps,
        "settle_steps": try_state["settle_steps"],
        **(conditions or {}),
        "actions": actions,
        "actions_digest": digest if digest is not None else actions_digest(actions),
        "final_state_digest": try_state["state_digest"],
        "state_digest_of": try_state["state_digest_of"],
        "final_state": try_state["final_state"],
        "written_at": now(),
    }


def find_episode(path: Path, try_index: int | None = None) -> Path:
    """The episode file `path` names: itself, or in a session or run folder ``episode.json`` (the latest
    success) or, with `try_index`, ``episodes/try-N.json``; the error lists what there is."""
    path = Path(path)
    if not path.is_dir():
        if try_index is not None:
            raise EpisodeFormatError(f"{path}: --try takes a session or run folder, not an episode file")
        return path
    servers = [path, path / "server"]
    wanted = "episode.json" if try_index is None else f"episodes/try-{try_index}.json"
    found = next((s / wanted for s in servers if (s / wanted).exists() or (s / wanted).is_symlink()), None)
    if found is not None:
        return found  # read_json judges it
    tries = sorted((p for s in servers for p in (s / "episodes").glob("try-*.json")), key=lambda p: _try_number(p.stem))
    listed = ", ".join(p.stem.removeprefix("try-") for p in tries)
    if try_index is None:
        hint = f"; it keeps every try's episode: replay one with --try N (tries: {listed})" if tries else ""
        raise EpisodeFormatError(f"{path}: the folder holds no episode.json (no try succeeded in it){hint}")
    have = f"tries with an episode: {listed}" if tries else "no episodes/ (a session before faea kept every try)"
    raise EpisodeFormatError(f"{path}: no episode of try {try_index}; {have}")


def _try_number(stem: str) -> int:
    digits = stem.removeprefix("try-")
    return int(digits) if digits.isdigit() else 0


def load_episode(path: Path, try_index: int | None = None) -> dict[str, Any]:
    """Read and validate an episode file, or a run or session folder's (`find_episode`)."""
    path = find_episode(path, try_index)
    try:
        episode = read_json(path, MAX_EPISODE_BYTES, "an episode")
    except UnreadableFileError as exc:
        raise EpisodeFormatError(str(exc)) from None
    problems = validate_episode(episode)
    if problems:
        raise EpisodeFormatError(f"{path}: not a valid faea episode: {'; '.join(problems[:5])}")
    return episode


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _numbers(value: Any, count: int) -> bool:
    return isinstance(value, list) and len(value) == count and all(_is_number(v) for v in value)


def validate_episode(episode: Any) -> list[str]:
    """Every problem with an episode's structure (empty when it is valid)."""
    if not isinstance(episode, dict):
        return [f"the top level must be an object, got {type(episode).__name__}"]
    if episode.get("format") not in READABLE_FORMATS:
        return [f"format {capped(str(episode.get('format')), 60)!r}, expected {EPISODE_FORMAT!r}"]
    problems = []
    for key in ("benchmark", "task"):
        if not isinstance(episode.get(key), str) or not episode.get(key):
            problems.append(f"{key!r} must be a non-empty string")
    seed = episode.get("seed")
    if not _integer_in(seed, 0, MAX_SEED):
        problems.append(f"'seed' must be an integer in 0..{MAX_SEED}")
    settle = episode.get("settle_steps", 0)
    if not _integer_in(settle, 0, SETTLE_CAP):
        problems.append(f"'settle_steps' must be an integer in 0..{SETTLE_CAP} (a reset settles in at most that)")
    limit = episode.get("max_episode_steps", MAX_EPISODE_STEPS)
    if not isinstance(limit, int) or isinstance(limit, bool) or not 0 < limit <= MAX_EPISODE_STEPS:
        problems.append(f"'max_episode_steps' must be an integer in 1..{MAX_EPISODE_STEPS}")
        limit = MAX_EPISODE_STEPS
    actions = episode.get("actions")
    if not isinstance(actions, list):
        return [*problems, "'actions' must be a list"]
    if len(actions) > MAX_EPISODE_STEPS:
        return [*problems, f"'actions' holds {len(actions)} entries, more than {MAX_EPISODE_STEPS}"]
    total = 0
    for i, action in enumerate(actions):
        where = f"actions[{i}]"
        if not isinstance(action, dict):
            problems.append(f"{where} must be an object")
            continue
        if not _numbers(action.get("target"), 3):
            problems.append(f"{where}.target must be 3 finite numbers")
        gripper = action.get("gripper")
        if not _is_number(gripper) or not -1.0 <= gripper <= 1.0:
            problems.append(f"{where}.gripper must be a number in [-1, 1]")
        if "orientation" in action and not _numbers(action["orientation"], 3):
            problems.append(f"{where}.orientation must be 3 finite numbers (degrees)")
        steps = action.get("steps")
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
            problems.append(f"{where}.steps must be an integer >= 0")
            continue
        total += steps
    if total > limit:
        problems.append(f"the actions hold {total} control steps, more than the episode limit of {limit}")
    if episode["format"] == TRY_FORMAT:
        return problems + _try_problems(episode, total)
    recorded = episode.get("steps")
    if recorded is not None and (not _integer_in(recorded, 1, MAX_EPISODE_STEPS) or recorded != total):
        problems.append(
            f"'steps' (the step success first held) is {capped(str(recorded), 40)}, but the actions hold {total} "
            "control steps: an episode ends at its success step"
        )
    return problems


def _integer_in(value: Any, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


def _try_problems(episode: dict[str, Any], total: int) -> list[str]:
    """What is wrong with the fields only a try's episode (`TRY_FORMAT`) has."""
    problems = []
    if episode.get("outcome") not in OUTCOMES:
        problems.append(f"'outcome' must be one of {', '.join(OUTCOMES)}")
    if episode.get("steps") != total:
        problems.append(
            f"'steps' is {capped(str(episode.get('steps')), 40)}, but the actions hold {total} control steps"
        )
    success_step = episode.get("success_step")
    if success_step is not None and not _integer_in(success_step, 1, total):
        problems.append(f"'success_step' must be null or an integer in 1..{total} (a step the actions ran)")
    if (episode.get("outcome") == "success") != (success_step is not None):
        problems.append("'outcome' is success exactly when 'success_step' is set")
    digest = episode.get("final_state_digest")
    if not isinstance(digest, str) or len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
        problems.append("'final_state_digest' must be a SHA-256 hex digest (64 characters)")
    if not isinstance(episode.get("final_state"), dict):
        problems.append("'final_state' must be an object (the state after the try's last call)")
    return problems
