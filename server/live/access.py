"""Who may open a live view, and how a person gets in (docs/view.md, docs/security.md).

Every request to a view (the page, its API, its event streams, its files) needs a credential, which
names a *principal*: the **operator** (the user who started the server: sees and steers every session)
or, over HTTP with bearer tokens, one **client** (the token's client id: sees and steers only the
sessions that token opened). A credential is one of:

* the view's **cookie** (``faea_view_<port>``: HttpOnly, SameSite=Strict), which a one-time **login
  link** trades for (``/login?code=...``, usable once, for `LINK_TTL_S`): what a browser uses;
* ``Authorization: Bearer <the view key>`` (the operator) or ``Bearer <an MCP bearer token>`` (that
  token's client): what `faea note` and scripts use.

The **view key** (256 random bits, new for every view) signs the login links, so whoever holds it
can make one (`mint_code`) without asking the server. It lives only in the server's memory and in a
file only its user can read (`key_file`: ``/tmp/faea-views-<uid>/view-<port>.json``, mode 0600 in a
0700 folder), which `faea view-link` and `faea note` read: the same user gets in from any terminal,
another local user cannot. The view's printed ``view:`` line is a login link. The file also keeps
the cookies given and the login codes used (no more than the key already grants), so that the
process that serves a finished run's page on the same port after it (`faea.launcher.view_linger`)
takes the view over whole (`ViewAccess.adopt`): an open page keeps its login, a used link stays used.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import secrets
import stat
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol
from urllib.parse import urlsplit

from faea.contract.errors import FaeaError

OPERATOR = "operator"
LINK_TTL_S = 600.0
MAX_COOKIES = 256  # browser logins a view remembers (the oldest go first)
VIEW_DIR_ENV = "FAEA_VIEW_DIR"


class ViewAccessError(FaeaError):
    """The view's credentials cannot be kept or found safely; the message says why and what to do."""


@dataclass(frozen=True)
class Principal:
    """Whom a view request speaks for: the operator, or one bearer token's client."""

    name: str

    @property
    def operator(self) -> bool:
        return self.name == OPERATOR

    def may_see(self, owner: str | None) -> bool:
        """A session opened by `owner` (a client id; None: no token, e.g. stdio) is this principal's to see."""
        return self.operator or owner == self.name


OPERATOR_PRINCIPAL = Principal(OPERATOR)


class TokenVerifier(Protocol):
    async def verify_token(self, token: str) -> Any: ...


def mint_code(key: str, principal: str = OPERATOR, ttl_s: float = LINK_TTL_S) -> str:
    """A one-time login code for `principal`, signed with the view `key` (valid for `ttl_s`)."""
    expires = int(time.time() + ttl_s)
    nonce = secrets.token_urlsafe(12)
    return f"{principal}.{expires}.{nonce}.{_signature(key, principal, expires, nonce)}"


def _signature(key: str, principal: str, expires: int, nonce: str) -> str:
    message = f"{principal}|{expires}|{nonce}".encode()
    return hmac.new(key.encode(), message, hashlib.sha256).hexdigest()[:32]


def login_link(url: str, key: str, principal: str = OPERATOR) -> str:
    """The view at `url`'s one-time login link for `principal`."""
    return f"{url.rstrip('/')}/login?code={mint_code(key, principal)}"


