"""`faea view FOLDER` (a finished session, run or batch on the live view's page) and `faea note URL TEXT`
(a note for the agent of a live view's session, from a terminal). docs/view.md."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path

from faea.cli.arguments import fail, port
from faea.contract.errors import FaeaError


def cmd_view(args: argparse.Namespace) -> int:
    import anyio

    from faea.launcher.view_folder import FolderView
    from faea.server.live.web import ViewServer, bind, view_app

    folder = Path(args.folder)
    if not folder.is_dir():
        return fail(f"{folder} is not a folder; give a session, run or batch folder")
    view = FolderView(folder)
    listener = bind(args.port)
    port_of = lambda: listener.getsockname()[1]  # noqa: E731
    app = view_app(view, port_of, overview=view.overview, files=view.file, replay=view.replay_frame)
    server = ViewServer(app, listener, [view])
    print(f"faea: {len(view.sessions)} session(s) from {folder}; Ctrl-C stops the view", file=sys.stderr)

    async def serve() -> None:
        try:
            await server.serve()
        finally:
            with anyio.CancelScope(shield=True):
                await view.replays.close()

    with contextlib.suppress(KeyboardInterrupt):
        anyio.run(serve)
    return 0


def _view_base(url: str) -> str | None:
    """A view's address from what the user gave: its printed login link, its address, or a port."""
    if url.isdigit():
        return f"http://127.0.0.1:{url}/"
    if not url.startswith("http://"):
        return None
    parts = urllib.parse.urlsplit(url)
    return f"http://{parts.netloc}/" if parts.port is not None else None


def _credential(base: str, token_file: str | None) -> dict[str, str]:
    """The Authorization header for `base`: the MCP token in `token_file`, else the view key this user's
    server published (`faea.server.live.access`); none when neither is there (the view then says 401)."""
    from faea.server.live.access import published_key

    if token_file is not None:
        try:
            lines = [line.strip() for line in Path(token_file).read_text().splitlines()]
        except (OSError, UnicodeDecodeError) as exc:
            raise ViewCommandError(f"cannot read the token file {token_file}: {exc}") from None
        token = next((line for line in lines if line and not line.startswith("#")), None)
        if token is None:
            raise ViewCommandError(f"the token file {token_file} holds no token (one token a line)")
        return {"authorization": f"Bearer {token}"}
    key = published_key(base)
    return {"authorization": f"Bearer {key}"} if key is not None else {}


NO_CREDENTIAL = (
    "the view needs a credential: run this as the user who started it (its key is kept for that user), or give "
    "--auth-token-file with the MCP bearer token your sessions use"
)


class ViewCommandError(FaeaError):
    """A view command that cannot go on; the message says what to give instead."""


def _post(url: str, body: dict, headers: dict[str, str]) -> dict:
    request = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"content-type": "application/json", **headers}, method="POST"
    )
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.loads(response.read())


def cmd_note(args: argparse.Namespace) -> int:
    base = _view_base(args.url)
    if base is None:
        return fail(f"{args.url} is not a view's URL: give the `view: http://127.0.0.1:PORT/...` line's address")
    headers = _credential(base, args.auth_token_file)
    try:
        answer = _post(f"{base}api/sessions/{args.session or 'current'}/note", {"text": " ".join(args.text)}, headers)
    except urllib.error.HTTPError as exc:
        return fail(NO_CREDENTIAL if exc.code == 401 else f"the view refused the note: {_error_of(exc)}")
    except (urllib.error.URLError, OSError) as exc:
        return fail(f"no view answers at {base} ({getattr(exc, 'reason', exc)}); is the session still served?")
    pending = len(answer["status"].get("notes_pending") or [])
    print(f"faea: note queued for session {answer['session']} ({pending} waiting for the agent's next tool result)")
    return 0


def cmd_view_link(args: argparse.Namespace) -> int:
    from faea.server.live.access import login_link

    base = _view_base(args.url)
    if base is None:
        return fail(f"{args.url} is not a view's URL or port: give http://127.0.0.1:PORT/ or PORT")
    headers = _credential(base, args.auth_token_file)
    if args.auth_token_file is None and headers:  # the operator's key signs the link here: the view is not asked
        print(login_link(base, headers["authorization"].removeprefix("Bearer ")))
        return 0
    try:
        print(_post(f"{base}api/login-link", {}, headers)["link"])
    except urllib.error.HTTPError as exc:
        return fail(NO_CREDENTIAL if exc.code == 401 else f"the view refused: {_error_of(exc)}")
    except (urllib.error.URLError, OSError) as exc:
        return fail(f"no view answers at {base} ({getattr(exc, 'reason', exc)}); is the session still served?")
    return 0


def _error_of(exc: urllib.error.HTTPError) -> str:
    try:
        return str(json.loads(exc.read())["error"])
    except (ValueError, KeyError, TypeError):
        return f"HTTP {exc.code}"


def add_view_commands(sub: argparse._SubParsersAction) -> None:
    view = sub.add_parser("view", help="serve a finished session, run or batch folder on the live view's page")
    view.add_argument("folder", help="a session folder, a `faea run` folder, or a batch folder")
    view.add_argument("--port", type=port, default=0, help="loopback port (default: any free one, printed)")
    view.set_defaults(func=cmd_view)

    token_help = (
        "a file holding your MCP bearer token (`faea serve --auth-token-file`): see and steer your own sessions; "
        "default: the view key of a view you started"
    )
    note = sub.add_parser("note", help="send a note to the agent of a live view's session (its next tool result)")
    note.add_argument("url", help="the view's URL, as its `view:` line printed it")
    note.add_argument("text", nargs="+", help="the note")
    note.add_argument("--session", help="the session's id (default: the live one; with several, the one being watched)")
    note.add_argument("--auth-token-file", help=token_help)
    note.set_defaults(func=cmd_note)

    link = sub.add_parser("view-link", help="print a one-time login link for a live view (open it in a browser)")
    link.add_argument("url", help="the view's URL (`view:` line) or its port")
    link.add_argument("--auth-token-file", help=token_help)
    link.set_defaults(func=cmd_view_link)
