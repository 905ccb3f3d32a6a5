"""Tool arguments that read like the rest of our errors: unknown names refused, limits spelled out.

The SDK validates arguments against each tool's pydantic model, but it ignores names the model
does not know (so ``step(..., orientation=...)`` on an older server would silently do nothing)
and words its refusals as pydantic does, with a documentation URL; and it coerces (``"5"`` and
``true`` are taken as 5 and 1 where a number is due). `StrictServer` closes all three: every tool's
schema says ``additionalProperties: false`` and an unknown argument is refused with the valid ones
listed; every argument must have its schema's JSON type (`type_problems`: no string or boolean as a
number, no number as a boolean or a string); a schema violation names the argument, what was wrong,
what is valid and what to call next. A list or object sent as a JSON string (as some hosts do) is
read as that JSON, then checked the same way.
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable
from typing import Any

from mcp.server.mcpserver import MCPServer
from mcp.server.mcpserver.exceptions import ToolError, UnexpectedToolError
from pydantic import ValidationError

from faea.server.files import capped

RefusalHook = Callable[[str, dict[str, Any], str, Any], Awaitable[None]]


class StrictServer(MCPServer[Any]):
    """An `MCPServer` whose tools refuse unknown arguments and explain invalid ones.

    `on_refusal(tool, arguments, message, context)`, when set, hears of every call refused
    before its tool ran (so the session's log and call count include them).
    """

    on_refusal: RefusalHook | None = None

    def seal_schemas(self) -> None:
        """Mark every registered tool's input schema closed, and give each optional argument its own type
        (call after registering the tools)."""
        for tool in self._tool_manager.list_tools():
            for schema in (tool.parameters, *tool.parameters.get("$defs", {}).values()):
                schema["additionalProperties"] = False
                for name, prop in schema.get("properties", {}).items():
                    schema["properties"][name] = plain_optional(prop)

    async def call_tool(self, name: str, arguments: dict[str, Any], context: Any = None) -> Any:
        tool = self._tool_manager.get_tool(name)
        if tool is not None:
            valid = list(tool.parameters.get("properties", {}))
            unknown = [key for key in arguments if key not in valid]
            if unknown:
                names = ", ".join(repr(capped(key, 60)) for key in unknown[:5])
                message = (
                    f"{name} has no argument {names}; its arguments are: {', '.join(valid)}. "
                    f"Call {name} again with those only."
                )
                await self._refused(name, arguments, message, context)
                raise ToolError(message)
            if problems := type_problems(tool.parameters, arguments):
                message = (
                    f"invalid arguments for {name}: "
                    + "; ".join(problems[:6])
                    + f". Call {name} again with valid values."
                )
                await self._refused(name, arguments, message, context)
                raise ToolError(message)
        try:
            return await super().call_tool(name, arguments, context)
        except ToolError as exc:
            if isinstance(exc, UnexpectedToolError) or not isinstance(exc.__cause__, ValidationError) or tool is None:
                raise
            message = explain(name, exc.__cause__, tool.parameters)
            await self._refused(name, arguments, message, context)
            raise ToolError(message) from None

    async def _refused(self, name: str, arguments: dict[str, Any], message: str, context: Any) -> None:
        if self.on_refusal is not None and context is not None:
            await self.on_refusal(name, arguments, message, context)


def plain_optional(prop: dict[str, Any]) -> dict[str, Any]:
    """An optional argument (``X | None = None``) as X with a null default, not ``anyOf [X, null]``: hosts
    that convert arguments by the schema's ``type`` (the MCP Inspector's CLI, some models' function
    formats) then give it its type. Leaving it out, or sending null, still means "none"."""
    options = prop.get("anyOf")
    if not isinstance(options, list) or len(options) != 2 or {"type": "null"} not in options or "default" not in prop:
        return prop
    (kind,) = [option for option in options if option != {"type": "null"}]
    return {**kind, **{key: value for key, value in prop.items() if key != "anyOf"}}


def explain(tool: str, error: ValidationError, schema: dict[str, Any]) -> str:
    """A validation failure as one readable message: per argument, the problem and what is valid."""
    lines = []
    for problem in error.errors()[:6]:
        location = problem["loc"]
        name = ".".join(str(part) for part in location)
        valid = _valid(schema, location)
        if problem["type"] == "missing":  # its "input" is the object the argument is missing from
            lines.append(f"`{name}` is missing" + (f" (valid: {valid})" if valid else ""))
            continue
        given = capped(repr(problem.get("input")), 80)
        lines.append(f"`{name}` = {given}: {problem['msg']}" + (f" (valid: {valid})" if valid else ""))
    return f"invalid arguments for {tool}: " + "; ".join(lines) + f". Call {tool} again with valid values."


def _valid(schema: dict[str, Any], location: tuple[Any, ...]) -> str:
    """What the schema allows at `location` (only the top-level argument is described)."""
    if not location:
        return ""
    prop = schema.get("properties", {}).get(str(location[0]), {})
    for option in prop.get("anyOf", []):  # `X | None`: describe X
        if option.get("type") != "null":
            prop = {**option, **{k: v for k, v in prop.items() if k != "anyOf"}}
            break
    parts = []
    kind = prop.get("type")
    if kind == "array":
        items = prop.get("items", {}).get("type", "value")
        low, high = prop.get("minItems"), prop.get("maxItems")
        count = f"exactly {low}" if low is not None and low == high else f"{low or 0}..{high or 'any'}"
        parts.append(f"a list of {count} {items}s" if "$ref" not in prop.get("items", {}) else f"a list ({count})")
    elif kind in ("number", "integer"):
        parts.append(f"{'an integer' if kind == 'integer' else 'a number'} in {_interval(prop)}")
    elif "enum" in prop:
        parts.append("one of " + ", ".join(repr(v) for v in prop["enum"]))
    elif kind:
        parts.append(f"a {kind}")
    if prop.get("description"):
        parts.append(prop["description"])
    return "; ".join(parts)


def _interval(prop: dict[str, Any]) -> str:
    """A number's bounds as an interval: ``[0, 500]``, or ``(0.0, 0.5]`` where a bound is exclusive."""
    low, high = prop.get("minimum"), prop.get("maximum")
    opening, closing = "[", "]"
    if "exclusiveMinimum" in prop:
        low, opening = prop["exclusiveMinimum"], "("
    if "exclusiveMaximum" in prop:
        high, closing = prop["exclusiveMaximum"], ")"
    return f"{opening}{low}, {high}{closing}"


