"""One WebSocket client of the streaming server, from its header to its close (gesture.streaming.protocol)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from dataclasses import dataclass, field

import numpy as np
from websockets.asyncio.server import ServerConnection
from websockets.exceptions import ConnectionClosed, WebSocketException

from gesture.errors import InputError
from gesture.streaming.lateness import fell_behind
from gesture.streaming.model import StreamingModel
from gesture.streaming.outbox import Outbox, Pending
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
)
from gesture.streaming.settings import ServeSettings
from gesture.streaming.ticks import Ticks

CLOSE_REASON_BYTES = 123
"""The most UTF-8 bytes of a close frame's reason (RFC 6455: 125 bytes of payload, 2 of them the code)."""


@dataclass
class ConnectionRecord:
    """What one connection's log line reports: the audio read, the frames sent, each frame's lateness
    (seconds from the reading of the message whose reply carries it to that reply's sending) and its
    lag behind the speech it depicts (its sending minus `speech_start_s` plus its time; the end
    reply's frames, determined without look-ahead, are left out)."""

    peer: str
    samples: int = 0
    sample_rate: int = 0
    frames: int = 0
    lateness: list[float] = field(default_factory=list)
    lag: list[float] = field(default_factory=list)
    speech_start_s: float | None = None  # perf_counter when the first message's speech began

    def summary(self, outcome: str, behind_s: float) -> str:
        """The log line: what was streamed, the frames' lateness as p50 / p95 / max, whether their
        lag behind the speech grew by over `behind_s` seconds (`fell_behind`), and `outcome`."""
        audio = (
            f"{self.samples / self.sample_rate:.2f} s of audio at {self.sample_rate} Hz"
            if self.sample_rate
            else "no audio"
        )
        latency = "no frames"
        if self.lateness:
            p50, p95, top = np.percentile(np.array(self.lateness) * 1e3, [50, 95, 100])
            latency = f"frame lateness p50 {p50:.1f} ms, p95 {p95:.1f} ms, max {top:.1f} ms"
            if fell_behind(np.array(self.lag), behind_s):
                latency += " (fell behind real time)"
        return f"{self.peer}: {audio}, {self.frames} frames, {latency}; {outcome}"

    def read(self, samples: int, seconds: float, arrived: float) -> None:
        """Count an audio message of `samples` (`seconds` long) read at `arrived` (perf_counter s)."""
        if self.speech_start_s is None:
            self.speech_start_s = arrived - seconds
        self.samples += samples

    def sent(self, frames: int, arrived: float, fps: int, final: bool) -> None:
        """Count `frames` sent now, in the reply to a message read at `arrived` (`final`: the end's)."""
        now = time.perf_counter()
        self.lateness += [now - arrived] * frames
        if not final and self.speech_start_s is not None:
            times = (self.frames + np.arange(frames)) / fps
            self.lag += list(now - (self.speech_start_s + times))
        self.frames += frames


class _Dropped(Exception):
    """A client that stopped reading: its connection is aborted, without an error message."""


class Connection:
    """One client: its stream in `ticks`, served within `settings`' limits; `record` is its log line."""

    def __init__(
        self, websocket: ServerConnection, model: StreamingModel, ticks: Ticks, settings: ServeSettings
    ) -> None:
        self.websocket = websocket
        self.model = model
        self.ticks = ticks
        self.settings = settings
        host, port = websocket.remote_address[:2]
        self.record = ConnectionRecord(f"{host}:{port}")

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
        try:
            header = parse_header(await self._receive(), self.settings)
        except InputError as error:
            raise Refusal(str(error), POLICY) from None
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
        latency_s = self.model.latency_s(header.sample_rate)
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
        at once, while `outbox` has room. A bad message goes into `outbox` as its refusal, and
        reading stops."""
        try:
            while True:
                await outbox.room()
                message = await self._receive()
                arrived = time.perf_counter()
                if isinstance(message, str):
                    _check_end(message)
                    outbox.put(Pending(self.ticks.submit(stream_id, None), arrived, 0.0, end=True))
                    return
                samples, seconds = self._samples(header, message)
                self.record.read(samples.shape[0], seconds, arrived)
                outbox.put(Pending(self.ticks.submit(stream_id, samples), arrived, seconds))
        except Refusal as refusal:
            outbox.put(Pending(None, time.perf_counter(), 0.0, refusal=refusal))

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

    async def _receive(self) -> str | bytes:
        """The next message; Refusal after `idle_timeout_s` without one or when it is over
        `max_message_bytes`."""
        try:
            message = await asyncio.wait_for(self.websocket.recv(), self.settings.idle_timeout_s)
        except TimeoutError:
            raise Refusal(
                f"no message for {self.settings.idle_timeout_s:g} s (idle_timeout_s)", POLICY
            ) from None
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


def _check_end(message: str) -> None:
    """Refusal unless the text message `message` is the end message."""
    try:
        ending = json.loads(message).get("type") == "end"
    except (json.JSONDecodeError, AttributeError):
        ending = False
    if not ending:
        raise Refusal('after the header, text messages must be {"type": "end"}', POLICY)


def close_reason(reason: str) -> str:
    """`reason` cut to the 123 UTF-8 bytes a close frame holds, at a character boundary."""
    return reason.encode()[:CLOSE_REASON_BYTES].decode("utf-8", "ignore")


def _closed(closed: ConnectionClosed) -> str:
    """How a connection that closed mid-stream ended, for its log line: the client went away, or
    the WebSocket library closed it (a message over `unread_message_bytes`: 1009)."""
    if closed.sent is not None and (closed.rcvd is None or not closed.rcvd_then_sent):
        return f"closed by the server: {closed.sent.code} {closed.sent.reason}".rstrip()
    return "client disconnected mid-stream"
