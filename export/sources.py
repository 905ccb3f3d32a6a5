"""Which runs may become training data: successful, replay-verified, untampered episodes.

`faea export` takes run folders (`faea run`, `faea batch`), session folders (`faea serve`, `faea
solve`, `faea debug`: the server's own, without a launcher around it) and folders holding either.
A run folder qualifies when its meta.json says the run finished and succeeded (the server saw
success *and* `faea replay` reproduced it); a session folder when its server recorded a success.
Either way its episode.json must be a valid episode whose actions hash to the ``episode_digest``
meta.json claims success for. Every other folder is refused with its reason. The trace that
follows re-runs the episode in a fresh simulator and refuses it unless success reproduces: for a
session folder, that is the replay that verifies it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from faea.contract.errors import FaeaError
from faea.server.files import RefusedFileError, UnreadableFileError, read_json_object
from faea.server.session.episode import EpisodeFormatError, actions_digest, load_episode


class NoRunsError(FaeaError):
    """The paths given hold no run folders."""


@dataclass(frozen=True)
class Candidate:
    folder: Path
    meta: dict[str, Any] = field(default_factory=dict)
    episode: dict[str, Any] | None = None
    refusal: str | None = None  # why it cannot be exported; None: it qualifies
    failed_try: int | None = None  # a failed try's episode (`faea export --include-failures`), flagged so

    @property
    def label(self) -> str:
        return str(self.folder) if self.failed_try is None else f"{self.folder} (try {self.failed_try})"

    @property
    def outcome(self) -> str:
        """What the dataset says of the episode: ``success``, or how the try ended (``failed``, ...)."""
        return "success" if self.failed_try is None or self.episode is None else str(self.episode["outcome"])


def find_runs(paths: list[Path]) -> list[Path]:
    """Run folders (holding meta.json) in or under `paths`, in order, without the servers' own folders."""
    runs: list[Path] = []
    for path in paths:
        path = Path(path)
        if not path.exists():
            raise NoRunsError(f"{path}: no such file or folder; give run folders or batch folders")
        if (path / "meta.json").is_file():
            runs.append(path)
            continue
        metas = sorted(path.rglob("meta.json"))
        # A run keeps its server's session folder (with a meta.json of its own) inside it.
        runs += [m.parent for m in metas if not (m.parent.parent / "meta.json").is_file()]
    if not runs:
        raise NoRunsError(f"no run folders (with a meta.json) in {', '.join(map(str, paths))}")
    return list(dict.fromkeys(runs))


def _read_meta(folder: Path) -> dict[str, Any] | str:
    try:
        return read_json_object(folder / "meta.json")
    except RefusedFileError:
        raise
    except UnreadableFileError as exc:
        return f"meta.json cannot be read ({exc})"


def qualify(folder: Path) -> Candidate:
    """The run, with its episode if it may be exported, or the reason it may not."""
    meta = _read_meta(folder)
    if isinstance(meta, str):
        return Candidate(folder, refusal=meta)

    def refuse(reason: str) -> Candidate:
        return Candidate(folder, meta, refusal=reason)

    reason = _session_refusal(meta) if is_session(meta) else _run_refusal(meta)
    if reason is not None:
        return refuse(reason)
    try:
        episode = load_episode(folder / "episode.json")
    except EpisodeFormatError as exc:
        return refuse(str(exc))
    digest = actions_digest(episode["actions"])
    if digest != meta.get("episode_digest"):
        return refuse("episode.json's actions differ from the ones meta.json claims success for (digest mismatch)")
    if episode.get("actions_digest") not in (None, digest):
        return refuse("episode.json's actions do not match its own actions_digest (edited after it was written)")
    for key in ("benchmark", "task", "seed"):
        if key in meta and meta[key] != episode[key]:
            return refuse(f"episode.json's {key} ({episode[key]!r}) differs from meta.json's ({meta[key]!r})")
    return Candidate(folder, meta, episode)


def failed_tries(folder: Path) -> list[Candidate]:
    """A run's or session's tries that did not succeed, each with its episode (``episodes/try-N.json``) if
    it may be exported: valid, untampered (its actions hash to what meta.json records for the try), and
    over (a try still running when the server stopped is left out, with the reason)."""
    meta = _read_meta(folder)
    server = folder / "server" if (folder / "server" / "meta.json").is_file() else folder
    server_meta = _read_meta(server) if server != folder else meta
    if isinstance(meta, str) or isinstance(server_meta, str):
        return []  # the run itself is refused with the reason (`qualify`)
    found = []
    for entry in server_meta.get("tries") or []:
        if not isinstance(entry, dict) or entry.get("outcome") == "success" or not isinstance(entry.get("try"), int):
            continue
        number = entry["try"]

        def refuse(reason: str, number: int = number) -> Candidate:
            return Candidate(folder, meta, refusal=reason, failed_try=number)

        if entry.get("outcome") == "running":
            found.append(refuse(f"try {number} had not ended when its server stopped (outcome running)"))
            continue
        try:
            episode = load_episode(server, number)
        except EpisodeFormatError as exc:
            found.append(refuse(str(exc)))
            continue
        if not episode["steps"]:
            found.append(refuse(f"try {number} ran no control step: there is nothing in it to learn from"))
            continue
        digest = actions_digest(episode["actions"])
        if digest != entry.get("actions_digest") or episode.get("actions_digest") not in (None, digest):
            found.append(refuse(f"try {number}'s episode differs from what meta.json records for it (edited?)"))
            continue
        found.append(Candidate(folder, meta, episode, failed_try=number))
    return found


def is_session(meta: dict[str, Any]) -> bool:
    """A server's own session folder (`faea serve`, `solve`, `debug`), not a launcher's run folder."""
    return "num_tries" in meta and "finished" not in meta


def _session_refusal(meta: dict[str, Any]) -> str | None:
    if not meta.get("success"):
        tries = meta.get("num_tries")
        return (
            f"no try of this session succeeded ({tries} {'try' if tries == 1 else 'tries'}; meta.json success: false)"
        )
    return None


def _run_refusal(meta: dict[str, Any]) -> str | None:
    if not meta.get("finished"):
        return f"the run did not finish (stop_reason: {meta.get('stop_reason', 'none recorded')})"
    if not meta.get("server_success"):
        return f"the task was not solved (stop_reason: {meta.get('stop_reason')})"
    if not meta.get("replay_success"):
        return "the success was not confirmed by replay (replay_success is not true)"
    if not meta.get("success"):
        return "meta.json does not record success"
    return None
