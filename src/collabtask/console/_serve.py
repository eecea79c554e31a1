"""The console served in a background thread on an ephemeral loopback port.

For scripts and tests that drive the page (screenshots, Playwright): the
server runs uvicorn on its own thread and event loop, so the caller stays
synchronous.  ``collabtask console`` itself serves in the foreground.
"""

from __future__ import annotations

import socket
import threading
from typing import Any

__all__ = ["BackgroundServer"]


class BackgroundServer:
    """``app`` on ``http://127.0.0.1:<free port>/`` until :meth:`close`."""

    def __init__(self, app: Any, *, start_timeout: float = 5.0) -> None:
        import uvicorn

        self.app = app
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.port: int = self.sock.getsockname()[1]
        self.server = uvicorn.Server(
            uvicorn.Config(app, log_level="warning", ws="websockets-sansio", lifespan="on")
        )
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )
        self.thread.start()
        waited = threading.Event()
        for _ in range(int(start_timeout / 0.025)):
            if self.server.started:
                break
            waited.wait(0.025)
        if not self.server.started:
            self.close()
            raise RuntimeError("the console's web server did not start")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def close(self) -> None:
        self.server.should_exit = True
        self.thread.join(10)
        self.sock.close()
