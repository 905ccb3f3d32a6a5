"""A session's folder on disk, made at its first `reset`: a client that never starts a try leaves nothing.

Until then the calls it makes (refused ones: every tool but reset needs a try) are kept in memory,
at most `EARLY_CALLS_KEPT` of them, and written to ``tool_calls.jsonl`` first when the folder is
made; a simulator started before that (a stdio server's prewarm) writes its output to a temporary
file, which becomes the start of ``worker.log``. So a health check (``claude mcp list``), a port
scan or a client that takes session tokens and never resets costs no folder.

Every try's episode (``episodes/try-N.json``, `faea.server.session.episode.try_record`) is written at its
reset and after each of its calls; a successful try's also becomes ``episode.json`` (up to its
success, `faea.server.session.episode.episode_record`). meta.json lists the tries (`SessionFolder.tries`).

What the folder holds, each written as it happens:

* ``meta.json``: the running summary (success, tries, steps, tool calls; the observation mode,
  perturbation and safety limits it ran under, and the safety supervisor's violations), rewritten
  after every call;
* ``episode.json``: the actions of the latest successful try, up to its success;
* ``episodes/try-N.json``: every try, successful or not, as it goes;
* ``videos/try-N-tK.mp4``: recordings of try N from control step K (``-2``, ``-3``... when repeated);
* ``tool_calls.jsonl``: one line per tool call (`faea.server.session.calllog.CallLog`);
* ``worker.log``: what the simulator printed (LIBERO and robosuite are chatty).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faea.adapters.base import ActionSpec
from faea.server.atomic import settle_replaced, write_text
from faea.server.files import json_fields, write_json
from faea.server.session.calllog import CallLog
from faea.server.session.episode import episode_record, try_record
from faea.server.session.tries import Try
from faea.server.session.try_file import episode_text

EARLY_CALLS_KEPT = 100


@dataclass(frozen=True)
class TryContext:
    """What a try's episodes say besides the try itself: where it ran and under which conditions
    (`ServerConfig.conditions`; a perturbation's is told which try it perturbed)."""

    benchmark: str
    task: str
    spec: ActionSpec
    conditions: dict[str, Any]

    def of_try(self, index: int) -> dict[str, Any]:
        conditions = dict(self.conditions)
        if "perturbation" in conditions:
            conditions["perturbation"] = {**conditions["perturbation"], "try": index}
        return conditions


def success_episode(current: Try, context: TryContext) -> dict[str, Any]:
    """``episode.json`` of a try whose success just held: its actions up to that step."""
    return episode_record(
        benchmark=context.benchmark,
        task=context.task,
        spec=context.spec,
        seed=current.seed,
        try_index=current.index,
        success_step=current.success_step,
        settle_steps=current.settle_steps,
        actions=current.actions,
        conditions=context.of_try(current.index),
    )


class SessionFolder:
    def __init__(self, path: Path, session_id: str) -> None:
        self.path = path
        self.calls = CallLog(path / "tool_calls.jsonl", session_id, keep_until_opened=EARLY_CALLS_KEPT)
        self._early_log: Path | None = None  # a simulator's output before the folder existed
        self._first_success: dict[str, Any] | None = None
        self._episode_digest: str | None = None  # of episode.json as it is on disk: the latest success
        self._tries: dict[int, dict[str, Any]] = {}  # meta.json's account of each try, by number

    @property
    def exists(self) -> bool:
        return self.calls.opened

    def create(self) -> None:
        """Make the folder (idempotent): the calls so far, the worker's early output, then as they come."""
        if self.exists:
            return
        self.path.mkdir(parents=True, exist_ok=True)
        with self.worker_log.open("ab") as sink:
            if self._early_log is not None:
                with contextlib.suppress(OSError), self._early_log.open("rb") as early:
                    shutil.copyfileobj(early, sink)
                # The worker keeps writing to it until the next Reset names worker.log: it is idle
                # until then, so nothing is lost by removing the name now.
                with contextlib.suppress(OSError):
                    self._early_log.unlink()
                self._early_log = None
        self.calls.open()

    @property
    def worker_log(self) -> Path:
        return self.path / "worker.log"

    def worker_log_path(self) -> str:
        """Where a simulator started now writes its output: worker.log, or a temporary file until the
        folder exists (`create` copies it over; the next `Reset` points the worker at worker.log)."""
        if self.exists:
            return str(self.worker_log)
        if self._early_log is None:
            fd, name = tempfile.mkstemp(prefix="faea-worker-", suffix=".log")
            os.close(fd)
            self._early_log = Path(name)
        return str(self._early_log)

    def save_try(self, current: Try, context: TryContext, succeeded: bool = False) -> None:
        """The try's episode as it stands (``episodes/try-N.json``); `succeeded`: its success first held in
        the call that just ended, so it becomes ``episode.json`` too."""
        episode = try_record(
            benchmark=context.benchmark,
            task=context.task,
            spec=context.spec,
            try_state=current.record(),
            conditions=context.of_try(current.index),
            digest=current.encoded.digest,
        )
        relative = f"episodes/try-{current.index}.json"
        self.create()
        write_text(self.path / relative, episode_text(episode, current.encoded), free_replaced_later=True)
        keys = ("try", "task", "seed", "outcome", "steps", "success_step", "actions_digest")
        self._tries[current.index] = {key: episode[key] for key in keys} | {"episode": relative}
        if succeeded:
            self.save_episode(success_episode(current, context))

    @property
    def tries(self) -> list[dict[str, Any]]:
        """meta.json's ``tries``: each try's number, task, seed, outcome, steps, success step, episode and
        the digest of its actions."""
        return [self._tries[n] for n in sorted(self._tries)]

    def save_episode(self, episode: dict[str, Any]) -> None:
        """A successful try's episode up to its success: ``episode.json`` (the latest success)."""
        self.write("episode.json", episode)
        self._episode_digest = episode["actions_digest"]
        if self._first_success is None:
            self._first_success = {"try": episode["try"], "seed": episode["seed"], "steps": episode["steps"]}

    def success_fields(self, seed: int) -> dict[str, Any]:
        """meta.json's account of success: the first successful try, and the latest episode's digest."""
        first = self._first_success
        return {
            "success": first is not None,
            "tries_to_success": first["try"] if first else None,
            "steps": first["steps"] if first else None,
            "seed": first["seed"] if first else seed,
            "episode": "episode.json" if first else None,
            "episode_digest": self._episode_digest,
        }

    def write_meta(self, meta: dict[str, Any]) -> None:
        if self.exists:
            write_text(self.path / "meta.json", json_fields(meta), free_replaced_later=True)

    def write(self, relative: str, payload: Any, indent: int | None = 2) -> None:
        """A JSON file in the folder, written atomically (the folder is made if need be)."""
        self.create()
        write_json(self.path / relative, payload, indent=indent)

    def close(self) -> None:
        self.calls.close()
        settle_replaced()  # no replaced version is left beside the files once the session has ended
        if self._early_log is not None:  # the folder was never made
            with contextlib.suppress(OSError):
                self._early_log.unlink()
