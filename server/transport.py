"""How `faea serve` is reached: stdio for one local agent, streamable HTTP for remote ones.

Over HTTP the listening socket is bound before the banner is printed, so ``--port 0`` prints the
port the system chose.
"""

from __future__ import annotations

import argparse
import socket
import sys

from faea.server.session import ServerConfig
from faea.server.tools import build_server


def serve_stdio(config: ServerConfig) -> None:
    build_server(config, max_sessions=1, prewarm=True, exit_on_signal=True).run("stdio")


def serve_http(config: ServerConfig, args: argparse.Namespace) -> None:
    import anyio
    import uvicorn

    app = build_server(config, max_sessions=args.max_sessions, idle_timeout=args.idle_timeout)
    starlette_app = app.streamable_http_app(host=args.host)
    family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
    listener = socket.socket(family, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    listener.bind((args.host, args.port))
    bound_port = listener.getsockname()[1]
    shown = f"[{args.host}]" if family == socket.AF_INET6 else args.host
    print(f"faea: serving {config.benchmark}/{config.task} on http://{shown}:{bound_port}/mcp", file=sys.stderr)
    server = uvicorn.Server(uvicorn.Config(starlette_app, log_level="warning"))
    anyio.run(lambda: server.serve(sockets=[listener]))
