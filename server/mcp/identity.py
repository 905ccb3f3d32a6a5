"""Who made a request: the bearer client the MCP SDK's auth middleware authenticated (docs/security.md)."""

from __future__ import annotations

from mcp.server.auth.middleware.bearer_auth import AuthenticatedUser


def client_of(scope_user: object) -> str | None:
    """The authenticated client a request came from (None when auth is off)."""
    return scope_user.access_token.client_id if isinstance(scope_user, AuthenticatedUser) else None
