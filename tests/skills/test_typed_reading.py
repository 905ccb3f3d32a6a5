"""The scripted agent reads the tool results' typed fields, never the sentences beside them.

No regular expression in it may read what a tool returned (the action space, the goal, the geometry,
notes): those carry numbers as fields (`faea.contract`). Its only regular expressions read the task's
instruction and the state's names; reflection reads a failure's typed reason (`faea.skills.lessons`).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[2]
AGENT = [ROOT / "launcher" / "scripted.py", *sorted((ROOT / "skills").glob("*.py"))]
PROSE = {"action", "goal", "geometry", "notes", "frame", "success", "success_text", "opening", "scene", "closing_axis"}


def _regex_calls(tree: ast.AST) -> list[ast.Call]:
    calls = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            owner = node.func.value
            if isinstance(owner, ast.Name) and owner.id == "re":
                calls.append(node)
            elif node.func.attr in ("search", "match", "fullmatch", "findall", "finditer", "sub"):
                calls.append(node)  # a compiled pattern's methods
    return calls


def _names(node: ast.AST) -> set[str]:
    found = set()
    for part in ast.walk(node):
        if isinstance(part, ast.Name):
            found.add(part.id)
        elif isinstance(part, ast.Attribute):
            found.add(part.attr)
        elif isinstance(part, ast.Constant) and isinstance(part.value, str):
            found.add(part.value)
    return found


def test_no_regex_reads_tool_result_prose():
    offending = []
    for path in AGENT:
        tree = ast.parse(path.read_text())
        for call in _regex_calls(tree):
            read = set().union(*(_names(arg) for arg in call.args)) & PROSE
            if read:
                offending.append(f"{path.relative_to(ROOT)}:{call.lineno} reads {sorted(read)} with a regex")
    assert not offending, "read the typed field instead (faea.contract):\n" + "\n".join(offending)


def test_the_check_sees_a_regex_over_the_action_space():
    planted = ast.parse('import re\nre.search(r"base at (\\\\S+)", str(world.action.get("frame")))')
    assert _regex_calls(planted) and _names(planted.body[1].value.args[1]) & PROSE
