"""The skill library reads the tool results' typed fields, never the sentences beside them, and never the
instruction: the goal's predicates say what to do (`faea.contract.goals`).

No module of `skills/` imports `re`, and none reads the instruction (only `World` keeps it, for the
record): a word test over it (``"push" in world.instruction.split()``) or a regex over any tool result
would be caught here. Reflection reads a failure's typed reason (`faea.skills.lessons`).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).parents[2]
LIBRARY = sorted((ROOT / "skills").glob("*.py"))
AGENT = [ROOT / "launcher" / "scripted.py", *LIBRARY]
KEEPS_THE_INSTRUCTION = ROOT / "skills" / "world.py"


def regex_imports(tree: ast.AST) -> list[int]:
    """Lines that import the `re` module (or anything from it)."""
    lines = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Import) and any(alias.name == "re" for alias in node.names)) or (
            isinstance(node, ast.ImportFrom) and node.module == "re"
        ):
            lines.append(node.lineno)
    return lines


def instruction_reads(tree: ast.AST) -> list[int]:
    """Lines that read an `instruction` (an attribute, a key or a name), other than assigning it."""
    lines = []
    for node in ast.walk(tree):
        named = (isinstance(node, ast.Attribute) and node.attr == "instruction") or (
            isinstance(node, ast.Name) and node.id == "instruction"
        )
        if (named and isinstance(node.ctx, ast.Load)) or (
            isinstance(node, ast.Constant) and node.value == "instruction"
        ):
            lines.append(node.lineno)
    return lines


def test_no_module_of_the_library_uses_a_regex_or_reads_the_instruction():
    offending = []
    for path in AGENT:
        tree = ast.parse(path.read_text())
        offending += [f"{path.relative_to(ROOT)}:{line} imports re" for line in regex_imports(tree)]
        if path != KEEPS_THE_INSTRUCTION:
            offending += [f"{path.relative_to(ROOT)}:{line} reads the instruction" for line in instruction_reads(tree)]
    assert not offending, "plan from the goal's predicates and the typed fields instead:\n" + "\n".join(offending)


def test_the_check_sees_a_word_test_over_the_instruction_and_a_regex():
    planted = ast.parse('import re\npushing = "push" in world.instruction.lower().split()\nre.search("x", "y")')
    assert regex_imports(planted) == [1] and instruction_reads(planted) == [2]
    assert instruction_reads(ast.parse('text = opening["instruction"]')) == [1]
    assert instruction_reads(ast.parse("if 'push' in instruction: pass")) == [1]
    assert not instruction_reads(ast.parse("self.instruction = text"))
