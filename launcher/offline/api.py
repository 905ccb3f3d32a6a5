"""What the fake model APIs of the CLI hosts share: a stdlib HTTP server on 127.0.0.1 that records every
request (``paths``, and the JSON ``bodies`` of the model calls), refuses every call as a real API refuses
a model it does not have when the policy's scenario is ``unknown_model``, and leaves the wire format to
its subclass (`answer`)."""

from __future__ import annotations

import json
from typing import Any

from faea.launcher.offline.messages import LocalServer, QuietHandler, ScriptedModel, refuse


class FakeModelAPI(LocalServer):
    def __init__(self, model: ScriptedModel) -> None:
        self.model = model
        self.paths: list[str] = []
        self.bodies: list[dict[str, Any]] = []
        api = self

        class Handler(QuietHandler):
            def do_GET(self) -> None:
                api.paths.append(f"GET {self.path}")
                self.send_response(404)
                self.end_headers()

            def do_POST(self) -> None:
                path = self.path.split("?")[0]
                api.paths.append(f"POST {path}")
                body = json.loads(self.rfile.read(int(self.headers["content-length"])))
                if not api.serves(path):
                    self.send_response(404)
                    self.end_headers()
                    return
                api.bodies.append(body)
                if api.model.scenario == "unknown_model":
                    refuse(self, api.not_found())
                    return
                self.send_response(200)
                self.send_header("content-type", "text/event-stream")
                self.end_headers()
                for chunk in api.answer(path, body):
                    self.wfile.write(chunk)
                    self.wfile.flush()

        self._serve(Handler)

    def serves(self, path: str) -> bool:
        """Whether `path` is the model call of this API."""
        raise NotImplementedError

    def not_found(self) -> dict[str, Any]:
        """The API's error body for a model it does not have."""
        raise NotImplementedError

    def answer(self, path: str, body: dict[str, Any]) -> list[bytes]:
        """The streamed reply to one model call, as the pieces the real API sends."""
        raise NotImplementedError
