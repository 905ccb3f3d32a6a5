"""A session's account on disk: each tool call logged, each try's episode saved as it goes, and meta.json
rewritten from the session after every call (`faea.server.session.folder` says what lands where)."""

from __future__ import annotations

from typing import Any

from faea.server.files import now
from faea.server.session.folder import SessionFolder, TryContext
from faea.server.session.stepping import SafetyTally
from faea.server.session.tries import Try


class Ledger:
    """The files of `session` (a `faea.server.session.session.SimSession`), in `folder`."""

    def __init__(self, session: Any, folder: SessionFolder) -> None:
        self.session = session
        self.folder = folder
        self.safety = SafetyTally(session.config.safety)  # the supervisor's violations, for meta.json
        self.started_at = now()

    def record_call(
        self, tool: str, arguments: dict[str, Any], result: str | None, duration_s: float, error: str | None
    ) -> None:
        """One tool call in ``tool_calls.jsonl`` (with the operator notes it delivered), then meta.json."""
        call = self.session.call
        notes = call.delivered if not call.interrupted else []
        self.folder.calls.write(tool, arguments, result, duration_s, error, cancelled=call.interrupted, notes=notes)
        call.ended(tool, completed=error is None and "stopped_by" not in call.summary)
        self.write_meta()

    def save_try(self, current: Try, succeeded: bool = False) -> None:
        """The try's episode as it stands, after each of its calls (`SessionFolder.save_try`)."""
        session = self.session
        spec = session.info.action_spec
        context = TryContext(session.config.benchmark, session.task_id, spec, session.config.conditions())
        self.folder.save_try(current, context, succeeded)

    def end_try(self, ended_by: str) -> None:
        """The running try is over (a reset, a task switch, the session's end): its episode says so."""
        current = self.session.current_or_none
        if current is not None and current.ended_by is None:
            current.ended_by = ended_by
            self.save_try(current)

    def write_meta(self) -> None:
        session, config = self.session, self.session.config
        info = session.simulator.info
        current = session.current_or_none
        self.folder.write_meta(
            {
                "benchmark": config.benchmark,
                "task": session.task_id,
                "agent": config.agent,
                **self.folder.success_fields(current.seed if current else config.seed),
                "num_tries": session.tries,
                "tries": self.folder.tries,
                "max_episode_steps": info.action_spec.max_episode_steps if info else config.max_episode_steps,
                **session.videos.listed(),
                "tool_calls": self.folder.calls.count,
                "simulator_crashes": session.simulator.crashes,
                "operator_notes": session.call.notes_delivered,
                **config.conditions(),
                "safety_violations": self.safety.total,
                "safety": self.safety.meta(),
                "started_at": self.started_at,
                "updated_at": now(),
            },
        )
