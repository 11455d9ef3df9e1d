"""The streaming WebSocket server: one checkpoint served to many clients at once (docs/streaming.md)."""

from __future__ import annotations

import asyncio
import contextlib
import logging

from websockets.asyncio.server import Server, ServerConnection, serve

from gesture.streaming.connection import Connection
from gesture.streaming.model import StreamingModel
from gesture.streaming.protocol import INTERNAL_ERROR, TRY_LATER
from gesture.streaming.scheduler import StreamScheduler
from gesture.streaming.settings import ServeSettings
from gesture.streaming.ticks import Ticks

log = logging.getLogger(__name__)
LIBRARY_LOG = log.getChild("websockets")
"""The WebSocket library's logger: warnings and errors only (its INFO lines repeat our connection lines)."""
LIBRARY_LOG.setLevel(logging.WARNING)


class StreamingServer:
    """Serves `model` to every client that connects, each its own stream of one `Ticks`, within
    `settings`; one log line per connection (`ConnectionRecord.summary`)."""

    def __init__(self, model: StreamingModel, settings: ServeSettings) -> None:
        self.model = model
        self.settings = settings
        self.ticks = Ticks(
            StreamScheduler(model), settings.tick_s, settings.max_tick_audio_s, settings.min_message_s
        )
        self.active = 0
        self.connections: set[ServerConnection] = set()

    async def start(self, host: str, port: int) -> Server:
        """Listen on `host:port` (port 0: any free port; `Server.sockets` says which)."""
        return await serve(
            self.handle,
            host,
            port,
            max_size=self.settings.unread_message_bytes,
            max_queue=self.settings.max_queue,
            ping_interval=None,
            close_timeout=self.settings.close_timeout_s,
            logger=LIBRARY_LOG,
        )

    async def shut_down(self, listening: Server) -> None:
        """Stop listening and close every connection (1001); those still open after
        `close_timeout_s` (a client that reads nothing) are aborted."""
        listening.close()
        try:
            async with asyncio.timeout(self.settings.close_timeout_s):
                await listening.wait_closed()
        except TimeoutError:
            for connection in list(self.connections):
                connection.transport.abort()
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(self.settings.close_timeout_s):
                    await listening.wait_closed()

    async def handle(self, websocket: ServerConnection) -> None:
        """One client, from its header to its close, then its log line; one beyond
        `max_connections` is refused (1013), and a bug is reported to it (1011) and logged."""
        connection = Connection(websocket, self.model, self.ticks, self.settings)
        peer = connection.record.peer
        if self.active >= self.settings.max_connections:
            message = f"the server is full (max_connections={self.settings.max_connections}); try later"
            await connection.refuse(message, TRY_LATER)
            log.info("%s: refused: %s", peer, message)
            return
        self.active += 1
        self.connections.add(websocket)
        try:
            outcome = await connection.serve()
        except Exception as error:  # a bug: report it to the client and the log, keep serving the others
            log.exception("%s: stream failed", peer)
            outcome = f"failed: {error}"
            await connection.refuse(f"internal error: {error}", INTERNAL_ERROR)
        finally:
            self.active -= 1
            self.connections.discard(websocket)
        log.info("%s", connection.record.summary(outcome, self.settings.behind_s))
