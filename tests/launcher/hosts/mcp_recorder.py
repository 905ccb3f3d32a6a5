"""A tap on an MCP stdio connection: ``python mcp_recorder.py LOG -- COMMAND ARGS...`` runs the server
COMMAND and passes every JSON-RPC line through, both ways, writing each to LOG as
``{"from": "client"|"server", "message": ...}``. It marks the text block of every tool result (a
``[text block]`` line after it), so that what the model is shown says whether the host forwarded the
text content or the structured content. Stdlib only: the host starts it as it would start the server.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
from typing import Any, BinaryIO

MARK = "\n[text block]"


def _marked(message: Any) -> Any:
    result = message.get("result") if isinstance(message, dict) else None
    content = result.get("content") if isinstance(result, dict) else None
    if isinstance(content, list) and content and content[0].get("type") == "text" and "structuredContent" in result:
        content[0]["text"] += MARK
    return message


def _pump(source: BinaryIO, sink: BinaryIO, side: str, log: Any, lock: threading.Lock) -> None:
    for line in iter(source.readline, b""):
        try:
            message = json.loads(line)
        except json.JSONDecodeError:
            message = None
        if side == "server" and message is not None:
            message = _marked(message)
            line = json.dumps(message).encode() + b"\n"
        with lock:
            log.write(json.dumps({"from": side, "message": message}) + "\n")
            log.flush()
        sink.write(line)
        sink.flush()
    sink.close()


def main() -> int:
    log_path, command = sys.argv[1], sys.argv[sys.argv.index("--") + 1 :]
    server = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    signal.signal(signal.SIGTERM, lambda *_: server.terminate())
    lock = threading.Lock()
    with open(log_path, "a") as log:
        up = threading.Thread(target=_pump, args=(sys.stdin.buffer, server.stdin, "client", log, lock), daemon=True)
        up.start()
        _pump(server.stdout, sys.stdout.buffer, "server", log, lock)
    return server.wait()


if __name__ == "__main__":
    sys.exit(main())
