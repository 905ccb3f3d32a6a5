"""Tool arguments that read like the rest of our errors: unknown names refused, limits spelled out.

The SDK validates arguments against each tool's pydantic model, but it ignores names the model
does not know (so ``step(..., orientation=...)`` on an older server would silently do nothing)
and words its refusals as pydantic does, with a documentation URL. `StrictServer` closes both:
every tool's schema says ``additionalProperties: false`` and an unknown argument is refused with
the valid ones listed; a schema violation names the argument, what was wrong, what is valid and
what to call next.
"""

from __future__ import annotations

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
        """Mark every registered tool's input schema closed (call after registering the tools)."""
        for tool in self._tool_manager.list_tools():
            tool.parameters["additionalProperties"] = False
            for definition in tool.parameters.get("$defs", {}).values():
                definition["additionalProperties"] = False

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


def explain(tool: str, error: ValidationError, schema: dict[str, Any]) -> str:
    """A validation failure as one readable message: per argument, the problem and what is valid."""
    lines = []
    for problem in error.errors()[:6]:
        location = problem["loc"]
        name = ".".join(str(part) for part in location)
        given = capped(repr(problem.get("input")), 80)
        valid = _valid(schema, location)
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
        low = prop.get("minimum", prop.get("exclusiveMinimum"))
        high = prop.get("maximum", prop.get("exclusiveMaximum"))
        opening, closing = "(" if "exclusiveMinimum" in prop else "[", ")" if "exclusiveMaximum" in prop else "]"
        parts.append(f"{'an integer' if kind == 'integer' else 'a number'} in {opening}{low}, {high}{closing}")
    elif "enum" in prop:
        parts.append("one of " + ", ".join(repr(v) for v in prop["enum"]))
    elif kind:
        parts.append(f"a {kind}")
    if prop.get("description"):
        parts.append(prop["description"])
    return "; ".join(parts)
