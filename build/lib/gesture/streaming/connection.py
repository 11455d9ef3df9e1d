"""One WebSocket client of the streaming server, from its header to its close (gesture.streaming.protocol)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Mapping

import numpy as np
from websockets.asyncio.server import ServerConnection
from websockets.exceptions import ConnectionClosed, WebSocketException

from gesture.errors import InputError
from gesture.streaming.access import AccessPolicy
from gesture.streaming.model import StreamingModel
from gesture.streaming.outbox import AudioAllowance, Outbox, Pending
from gesture.streaming.protocol import (
    POLICY,
    TOO_BIG,
    UNSUPPORTED,
    Refusal,
    StreamHeader,
    error_message,
    frames_message,
    hierarchy_message,
    parse_header,
    parse_json,
)
from gesture.streaming.record import ConnectionRecord, LagBlocks, LatenessHistogram
from gesture.streaming.settings import ServeSettings
from gesture.streaming.ticks import Ticks

CLOSE_REASON_BYTES = 123
"""The most UTF-8 bytes of a close frame's reason (RFC 6455: 125 bytes of payload, 2 of them the code)."""


class _Dropped(Exception):
    """A client that stopped reading: its connection is aborted, without an error message."""


class Connection:
    """One client: its stream in `ticks`, served within `settings`' limits and `policy`'s token;
    `latencies` the algorithmic latency (s) at each accepted rate; `record` is its log line."""

    def __init__(
        self,
        websocket: ServerConnection,
        model: StreamingModel,
        ticks: Ticks,
        settings: ServeSettings,
        latencies: Mapping[int, float],
        policy: AccessPolicy,
    ) -> None:
        self.websocket = websocket
        self.model = model
        self.ticks = ticks
        self.settings = settings
        self.latencies = latencies
        self.policy = policy
        host, port = websocket.remote_address[:2]
        self.record = ConnectionRecord(
            f"{host}:{port}",
            LatenessHistogram(settings.lateness_bins_per_decade),
            LagBlocks(settings.lag_blocks),
        )

    async def serve(self) -> str:
        """Stream until the end message, a refusal (sent, then the close), a dropped client or a
        closed connection; how it ended, for the log line. A bug raises."""
        try:
            return await self._stream()
        except Refusal as refusal:
            await self.refuse(str(refusal), refusal.code)
            return f"refused: {refusal}"
        except _Dropped as dropped:
            return f"dropped: {dropped}"
        except ConnectionClosed as closed:
            return _closed(closed)

    async def _stream(self) -> str:
        first = await self._receive(
            self.settings.header_timeout_s,
            f"no header for {self.settings.header_timeout_s:g} s (header_timeout_s)",
        )
        try:
            header = parse_header(first, self.settings)
        except InputError as error:
            raise Refusal(str(error), POLICY) from None
        if not self.policy.token_matches(header.token):
            raise Refusal("the header's token is missing or wrong (this server asks for one)", POLICY)
        self.record.sample_rate = header.sample_rate
        try:
            stream_id = await self.ticks.open(header.sample_rate)
        except InputError as error:
            raise Refusal(str(error), POLICY) from None
        try:
            return await self._frames(header, stream_id)
        finally:
            self.ticks.close(stream_id)

    async def _frames(self, header: StreamHeader, stream_id: int) -> str:
        """The hierarchy out, then the audio messages of an open stream in and their frames out, up to
        its end message: a reader task and a sender task, so that ticks take all the audio that
        arrived since the last. Raises what either task raised (the sender's refusal in order)."""
        latency_s = self.latencies[header.sample_rate]
        await self._send_within(hierarchy_message(self.model.template, self.model.fps, latency_s))
        outbox = Outbox(self.settings.read_ahead_s, self.settings.min_message_s)
        tasks = [
            asyncio.create_task(self._read(header, stream_id, outbox)),
            asyncio.create_task(self._send(outbox)),
        ]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_EXCEPTION)
        finally:
            for task in tasks:
                task.cancel()
            ended = await asyncio.gather(*tasks, return_exceptions=True)
        for result in ended:
            if isinstance(result, Exception):
                raise result
        return "finished"

    async def _read(self, header: StreamHeader, stream_id: int, outbox: Outbox) -> None:
        """Read a stream's messages up to its end message, each into the ticks' queue and `outbox`
        at once, while `outbox` has room. A bad message, or too little audio for the waits
        (`AudioAllowance`; waits for room do not count), goes into `outbox` as its refusal, and
        reading stops."""
        settings = self.settings
        allowance = AudioAllowance(settings.idle_timeout_s, settings.min_audio_fraction)
        too_little = (
            f"less than {settings.min_audio_fraction:g} of real time in audio (min_audio_fraction) with "
            f"pauses up to {settings.idle_timeout_s:g} s (idle_timeout_s): send silence while muted"
        )
        try:
            while True:
                await outbox.room()
                waiting = time.perf_counter()
                message = await self._receive(max(0.0, allowance.left_s), too_little)
                arrived = time.perf_counter()
                if isinstance(message, str):
                    self._check_end(message)
                    outbox.put(Pending(self.ticks.submit(stream_id, None), arrived, 0.0, end=True))
                    return
                samples, seconds = self._samples(header, message)
                allowance.waited(arrived - waiting, seconds)
                self.record.read(samples.shape[0], seconds, arrived)
                outbox.put(Pending(self.ticks.submit(stream_id, samples), arrived, seconds))
        except Refusal as refusal:
            outbox.put(Pending(None, time.perf_counter(), 0.0, refusal=refusal))

    def _check_end(self, message: str) -> None:
        """Refusal (1008) unless the text message `message` is the end message."""
        expected = 'after the header, text messages must be {"type": "end"}'
        try:
            ending = parse_json(message, self.settings)
        except InputError as error:
            raise Refusal(f"{expected}: {error}", POLICY) from None
        if not (isinstance(ending, dict) and ending.get("type") == "end"):
            raise Refusal(expected, POLICY)

    def _samples(self, header: StreamHeader, message: bytes) -> tuple[np.ndarray, float]:
        """An audio message's `(n,)` mono float32 samples and its seconds; Refusal when it is bad."""
        seconds = header.duration_s(message)
        if seconds > self.settings.max_message_s:
            raise Refusal(
                f"an audio message of {seconds:.3g} s is over the limit of "
                f"{self.settings.max_message_s:g} s (max_message_s); send smaller chunks",
                TOO_BIG,
            )
        try:
            return header.samples(message, self.settings.max_amplitude), seconds
        except InputError as error:
            raise Refusal(str(error), UNSUPPORTED) from None

    async def _send(self, outbox: Outbox) -> None:
        """Send each message's frames in order as ticks step them; after the end message's, the
        end reply and the close; at a refusal, raise it."""
        chunk = 0
        while True:
            pending = await outbox.next()
            if pending.refusal is not None:
                raise pending.refusal
            values = await pending.frames
            await self._send_within(frames_message(chunk, self.record.frames, self.model.fps, values))
            self.record.sent(values.shape[0], pending.arrived, self.model.fps, pending.end)
            outbox.sent(pending)
            chunk += 1
            if pending.end:
                await self._send_within(json.dumps({"type": "end", "frames": self.record.frames}))
                await self._close(1000, "")
                return

    async def _send_within(self, message: str) -> None:
        """Send `message`; a client that reads nothing for `idle_timeout_s` (its socket full) is
        dropped: its connection is aborted, and _Dropped says so."""
        try:
            async with asyncio.timeout(self.settings.idle_timeout_s):
                await self.websocket.send(message)
        except TimeoutError:
            self.websocket.transport.abort()
            raise _Dropped(
                f"the client read no reply for {self.settings.idle_timeout_s:g} s (idle_timeout_s)"
            ) from None

    async def _receive(self, timeout_s: float, late: str) -> str | bytes:
        """The next message; Refusal `late` (1008) after `timeout_s` without one, or when it is over
        `max_message_bytes`."""
        try:
            message = await asyncio.wait_for(self.websocket.recv(), timeout_s)
        except TimeoutError:
            raise Refusal(late, POLICY) from None
        if len(message) > self.settings.max_message_bytes:
            raise Refusal(
                f"a message of {len(message)} bytes is over the limit of {self.settings.max_message_bytes} "
                "(max_message_bytes); send smaller chunks",
                TOO_BIG,
            )
        return message

    async def refuse(self, message: str, code: int) -> None:
        """Send `message` as an error, then close with `code` (`_close`)."""
        try:
            await self._send_within(error_message(message))
        except (ConnectionClosed, _Dropped):
            return
        await self._close(code, message)

    async def _close(self, code: int, reason: str) -> None:
        """Close with `code` and `reason` (cut to what a close frame holds), reading and dropping
        what the client still sends meanwhile, so that its close frame, behind audio that nobody
        reads any more, arrives; after `close_timeout_s` the connection is aborted."""

        async def drain() -> None:
            with contextlib.suppress(ConnectionClosed):
                async for _ in self.websocket:
                    pass

        draining = asyncio.create_task(drain())
        try:
            async with asyncio.timeout(self.settings.close_timeout_s):
                await self.websocket.close(code, close_reason(reason))
        except (TimeoutError, WebSocketException):
            self.websocket.transport.abort()
        finally:
            draining.cancel()


def close_reason(reason: str) -> str:
    """`reason` cut to the 123 UTF-8 bytes a close frame holds, at a character boundary."""
    return reason.encode()[:CLOSE_REASON_BYTES].decode("utf-8", "ignore")


def _closed(closed: ConnectionClosed) -> str:
    """How a connection that closed mid-stream ended, for its log line: the client went away, or
    the WebSocket library closed it (a message over `unread_message_bytes`: 1009)."""
    if closed.sent is not None and (closed.rcvd is None or not closed.rcvd_then_sent):
        return f"closed by the server: {closed.sent.code} {closed.sent.reason}".rstrip()
    return "client disconnected mid-stream"