# --- JSON types, strictly ------------------------------------------------------------------------

_JSON_TYPES: dict[str, Callable[[Any], bool]] = {
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
    "boolean": lambda v: isinstance(v, bool),
    "string": lambda v: isinstance(v, str),
    "array": lambda v: isinstance(v, list),
    "object": lambda v: isinstance(v, dict),
    "null": lambda v: v is None,
}
_ARTICLE = {"integer": "an integer", "array": "a list", "object": "an object", "null": "null"}


def _kind_of(value: Any) -> str:
    for kind in ("boolean", "integer", "number", "string", "array", "object", "null"):
        if _JSON_TYPES[kind](value):
            return _ARTICLE.get(kind, f"a {kind}")
    return type(value).__name__


def type_problems(schema: dict[str, Any], arguments: dict[str, Any]) -> list[str]:
    """Every argument whose JSON type is not the one its schema gives (ranges and sizes are pydantic's).

    An argument due as a list or an object may come as a JSON string (some hosts send them so): it is
    checked as the JSON it holds.
    """
    problems: list[str] = []
    properties = schema.get("properties", {})
    for name, value in arguments.items():
        prop = properties.get(name)
        if prop is None:
            continue
        if (
            isinstance(value, str)
            and _wants(schema, prop, ("array", "object"))
            and not _wants(schema, prop, ("string",))
        ):
            try:
                value = json.loads(value)
            except (json.JSONDecodeError, RecursionError):
                continue  # pydantic refuses it, with its own words
        problems += _mismatches(schema, prop, value, capped(name, 60), depth=0)
    return problems


def _resolved(root: dict[str, Any], prop: dict[str, Any]) -> dict[str, Any]:
    ref = prop.get("$ref")
    if isinstance(ref, str) and ref.startswith("#/$defs/"):
        return root.get("$defs", {}).get(ref.removeprefix("#/$defs/"), {})
    return prop


def _options(root: dict[str, Any], prop: dict[str, Any]) -> list[dict[str, Any]]:
    prop = _resolved(root, prop)
    if "anyOf" in prop:
        return [_resolved(root, option) for option in prop["anyOf"]]
    return [prop]


def _wants(root: dict[str, Any], prop: dict[str, Any], kinds: tuple[str, ...]) -> bool:
    return any(option.get("type") in kinds for option in _options(root, prop))


def _mismatches(root: dict[str, Any], prop: dict[str, Any], value: Any, where: str, depth: int) -> list[str]:
    if depth > 8 or (value is None and "default" in prop and prop["default"] is None):  # null: "none", as omitted
        return []
    options = [option for option in _options(root, prop) if "type" in option]
    if not options:
        return []
    fitting = [option for option in options if _JSON_TYPES.get(option["type"], lambda _: True)(value)]
    if not fitting:
        kinds = [o["type"] for o in options if o["type"] != "null"]
        wanted = " or ".join(_ARTICLE.get(kind, f"a {kind}") for kind in kinds)
        omit = ", or leave it out" if len(kinds) < len(options) or "default" in _resolved(root, prop) else ""
        return [f"`{where}` = {capped(repr(value), 80)}: {_kind_of(value)} is not {wanted} (give {wanted}{omit})"]
    option = fitting[0]
    if option["type"] == "array" and isinstance(value, list) and "items" in option:
        problems: list[str] = []
        for index, item in enumerate(value[:100]):
            problems += _mismatches(root, option["items"], item, f"{where}[{index}]", depth + 1)
        return problems
    if option["type"] == "object" and isinstance(value, dict):
        problems = []
        for key, item in list(value.items())[:50]:
            if key in option.get("properties", {}):
                problems += _mismatches(root, option["properties"][key], item, f"{where}.{capped(key, 60)}", depth + 1)
        return problems
    return []
