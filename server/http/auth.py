"""Who may reach an HTTP server: bearer tokens, the Host/Origin allow-list, and what the logs show.

Loopback by default; anything else needs a token. `http_security` turns the command line into
an `HttpSecurity` before anything starts: binding to a non-loopback address without a token is
refused, and the Host/Origin allow-list (the SDK's `TransportSecuritySettings`, DNS-rebinding
protection) is on for every bind, extended by ``--allowed-host`` / ``--allowed-origin``.

Tokens come from ``--auth-token-file`` (one token a line: each line is one client, and a session
is bound to the token that opened it) or from the ``FAEA_AUTH_TOKEN`` environment variable. They
are checked by the SDK's bearer-auth seam (`TokenVerifier`, `BearerAuthBackend`,
`RequireAuthMiddleware`) in constant time. There is no OAuth authorization server, so no
`AuthSettings` metadata is published: a client that lacks the token gets a plain 401.
docs/security.md has the threat model.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import ipaddress
import logging
import os
import re
import socket
import stat
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mcp.server.auth.provider import AccessToken
from mcp.server.transport_security import TransportSecuritySettings

from faea.contract.errors import FaeaError
from faea.server.files import capped, digest

TOKEN_ENV = "FAEA_AUTH_TOKEN"
MIN_TOKEN_CHARS = 16
MAKE_TOKEN = "python -c 'import secrets; print(secrets.token_urlsafe(32))'"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")


class SecurityConfigError(FaeaError):
    """An HTTP security setting that cannot be served; the message says how to fix it."""


class StaticTokenVerifier:
    """A `TokenVerifier` for fixed bearer tokens, compared in constant time.

    Each token is one client (`client_id` is a digest of it, never the token), so the SDK binds a
    session to the token that opened it. The presented token is hashed and compared with every
    configured digest, without stopping at a match: the time taken says nothing about which
    characters, or which token, were right.
    """

    def __init__(self, tokens: Sequence[str]) -> None:
        if not tokens:
            raise ValueError("a token verifier needs at least one token")
        self._digests = [hashlib.sha256(t.encode()).digest() for t in tokens]

    async def verify_token(self, token: str) -> AccessToken | None:
        presented = hashlib.sha256(token.encode(errors="surrogateescape")).digest()
        matched = None
        for known in self._digests:
            if hmac.compare_digest(presented, known):
                matched = known
        if matched is None:
            return None
        return AccessToken(token="<bearer>", client_id=f"client-{matched.hex()[:16]}", scopes=[])


@dataclass(frozen=True)
class HttpSecurity:
    """What the HTTP transport enforces: tokens (None: no auth, loopback only) and the allow-list."""

    host: str
    tokens: tuple[str, ...] | None
    transport: TransportSecuritySettings = field(repr=False)

    @property
    def exposed(self) -> bool:
        return not is_loopback(self.host)

    def verifier(self) -> StaticTokenVerifier | None:
        return StaticTokenVerifier(self.tokens) if self.tokens else None

    def warning(self, shown: str) -> str:
        hosts = ", ".join(h for h in self.transport.allowed_hosts if not h.endswith(":*"))
        return (
            f"faea: WARNING: {shown} is reachable from other machines. Every request must carry "
            f"'Authorization: Bearer <token>' ({len(self.tokens or ())} token(s) configured). Traffic is plain "
            f"HTTP: put a TLS reverse proxy in front of it across untrusted networks (docs/security.md). "
            f"Accepted Host names: {hosts}; add others with --allowed-host."
        )


def is_loopback(host: str) -> bool:
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may resolve anywhere, so it counts as exposed


def http_security(
    host: str,
    token_file: str | None,
    allowed_hosts: Sequence[str] = (),
    allowed_origins: Sequence[str] = (),
    environ: dict[str, str] | None = None,
) -> HttpSecurity:
    """Check the HTTP security options before anything starts (raises `SecurityConfigError`)."""
    tokens = load_tokens(token_file, os.environ if environ is None else environ)
    if not is_loopback(host) and not tokens:
        raise SecurityConfigError(
            f"refusing to listen on {host}: that address is reachable from other machines and no bearer token "
            f"is configured. Give one with --auth-token-file FILE or the {TOKEN_ENV} environment variable "
            f"(make one with: {MAKE_TOKEN}), or serve on 127.0.0.1 (the default)."
        )
    settings = TransportSecuritySettings(
        enable_dns_rebinding_protection=True,
        allowed_hosts=_host_patterns([*_own_names(host), *allowed_hosts]),
        allowed_origins=_origin_patterns([*_own_origins(host), *allowed_origins]),
    )
    return HttpSecurity(host, tuple(tokens) if tokens else None, settings)


def load_tokens(token_file: str | None, environ: dict[str, str] | os._Environ[str]) -> list[str]:
    """The configured tokens: the file's non-empty, non-comment lines, else the environment's one."""
    if token_file is not None:
        path = Path(token_file)
        try:
            text = path.read_text()
            mode = path.stat().st_mode
        except (OSError, UnicodeDecodeError) as exc:
            raise SecurityConfigError(f"cannot read the token file {capped(token_file)}: {exc}") from None
        if mode & (stat.S_IRGRP | stat.S_IROTH):
            print(f"faea: warning: {token_file} is readable by other users; chmod 600 it", file=sys.stderr)
        tokens = [line.strip() for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
        if not tokens:
            raise SecurityConfigError(f"the token file {capped(token_file)} holds no token (one token a line)")
        where = f"the token file {capped(token_file)}"
    else:
        value = environ.get(TOKEN_ENV, "").strip()
        if not value:
            return []
        tokens, where = [value], TOKEN_ENV
    for token in tokens:
        if len(token) < MIN_TOKEN_CHARS or any(c.isspace() or not c.isprintable() for c in token):
            raise SecurityConfigError(
                f"{where} holds a token that is too weak or malformed: give at least {MIN_TOKEN_CHARS} printable "
                f"characters without spaces (make one with: {MAKE_TOKEN})"
            )
    return tokens


def _bracketed(host: str) -> str:
    return f"[{host.strip('[]')}]" if ":" in host.strip("[]") else host


def _own_names(host: str) -> list[str]:
    """The Host names a client on another machine uses for this bind, as far as we can know them."""
    names = list(LOOPBACK_NAMES)
    bare = host.strip("[]")
    if is_loopback(host):  # another loopback address (127.0.0.2) names itself too
        names.append(bare)
        return [_bracketed(n) for n in dict.fromkeys(names)]
    if bare in ("0.0.0.0", "::"):  # every interface: this machine's names and their addresses
        hostname = socket.gethostname()
        names += [hostname, socket.getfqdn()]
        with contextlib.suppress(OSError):
            names += [info[4][0] for info in socket.getaddrinfo(hostname, None)]
    else:
        names.append(bare)
    return [_bracketed(n) for n in dict.fromkeys(names)]


def _own_origins(host: str) -> list[str]:
    """A page served from this very loopback address (http://127.0.0.2) is as local as one from 127.0.0.1."""
    return [f"http://{_bracketed(host)}"] if is_loopback(host) else []


def _has_port(value: str) -> bool:
    return bool(re.search(r"(^[^:\[]+|\]):[0-9*]+$", value))


def _host_patterns(names: Sequence[str]) -> list[str]:
    """Each name as given, and with any port unless it names one (``host:8000``, ``host:*``)."""
    patterns: list[str] = []
    for name in names:
        patterns += [name] if _has_port(name) else [name, f"{name}:*"]
    return list(dict.fromkeys(patterns))


def _origin_patterns(extra: Sequence[str]) -> list[str]:
    loopback = [f"http://{name}" for name in LOOPBACK_NAMES]
    patterns = [*loopback, *(f"{o}:*" for o in loopback)]
    for origin in extra:
        origin = origin.rstrip("/")
        patterns += [origin] if _has_port(origin.split("://", 1)[-1]) else [origin, f"{origin}:*"]
    return list(dict.fromkeys(patterns))


# --- what the logs show --------------------------------------------------------------------------

_SECRET_LIKE = re.compile(r"[A-Za-z0-9_-]{32,}")
LOG_LIMIT = 300


class RedactingFilter(logging.Filter):
    """Log lines never show a session id or token in clear (a digest instead), and are capped.

    The SDK logs session ids it refuses and Host headers as sent; both are the client's text.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        cleaned = capped(_SECRET_LIKE.sub(lambda m: f"<{digest(m.group())}>", message), LOG_LIMIT)
        if cleaned != message:
            record.msg, record.args = cleaned, None
        return True


def redact_logs(*logger_names: str) -> None:
    """Put a `RedactingFilter` on the handlers of the root logger and of `logger_names`."""
    redactor = RedactingFilter()
    for name in ("", *logger_names):
        for handler in logging.getLogger(name).handlers:
            if not any(isinstance(f, RedactingFilter) for f in handler.filters):
                handler.addFilter(redactor)
