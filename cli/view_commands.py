"""`faea view FOLDER` (a finished session, run or batch on the live view's page) and `faea note URL TEXT`
(a note for the agent of a live view's session, from a terminal). docs/view.md."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import urllib.error
import urllib.request
from pathlib import Path

from faea.cli.arguments import fail, port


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


def cmd_note(args: argparse.Namespace) -> int:
    base = args.url.rstrip("/")
    if not base.startswith("http://"):
        return fail(f"{args.url} is not a view's URL: give the `view: http://127.0.0.1:PORT/` line's address")
    url = f"{base}/api/sessions/{args.session or 'current'}/note"
    body = json.dumps({"text": " ".join(args.text)}).encode()
    request = urllib.request.Request(url, data=body, headers={"content-type": "application/json"}, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            answer = json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return fail(f"the view refused the note: {_error_of(exc)}")
    except (urllib.error.URLError, OSError) as exc:
        return fail(f"no view answers at {base} ({getattr(exc, 'reason', exc)}); is the session still served?")
    pending = len(answer["status"].get("notes_pending") or [])
    print(f"faea: note queued for session {answer['session']} ({pending} waiting for the agent's next tool result)")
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

    note = sub.add_parser("note", help="send a note to the agent of a live view's session (its next tool result)")
    note.add_argument("url", help="the view's URL, as its `view:` line printed it")
    note.add_argument("text", nargs="+", help="the note")
    note.add_argument("--session", help="the session's id (default: the newest live one)")
    note.set_defaults(func=cmd_note)
