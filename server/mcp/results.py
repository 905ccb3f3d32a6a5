"""A tool's result as hosts receive it: the contract's model as structured content, and the same JSON,
compact, as text (hosts read one or the other), then images and resource links."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

from mcp.server.mcpserver.utilities.types import Image
from mcp_types import CallToolResult, ResourceLink, TextContent
from pydantic import BaseModel


def _compact(payload: Any) -> str:
    """Compact JSON for the model; whole-number floats are written as integers (90.0 as 90)."""
    return json.dumps(_integral(payload), separators=(",", ":"))


def _integral(value: Any) -> Any:
    if isinstance(value, float):
        return int(value) if value.is_integer() and abs(value) < 1e15 else value
    if isinstance(value, dict):
        return {k: _integral(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_integral(v) for v in value]
    return value


def typed(
    model: type[BaseModel], payload: dict[str, Any], images: Sequence[Any] = (), links: Sequence[dict] = ()
) -> CallToolResult:
    """`as_result` of `payload` checked against its contract `model`."""
    return as_result(model.model_validate(payload), images, links)


def as_result(result: BaseModel, images: Sequence[Any] = (), links: Sequence[dict] = ()) -> CallToolResult:
    """A tool's result: the contract's model as structured content (for hosts that read it) and as the
    same compact JSON in a text block (for hosts that read text), then any images and resource links.
    The model reads one or the other, never both."""
    # Exactly the fields the session gave (a null where it says "none yet"), none added as defaults.
    data = result.model_dump(mode="json", exclude_unset=True, by_alias=True)
    content: list[Any] = [TextContent(type="text", text=_compact(data))]
    content += [Image(data=image.data, format="png").to_image_content() for image in images]
    content += [ResourceLink(**link) for link in links]
    return CallToolResult(content=content, structured_content=data)
