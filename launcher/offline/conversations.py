"""One fake model API for many runs (a batch): a policy per conversation, for the task its prompt names.

A conversation starts with a request that holds no tool result yet; its prompt says which task it is
(``(<benchmark> task `<id>`)``, prompts/_core.md), and `EachConversation` makes that task's policy and
sends it the conversation's requests. Runs one at a time (``faea batch --parallel 1``): a request
belongs to the conversation that started last.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from faea.launcher.offline.messages import ScriptedModel

_TASK = re.compile(r"\((\w+) task `([^`]+)`\)")


def _texts(messages: list[dict[str, Any]]) -> str:
    found = []
    for message in messages:
        content = message.get("content")
        if isinstance(content, str):
            found.append(content)
        else:
            found += [b.get("text", "") for b in content or [] if b.get("type") == "text"]
    return "\n".join(found)


def _has_tool_result(messages: list[dict[str, Any]]) -> bool:
    return any(
        isinstance(m.get("content"), list) and any(b.get("type") == "tool_result" for b in m["content"])
        for m in messages
    )


class EachConversation:
    scenario = "solve"

    def __init__(self, policy: Callable[[str, str], ScriptedModel] = ScriptedModel) -> None:
        self.policy = policy
        self.conversations: list[tuple[str, str, ScriptedModel]] = []

    def reply(self, body: dict[str, Any]) -> tuple[list[dict[str, Any]], str]:
        if not self.conversations or not _has_tool_result(body["messages"]):
            found = _TASK.search(_texts(body["messages"]))
            assert found, "the prompt names its task"
            benchmark, task = found.groups()
            self.conversations.append((benchmark, task, self.policy(benchmark, task)))
        return self.conversations[-1][2].reply(body)
