"""A running try's episode file (``episodes/try-N.json``), rewritten after every call of the try.

Actions are only ever appended to a try, so each is encoded once, as it comes (`EncodedActions`):
encoding the whole list after every call made a call cost more the longer its try ran (5.8 ms a call
at 500 actions, against 0.5 ms; `bench/episode_cost.py`). The file is the same, byte for byte, as
`faea.server.files.write_json` makes of the whole episode (tested).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from faea.server.files import jsonable


class EncodedActions:
    """A try's actions as its episode file holds them (`text`, ``json.dumps(actions)``) and their
    `digest` (`faea.server.session.episode.actions_digest`), each action encoded once."""

    def __init__(self) -> None:
        self._parts: list[str] = []
        self._canonical = hashlib.sha256(b"[")

    def extend(self, actions: list[dict[str, Any]]) -> None:
        """Take in the actions past those already encoded (`actions` is the whole list so far)."""
        for action in actions[len(self._parts) :]:
            plain = jsonable(action)
            canonical = json.dumps(plain, sort_keys=True, separators=(",", ":"))
            self._canonical.update((b"," if self._parts else b"") + canonical.encode())
            self._parts.append(json.dumps(plain))

    @property
    def text(self) -> str:
        return "[" + ", ".join(self._parts) + "]"

    @property
    def digest(self) -> str:
        canonical = self._canonical.copy()
        canonical.update(b"]")
        return canonical.hexdigest()


_ACTIONS_SLOT = "\x00actions\x00"  # where `episode_text` puts the encoded actions


def episode_text(episode: dict[str, Any], encoded: EncodedActions) -> str:
    """`episode` as `faea.server.files.write_json` writes it (no indent), its actions from `encoded`."""
    text = json.dumps(jsonable({**episode, "actions": _ACTIONS_SLOT}))
    return text.replace(f'"actions": {json.dumps(_ACTIONS_SLOT)}', f'"actions": {encoded.text}', 1) + "\n"
