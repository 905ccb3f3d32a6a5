"""docs/tools.md's reference of each tool's result, generated from the models (`python -m faea.contract.reference`).

The section between ``<!-- contract:begin -->`` and ``<!-- contract:end -->`` in docs/tools.md is this
module's output; tests/contract/test_reference.py checks that the two agree.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from faea.contract.action import ActionSpace
from faea.contract.goals import Predicate
from faea.contract.results import (
    CancelledCall,
    Goal,
    Observation,
    RecordResult,
    ResetResult,
    SegmentSummary,
    StepResult,
    SuccessResult,
    Thresholds,
)
from faea.contract.skills import SkillResult

BEGIN, END = "<!-- contract:begin -->", "<!-- contract:end -->"
SECTIONS: list[tuple[str, type[BaseModel]]] = [
    ("reset", ResetResult),
    ("reset: `action`", ActionSpace),
    ("reset: `goal`", Goal),
    ("reset: `goal.thresholds`", Thresholds),
    ("get_obs", Observation),
    ("step", StepResult),
    ("step: `segments[]`", SegmentSummary),
    ("check_success", SuccessResult),
    ("record", RecordResult),
    ("`cancelled_calls[]` (any result)", CancelledCall),
    ("reset: `goal.predicates[]`", Predicate),
    (
        "skill tools (`--tools skills`): pick, place, push, insert, upright, reach, wipe, open, close, turn_on, "
        "turn_off, press",
        SkillResult,
    ),
]


def _type(schema: dict[str, Any]) -> str:
    if "anyOf" in schema:
        return " or ".join(_type(s) for s in schema["anyOf"] if s.get("type") != "null")
    if "$ref" in schema:
        return schema["$ref"].rsplit("/", 1)[-1]
    if schema.get("type") == "array":
        items = schema.get("prefixItems") or [schema.get("items", {})]
        return f"[{', '.join(_type(i) for i in items)}]" if "prefixItems" in schema else f"list of {_type(items[0])}"
    if "enum" in schema or "const" in schema:
        return " | ".join(repr(v) for v in schema.get("enum", [schema.get("const")]))
    return str(schema.get("type", "object"))


def table(model: type[BaseModel]) -> list[str]:
    schema = model.model_json_schema(mode="serialization")
    required = set(schema.get("required", []))
    lines = ["| field | type | |", "| --- | --- | --- |"]
    for name, field in schema.get("properties", {}).items():
        description = (field.get("description") or "").replace("|", "\\|")
        shown = f"`{name}`" + ("" if name in required else " (optional)")
        lines.append(f"| {shown} | {_type(field)} | {description} |")
    if schema.get("additionalProperties", True) is not False and model.model_config.get("extra") == "allow":
        lines.append("| *(the state's fields)* | | positions `*_pos` (m), rotations `*_rpy` (deg), gripper readings |")
    return lines


def reference() -> str:
    out = [
        "Each tool declares its result's JSON schema (`outputSchema`) and returns it as `structuredContent`, and the",
        "same JSON, compact, as its text (hosts read one or the other). Generated from `faea.contract`:",
        "",
    ]
    for title, model in SECTIONS:
        out += [f"#### {title}", "", *table(model), ""]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    print(reference(), end="")