class ViewAccess:
    """A view's credentials: its key, the login links used, the cookies given, the MCP tokens it accepts."""

    def __init__(self, verifier: TokenVerifier | None = None, key: str | None = None) -> None:
        self.key = key or secrets.token_urlsafe(32)
        self.verifier = verifier
        self._cookies: OrderedDict[str, Principal] = OrderedDict()
        self._used: dict[str, float] = {}  # nonce -> expiry, for codes already traded
        self.published: Path | None = None
        self._url = ""

    def cookie_name(self, port: int) -> str:
        # Cookies are not kept apart by port: each view's is named after its own, so two never clash.
        return f"faea_view_{port}"

    def link(self, url: str, principal: Principal = OPERATOR_PRINCIPAL) -> str:
        return login_link(url, self.key, principal.name)

    def redeem(self, code: str) -> Principal | None:
        """The principal of a valid, unused, unexpired login code (it cannot be used again); else None."""
        parts = code.split(".")
        if len(parts) != 4 or not parts[1].isdigit():
            return None
        name, expires_text, nonce, signature = parts
        expires = int(expires_text)
        now = time.time()
        self._used = {n: e for n, e in self._used.items() if e > now}
        expected = _signature(self.key, name, expires, nonce)
        if not hmac.compare_digest(signature, expected) or expires <= now or nonce in self._used:
            return None
        if expires > now + LINK_TTL_S + 60:
            return None  # a signed code never lives longer than a link does
        self._used[nonce] = float(expires)
        return Principal(name)

    def new_cookie(self, principal: Principal) -> str:
        value = secrets.token_urlsafe(32)
        self._cookies[value] = principal
        while len(self._cookies) > MAX_COOKIES:
            self._cookies.popitem(last=False)
        if self.published is not None:  # the file follows: a view taken over keeps this login
            with contextlib.suppress(OSError, ViewAccessError):
                self.publish(self._url)
        return value

    def adopt(self, record: dict[str, Any]) -> None:
        """Take over a view whose published record (`published_record`) this is: its key, the cookies it
        gave and the login codes used in it."""
        self.key = str(record["key"])
        cookies = record.get("cookies") if isinstance(record.get("cookies"), dict) else {}
        self._cookies = OrderedDict((str(v), Principal(str(p))) for v, p in cookies.items())
        used = record.get("used") if isinstance(record.get("used"), dict) else {}
        self._used = {str(n): float(e) for n, e in used.items() if isinstance(e, int | float)}

    async def principal_of(self, cookie: str | None, authorization: str | None) -> Principal | None:
        """Whom a request speaks for, from its cookie or its bearer credential (None: nobody)."""
        if cookie is not None and cookie in self._cookies:
            return self._cookies[cookie]
        scheme, _, presented = (authorization or "").partition(" ")
        presented = presented.strip()
        if scheme.lower() != "bearer" or not presented:
            return None
        if hmac.compare_digest(hashlib.sha256(presented.encode()).digest(), hashlib.sha256(self.key.encode()).digest()):
            return OPERATOR_PRINCIPAL
        if self.verifier is not None:
            token = await self.verifier.verify_token(presented)
            if token is not None:
                return Principal(token.client_id)
        return None

    # --- the key on disk, for this user's other processes -----------------------------------------

    def publish(self, url: str) -> None:
        """Write the key for `faea view-link` and `faea note` (readable by this user only)."""
        path = key_file(url)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        descriptor = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(descriptor, "w") as out:
            cookies = {value: principal.name for value, principal in self._cookies.items()}
            json.dump({"url": url, "key": self.key, "pid": os.getpid(), "cookies": cookies, "used": self._used}, out)
        os.replace(tmp, path)
        self.published, self._url = path, url

    def withdraw(self) -> None:
        if self.published is not None:
            with contextlib.suppress(OSError):
                if json.loads(self.published.read_text()).get("key") == self.key:  # not a later view's
                    self.published.unlink()
            self.published = None


def view_dir() -> Path:
    """This user's folder of view keys (made 0700; refused if another user could read or own it)."""
    chosen = os.environ.get(VIEW_DIR_ENV)
    folder = Path(chosen) if chosen else Path("/tmp") / f"faea-views-{os.getuid()}"
    try:
        folder.mkdir(mode=0o700, parents=bool(chosen), exist_ok=True)
        info = folder.lstat()
    except OSError as exc:
        raise ViewAccessError(f"cannot make the live view's key folder {folder}: {exc}") from None
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or info.st_mode & 0o077:
        raise ViewAccessError(
            f"{folder} is not a folder only you can read (it must be yours, mode 0700); remove it, or set "
            f"{VIEW_DIR_ENV} to one"
        )
    return folder


def key_file(url: str) -> Path:
    port = urlsplit(url).port
    if port is None:
        raise ViewAccessError(f"{url} names no port: give the view's address as http://127.0.0.1:PORT/")
    return view_dir() / f"view-{port}.json"


def published_record(url: str) -> dict[str, Any] | None:
    """What this user's view at `url` published (`ViewAccess.publish`), or None (none, or not readable)."""
    try:
        path = key_file(url)
        record = json.loads(path.read_text()) if path.is_file() else None
    except (OSError, ValueError, ViewAccessError):
        return None
    return record if isinstance(record, dict) and isinstance(record.get("key"), str) else None


def published_key(url: str) -> str | None:
    """The key of the view at `url`, if this user's server published it (None: none, or not readable)."""
    record = published_record(url)
    return None if record is None else record["key"]


def announce_when_published(url: str, timeout_s: float = 600.0) -> threading.Thread:
    """Print ``view: <login link>`` on stderr once the view at `url`, in a server another program starts (an
    agent host's stdio server, whose own stderr is not shown), has published its key."""
    began = time.time() - 1.0

    def wait() -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with contextlib.suppress(OSError, ViewAccessError):
                path = key_file(url)
                if path.is_file() and path.stat().st_mtime >= began and (key := published_key(url)):
                    print(f"view: {login_link(url, key)}", file=sys.stderr, flush=True)
                    return
            time.sleep(0.2)

    thread = threading.Thread(target=wait, name="faea-view-announce", daemon=True)
    thread.start()
    return thread
