"""The saved episode (``episode.json``): what a successful try did, enough to run it again.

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
READABLE_FORMATS = (EPISODE_FORMAT, "faea.episode/1")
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


def load_episode(path: Path) -> dict[str, Any]:
    """Read and validate an episode file (or a run folder holding ``episode.json``)."""
    path = Path(path)
    if path.is_dir():
        candidates = [path / "episode.json", path / "server" / "episode.json"]
        found = next((c for c in candidates if c.exists() or c.is_symlink()), None)  # read_json judges it
        if found is None:
            raise EpisodeFormatError(f"{path}: the folder holds no episode.json (no try succeeded in it?)")
        path = found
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
    recorded = episode.get("steps")
    if recorded is not None and (not _integer_in(recorded, 1, MAX_EPISODE_STEPS) or recorded != total):
        problems.append(
            f"'steps' (the step success first held) is {capped(str(recorded), 40)}, but the actions hold {total} "
            "control steps: an episode ends at its success step"
        )
    return problems


def _integer_in(value: Any, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
