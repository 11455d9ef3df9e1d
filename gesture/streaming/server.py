"""The streaming WebSocket server: one checkpoint served to many clients at once (docs/streaming.md)."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import sys
from collections import Counter
from http import HTTPStatus

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.http11 import Request, Response

from gesture.streaming.access import (
    AccessPolicy,
    any_address,
    beyond_loopback,
    origin_of,
    read_token,
    tls_context,
)
from gesture.streaming.connection import Connection
from gesture.streaming.logs import LineLimiter
from gesture.streaming.model import StreamingModel
from gesture.streaming.protocol import INTERNAL_ERROR, TRY_LATER, excerpt
from gesture.streaming.scheduler import StreamScheduler
from gesture.streaming.settings import ServeSettings
from gesture.streaming.ticks import Ticks
from gesture.web.live_route import live_page_response

log = logging.getLogger(__name__)


def _loopback_origin(origin: str) -> bool:
    """Whether an `allowed_origins` entry names a loopback host (localhost, 127.0.0.1, [::1])."""
    host = origin.split("://", 1)[-1].rsplit(":", 1)[0].strip("[]")
    return not beyond_loopback(host)


LIBRARY_LOG = log.getChild("websockets")
"""The WebSocket library's logger: warnings and errors only (its INFO lines repeat our connection lines)."""
LIBRARY_LOG.setLevel(logging.WARNING)
TRACEBACK_SHARE = 10
"""A bug's traceback is logged at most at 1 / TRACEBACK_SHARE of log_lines_per_s (after a burst of
log_lines_burst); the others as one line each, within log_lines_per_s."""
GOING_AWAY = 1001
"""The close code of every connection when the server stops (RFC 6455: going away)."""


