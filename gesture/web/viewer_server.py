"""The viewer's local HTTP server: one page, its scripts, and each figure's joint positions and
speech (docs/viewer.md). The standard library's threading HTTP server, on loopback."""

from __future__ import annotations

import errno
import json
import logging
import socket
import threading
from collections.abc import Sequence
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from gesture.errors import InputError
from gesture.streaming.access import any_address
from gesture.web.library import Figure
from gesture.web.pages import VIEWER_PAGE, page_file

log = logging.getLogger(__name__)
MAX_PORT = 65535


class ViewerServer(ThreadingHTTPServer):
    """Serves `figures` on `host:port` (port 0: any free port; `url` says which; an IPv6 `host`
    such as ::1 listens on IPv6): `/` the page,
    `/static/NAME` its files, `/figures.json` the figures' descriptions and `notes` (lines the page
    shows), `/positions/K` figure K's
    positions as little-endian float32 `(frames, joints, 3)`, `/audio/K` its speech file.
    A request whose Host header is not this server's (`127.0.0.1:PORT`, `localhost:PORT` or
    `host:PORT`: a page of another site that rebound its name to this address; any Host for a
    `host` of every address, 0.0.0.0 or ::, which serves anyone who reaches it anyway) gets 421; a
    connection that sends nothing for `timeout_s` is closed. InputError (one line) for a port that
    is not a whole number within 0..65535, or in use, or that cannot be bound."""

    daemon_threads = True

    def __init__(
        self, figures: list[Figure], host: str, port: int, notes: Sequence[str] = (), timeout_s: float = 10.0
    ) -> None:
        self.figures = figures
        self.notes = list(notes)
        self.timeout_s = timeout_s
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= MAX_PORT:
            raise InputError(f"port={port!r}: must be a whole number within 0..{MAX_PORT} (0: any free port)")
        if not isinstance(host, str) or not host:
            raise InputError(f"host={host!r}: must be an address or a name, such as 127.0.0.1 or ::1")
        self.address_family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            super().__init__((host, port), ViewerHandler)
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                raise InputError(
                    f"{host}:{port}: the port is in use (give another, port=0 picks a free one)"
                ) from None
            raise InputError(f"{host}:{port}: cannot listen: {error.strerror or error}") from None
        bound = self.server_address[1]
        names = {"127.0.0.1", "localhost", f"[{host}]" if ":" in host else host.lower()}
        # Every address (0.0.0.0): served to whoever reaches it by any name, so no Host to check.
        self.hosts = None if any_address(host) else {f"{name}:{bound}" for name in names}

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        return f"http://[{host}]:{port}/" if ":" in host else f"http://{host}:{port}/"

    def start(self) -> threading.Thread:
        """Serve on a daemon thread until `shutdown()`; the thread."""
        thread = threading.Thread(target=self.serve_forever, name="gesture-view", daemon=True)
        thread.start()
        return thread


class ViewerHandler(BaseHTTPRequestHandler):
    """GET requests of the viewer page; 404 for anything else it does not know."""

    server: ViewerServer

    def setup(self) -> None:
        self.timeout = self.server.timeout_s  # read by StreamRequestHandler.setup: the socket's timeout
        super().setup()

    def do_GET(self) -> None:  # noqa: N802 (the standard library's name)
        if self.server.hosts is not None and self.headers.get("Host", "").lower() not in self.server.hosts:
            self.send_error(HTTPStatus.MISDIRECTED_REQUEST, "not this server's Host")
            return
        route = self.path.split("?", 1)[0]
        figures = self.server.figures
        if route == "/figures.json":
            body = json.dumps(
                {"figures": [figure.summary() for figure in figures], "notes": self.server.notes}
            ).encode()
            self._send(body, "application/json")
        elif (index := _index(route, "/positions/", len(figures))) is not None:
            self._send(figures[index].positions.astype("<f4").tobytes(), "application/octet-stream")
        elif (index := _index(route, "/audio/", len(figures))) is not None and figures[index].audio:
            self._send(figures[index].audio.read_bytes(), "audio/wav")
        else:
            found = page_file(VIEWER_PAGE if route == "/" else route.removeprefix("/static/"))
            if found is None or not (route == "/" or route.startswith("/static/")):
                self.send_error(HTTPStatus.NOT_FOUND)
            else:
                self._send(*found)

    def _send(self, body: bytes, content_type: str) -> None:
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, format: str, *args) -> None:  # noqa: A002 (the standard library's name)
        log.debug("%s " + format, self.address_string(), *args)


def _index(route: str, prefix: str, count: int) -> int | None:
    """K of `PREFIXK` when it is a figure's index below `count`; else None."""
    tail = route.removeprefix(prefix)
    if route == tail or not (tail.isascii() and tail.isdigit()) or int(tail) >= count:
        return None
    return int(tail)
