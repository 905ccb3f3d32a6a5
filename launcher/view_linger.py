"""`faea run --view` and `faea solve --view`: the page outlives the run (docs/view.md).

The run's server serves the live view on a port the launcher chose. When the run is over, the server
goes and its view with it; the launcher then serves the run's folder (`faea.launcher.view_folder`) on
the same port, with the view's credentials (its key, the logins it gave, the login codes used:
`faea.server.live.access.ViewAccess.adopt`, from what the server published for this user), so an
open page reconnects to it by itself: it says "finished", shows the end of the last try, and a note
(from the page or `faea note`) is refused in words. The page stays up until Ctrl-C, or for
``--view-linger SECONDS`` after the run (0: not at all).

The takeover runs in a thread of its own, beside the run: it waits until the run's view has answered
once (so the port is never taken before the server binds it), keeps the credentials it published up
to date, then takes the port the moment the server lets go of it, while the launcher is still
verifying the run.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import anyio

from faea.contract.errors import FaeaError

POLL_S = 0.2
ANSWER_POLL_S = 0.5  # how often the run's own view is asked whether it is up (until it has answered once)
TAKEOVER_S = 30.0  # how long after the run the port may stay taken (a server still shutting down)


class NoView:
    """Without `--view`: nothing to keep."""

    def linger(self, code: int) -> int:
        return code

    def stop(self) -> None:
        return None


class LingeringView(NoView):
    def __init__(self, port: int, folder: Path, seconds: float | None) -> None:
        self.port, self.folder, self.seconds = port, folder, seconds
        self.url = f"http://127.0.0.1:{port}/"
        self._over = threading.Event()  # the run has ended
        self._stop = threading.Event()  # the page may go
        self._serving = threading.Event()
        self._announced = False
        self._credentials: dict[str, Any] | None = None  # what the run's view published, as last read
        self._link = self.url  # the page's login link once served here
        self._thread = threading.Thread(target=lambda: anyio.run(self._main), name="faea-view-linger", daemon=True)
        self._thread.start()

    def linger(self, code: int) -> int:
        """The run is over: keep its page up until Ctrl-C or `seconds` have passed; then `code`."""
        self._over.set()
        if self.seconds == 0:
            return self._end(code)
        deadline = None if self.seconds is None else time.monotonic() + self.seconds
        try:
            while self._thread.is_alive() and (deadline is None or time.monotonic() < deadline):
                if self._serving.wait(POLL_S) and not self._announced:
                    self._announced = True
                    until = "until Ctrl-C" if deadline is None else f"for {self.seconds:g} s"
                    print(f"faea: the run is over; its view stays at {self._link} {until}", file=sys.stderr)
        except KeyboardInterrupt:
            pass
        return self._end(code)

    def stop(self) -> None:
        self._over.set()
        self._end(0)

    def _end(self, code: int) -> int:
        self._stop.set()
        self._thread.join(timeout=10)
        return code

    async def _main(self) -> None:
        while not self._over.is_set() and not self._stop.is_set() and not await anyio.to_thread.run_sync(self._answers):
            await anyio.sleep(ANSWER_POLL_S)
        self._read_credentials()
        listener = await self._take_port()
        if listener is None:
            return
        try:
            await self._serve(listener)
        except FaeaError as exc:  # the folder holds nothing to show (the run never reset)
            print(f"faea: the view cannot show {self.folder}: {exc}", file=sys.stderr)
        finally:
            listener.close()

    def _answers(self) -> bool:
        """Whether the run's own view is up: any answer counts (it asks for a login: 401)."""
        try:
            with urllib.request.urlopen(self.url + "api/sessions", timeout=1):
                return True
        except urllib.error.HTTPError:
            return True
        except OSError:
            return False

    def _read_credentials(self) -> None:
        """What the run's view published for this user (`faea.server.live.access.published_record`), kept
        while it serves: it follows each login."""
        from faea.server.live.access import published_record

        record = published_record(self.url)
        if record is not None and (self._credentials is None or record["key"] == self._credentials["key"]):
            self._credentials = record

    async def _take_port(self) -> socket.socket | None:
        from faea.server.live.web import bind

        deadline = None
        while not self._stop.is_set():
            try:
                return bind(self.port)
            except OSError:
                self._read_credentials()
                if self._over.is_set():
                    deadline = deadline or time.monotonic() + TAKEOVER_S
                    if time.monotonic() > deadline:
                        print(f"faea: the view's port {self.port} stayed taken; the page is gone", file=sys.stderr)
                        return None
                await anyio.sleep(POLL_S)
        return None

    async def _serve(self, listener: socket.socket) -> None:
        from faea.launcher.view_folder import FolderView
        from faea.server.live.access import published_key
        from faea.server.live.web import ViewServer, view_app

        # Whether the run was over before the folder is read, not after: a run that ends while it is read
        # leaves a view without its last films, read again below.
        read_again = not self._over.is_set()
        latest = Latest(FolderView(self.folder))
        views = [latest.view]
        app = view_app(latest, lambda: self.port, overview=latest.overview, files=latest.file, replay=latest.replay)
        access = app.state.access
        if self._credentials is not None:
            access.adopt(self._credentials)  # the open page's login, `faea note`'s key: the same view's
        server = ViewServer(app, listener, [latest])
        self._link = server.login_link()
        try:
            async with anyio.create_task_group() as tasks:
                tasks.start_soon(lambda: server.serve(announce=False))
                self._serving.set()
                while not self._stop.is_set():
                    if read_again and self._over.is_set():  # the run is over: its films are written now
                        read_again, latest.view = False, FolderView(self.folder)
                        views.append(latest.view)
                    if access.published is not None and published_key(self.url) != access.key:
                        access.publish(self.url)  # the run's server withdrew the key it shares with this view
                    await anyio.sleep(POLL_S)
                await server.stop()
                tasks.cancel_scope.cancel()
        finally:
            with anyio.CancelScope(shield=True):
                for view in views:
                    await view.replays.close()


class Latest:
    """The page's `Sessions` over the folder as last read (read again once the run is over)."""

    def __init__(self, view: Any) -> None:
        self.view = view

    @property
    def sessions(self) -> dict[str, Any]:
        return self.view.sessions

    def get(self, session_id: str | None) -> Any:
        return self.view.get(session_id)

    def overview(self) -> dict[str, Any] | None:
        return self.view.overview()

    def file(self, session_id: str, relative: str) -> Path | None:
        return self.view.file(session_id, relative)

    async def replay(self, session_id: str, try_index: int, t: int, camera: str | None) -> tuple[bytes, int]:
        return await self.view.replay_frame(session_id, try_index, t, camera)


def lingering_view(port: int | None, folder: Path, seconds: float | None) -> NoView:
    """What keeps a run's page up after it (`LingeringView`), or, without a view (`port` None), nothing."""
    return NoView() if port is None else LingeringView(port, folder, seconds)