class StreamingServer:
    """Serves `model` to every client that connects, each its own stream of one `Ticks`, within
    `settings`; one log line per connection (`ConnectionRecord.summary`), those of connections that
    streamed under `log_min_audio_s` of audio at a bounded rate (`LineLimiter`). InputError for a token file or TLS files
    that cannot be read. Measures each accepted rate's algorithmic latency (`latencies`) at once, so
    that no connection waits for a resampler's probe."""

    def __init__(self, model: StreamingModel, settings: ServeSettings) -> None:
        self.model = model
        self.settings = settings
        self.ticks = Ticks(
            StreamScheduler(model), settings.tick_s, settings.max_tick_audio_s, settings.min_message_s
        )
        self.policy = AccessPolicy(settings.allowed_origins, read_token(settings.token, settings.token_file))
        self.tls = tls_context(settings.certfile, settings.keyfile)
        self.latencies = {rate: model.latency_s(rate) for rate in settings.sample_rates}
        self.lines = LineLimiter(settings.log_lines_burst, settings.log_lines_per_s)
        self.tracebacks = LineLimiter(settings.log_lines_burst, settings.log_lines_per_s / TRACEBACK_SHARE)
        self.active = 0
        self.peers: Counter[str] = Counter()
        self.connections: set[ServerConnection] = set()

    @property
    def scheme(self) -> str:
        return "wss" if self.tls else "ws"

    @property
    def page_scheme(self) -> str:
        """The live page's URL scheme (`gesture.web.live_route`): https with TLS, else http."""
        return "https" if self.tls else "http"

    async def start(self, host: str, port: int) -> Server:
        """Listen on `host:port` (port 0: any free port; `Server.sockets` says which); a warning when
        `host` serves beyond loopback without a token. The live page's own origin
        (`page_scheme://host:PORT`, and localhost's for a loopback host) is allowed whatever
        `allowed_origins` says; for a host of every address (0.0.0.0) it cannot be known: a warning
        when `allowed_origins` names no origin beyond loopback."""
        if beyond_loopback(host) and self.policy.token is None:
            log.warning(
                "host=%s serves beyond loopback without a token: anyone who reaches the port can stream "
                "(set token= or token_file=; docs/streaming.md, Access)",
                host,
            )
        listening = await serve(
            self.handle,
            host,
            port,
            max_size=self.settings.unread_message_bytes,
            max_queue=self.settings.max_queue,
            ping_interval=None,
            close_timeout=self.settings.close_timeout_s,
            logger=LIBRARY_LOG,
            process_request=self.check_origin,
            ssl=self.tls,
        )
        if listening is not None:
            self._allow_own_origin(host, listening.sockets[0].getsockname()[1])
        return listening

    def _allow_own_origin(self, host: str, port: int) -> None:
        """Allow the origin of the live page this server serves at `host:port` (`start`)."""
        if any_address(host):
            if not any(origin and not _loopback_origin(origin) for origin in self.settings.allowed_origins):
                log.warning(
                    "host=%s: the live page's origin is the address a browser uses to reach it; add it to "
                    "allowed_origins (allowed_origins=[null,\"%s://NAME:%d\"]) or the page is refused (HTTP 403)",
                    host, self.page_scheme, port,
                )  # fmt: skip
            return
        names = [host] + (["localhost", "127.0.0.1"] if not beyond_loopback(host) and ":" not in host else [])
        for name in names:
            self.policy.allow(origin_of(self.page_scheme, name, port))

    def check_origin(self, connection: ServerConnection, request: Request) -> Response | None:
        """A plain GET of the live page's files gets them (`live_page_response`). Else the opening
        handshake's Origin check: HTTP 403 (and a log line, within the rate) for an Origin that
        `allowed_origins` does not hold, or more than one Origin header; a bug: HTTP 500 and its
        traceback, within the rate (`_log_bug`), not the library's per request."""
        host, port = connection.remote_address[:2]
        try:
            page = live_page_response(connection, request)  # the live page's files (gesture.web), plain GETs
            if page is not None:
                return page
            origins = request.headers.get_all("Origin")
            if len(origins) > 1:
                why = f"{len(origins)} Origin headers (one at most)"
            elif self.policy.origin_allowed(origins[0] if origins else None):
                return None
            else:
                why = f"Origin {excerpt(origins[0], self.settings.excerpt_chars)} is not in allowed_origins"
            self._log_unproductive(f"{host}:{port}: refused: {why} (HTTP 403)")
            return connection.respond(
                HTTPStatus.FORBIDDEN, "this page's Origin is not allowed (allowed_origins)\n"
            )
        except Exception:  # a bug: one refusal, its traceback within the rate
            self._log_bug(f"{host}:{port}: the handshake's check failed")
            return connection.respond(
                HTTPStatus.INTERNAL_SERVER_ERROR, "internal error; see the server's log\n"
            )

    async def shut_down(self, listening: Server, why: str) -> None:
        """Stop listening and close every connection (1001, `why`), each handler writing its log
        line; connections still open after `close_timeout_s` are aborted. Then a final line."""
        served = len(self.connections)
        listening.close(code=GOING_AWAY, reason=why)
        try:
            async with asyncio.timeout(self.settings.close_timeout_s):
                await listening.wait_closed()
        except TimeoutError:
            for connection in list(self.connections):
                connection.transport.abort()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(self.settings.close_timeout_s):
                    await listening.wait_closed()
        left_out = f"; {self.lines.left_out} log lines left out" if self.lines.left_out else ""
        log.info("stopped: %d connections closed (%s)%s", served, why, left_out)

    async def handle(self, websocket: ServerConnection) -> None:
        """One client, from its header to its close, then its log line; one beyond `max_connections`
        or `max_connections_per_peer` is refused (1013), and a bug is reported to it (1011) and logged."""
        connection = Connection(websocket, self.model, self.ticks, self.settings, self.latencies, self.policy)
        host = str(websocket.remote_address[0])
        if (
            self.active >= self.settings.max_connections
            or self.peers[host] >= self.settings.max_connections_per_peer
        ):
            message = (
                f"the server is full (max_connections={self.settings.max_connections}); try later"
                if self.active >= self.settings.max_connections
                else f"{self.settings.max_connections_per_peer} connections from {host} are open "
                "(max_connections_per_peer); try later"
            )
            await connection.refuse(message, TRY_LATER)
            self._log_unproductive(f"{connection.record.peer}: refused: {message}")
            return
        self.active += 1
        self.peers[host] += 1
        self.connections.add(websocket)
        try:
            outcome = await connection.serve()
        except Exception as error:  # a bug: report it to the client and the log, keep serving the others
            self._log_bug(f"{connection.record.peer}: stream failed")
            outcome = f"failed: {type(error).__name__}"
            await connection.refuse(
                f"internal error ({type(error).__name__}); see the server's log", INTERNAL_ERROR
            )
        finally:
            self.active -= 1
            self.peers[host] -= 1
            if not self.peers[host]:
                del self.peers[host]
            self.connections.discard(websocket)
        line = connection.record.summary(outcome, self.settings.behind_s)
        if connection.record.seconds >= self.settings.log_min_audio_s:
            log.info("%s", line)
        else:
            self._log_unproductive(line)

    def _log_unproductive(self, line: str) -> None:
        """Log the line of a connection that streamed under `log_min_audio_s` of audio, unless over
        the rate (then counted)."""
        note = self.lines.allow()
        if note is not None:
            log.info("%s%s", line, note)

    def _log_bug(self, what: str) -> None:
        """Log the exception being handled: `what` and its traceback within `tracebacks`' rate, else
        `what` and the exception in one line within the line rate (`_log_unproductive`)."""
        note = self.tracebacks.allow()
        if note is not None:
            log.exception("%s%s", what, note.replace("log_lines_per_s", "tracebacks"))
            return
        error = sys.exc_info()[1]
        self._log_unproductive(
            f"{what}: {type(error).__name__}: {excerpt(str(error), self.settings.excerpt_chars)} "
            "(traceback left out: too many)"
        )
