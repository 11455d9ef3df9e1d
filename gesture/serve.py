"""`python -m gesture.serve checkpoint=PATH [host=127.0.0.1] [port=8765]`: motion over a WebSocket, live.

Composes `conf/serve.yaml`, loads a streaming checkpoint once (`gesture.streaming`) and serves any
number of clients at once with the protocol of `gesture.streaming.protocol`: a JSON header, then
binary PCM chunks in; the BVH hierarchy, then JSON pose frames out. Each connection has its own
stream in one `StreamScheduler`, freed when it closes (also mid-stream). The streams are stepped
together in ticks on a cadence (`Ticks`: one batch through the encoder, the decoder and the BVH
values, each stream's share of audio capped), computed in a worker thread so that the server
keeps answering meanwhile. A connection's messages are read as they arrive (up to `read_ahead_s`
seconds of audio ahead of its sent frames) and its frames sent as ticks step them, so that a tick
takes all the audio that came since the last one. Bad input (a malformed header, an unknown
format, an oversized message, no message for `idle_timeout_s`) gets an error message, after the
frames of the messages before it, and a close, as does a connection beyond `max_connections`;
other streams go on. One log line per connection says what it streamed, its frames' lateness and
whether it fell behind real time (the WebSocket library's own open and close lines are silenced);
Ctrl-C stops the server. docs/streaming.md describes the protocol and its limits.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import torch
from omegaconf import DictConfig
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed, WebSocketException

from gesture.cli import command
from gesture.errors import InputError
from gesture.streaming import StreamingModel, StreamScheduler, load_streaming_model
from gesture.streaming.lateness import fell_behind
from gesture.streaming.protocol import (
    StreamHeader,
    StreamLimits,
    error_message,
    frames_message,
    hierarchy_message,
    parse_header,
)

log = logging.getLogger(__name__)
LIBRARY_LOG = logging.getLogger(f"{__name__}.websockets")
"""The WebSocket library's logger: warnings and errors only (its INFO lines repeat our connection lines)."""
LIBRARY_LOG.setLevel(logging.WARNING)

# WebSocket close codes (RFC 6455): unsupported data, policy violation, message too big, try again later.
UNSUPPORTED, POLICY, TOO_BIG, TRY_LATER = 1003, 1008, 1009, 1013
CLOSE_REASON_BYTES = 123
"""The most UTF-8 bytes of a close frame's reason (RFC 6455: 125 bytes of payload, 2 of them the code)."""


@dataclass(frozen=True)
class ServeSettings:
    """Limits of one server (conf/serve.yaml): message sizes in bytes (over `max_message_bytes` an
    error message, over `unread_message_bytes` the library's close), seconds a client may stay
    silent, what a stream may ask for and send, the tick cadence and each stream's share of a tick
    (seconds of audio), the connections served at once, the messages the library holds unread per
    connection, the seconds of a connection's audio read ahead of its sent frames, the seconds a
    closing handshake may take, and the growth of a connection's lag behind its speech (s) that
    its log line calls falling behind real time."""

    max_message_bytes: int
    unread_message_bytes: int
    idle_timeout_s: float
    limits: StreamLimits
    tick_s: float
    max_tick_audio_s: float
    max_connections: int
    max_queue: int
    read_ahead_s: float
    min_message_s: float
    close_timeout_s: float
    behind_s: float

    def __post_init__(self) -> None:
        if self.unread_message_bytes < self.max_message_bytes:
            raise InputError(
                f"unread_message_bytes ({self.unread_message_bytes}) must be at least max_message_bytes "
                f"({self.max_message_bytes})"
            )
        limits = self.limits
        positive = {
            "tick_ms": self.tick_s * 1e3, "max_tick_audio_s": self.max_tick_audio_s,
            "min_message_s": self.min_message_s, "idle_timeout_s": self.idle_timeout_s,
            "close_timeout_s": self.close_timeout_s, "max_connections": self.max_connections,
            "max_queue": self.max_queue, "max_message_bytes": self.max_message_bytes,
            "max_message_s": limits.max_message_s, "max_amplitude": limits.max_amplitude,
            "min_sample_rate": limits.min_sample_rate, "max_channels": limits.max_channels,
        }  # fmt: skip
        for key, value in positive.items():
            if not (value > 0 and math.isfinite(value)):
                raise InputError(f"{key} must be a number above 0, got {value:g}")
        if limits.max_sample_rate < limits.min_sample_rate:
            raise InputError(
                f"max_sample_rate ({limits.max_sample_rate}) must be at least min_sample_rate "
                f"({limits.min_sample_rate})"
            )
        if self.min_message_s > self.max_tick_audio_s:
            raise InputError(
                f"min_message_s ({self.min_message_s:g}) must be at most max_tick_audio_s "
                f"({self.max_tick_audio_s:g}): a tick must take more than one message"
            )
        if not self.behind_s >= 0:
            raise InputError(f"behind_s must be at least 0, got {self.behind_s:g}")
        if not self.read_ahead_s >= self.max_tick_audio_s:
            raise InputError(
                f"read_ahead_s ({self.read_ahead_s:g}) must be at least max_tick_audio_s "
                f"({self.max_tick_audio_s:g}): with less read ahead a tick cannot take its share and a "
                "real-time client falls behind"
            )


@dataclass
class _Connection:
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
        lag behind the speech grew by over `behind_s` from the first quarter of the frames to the
        last (the stream fell behind real time: the server stepped it, or the client sent it, slower
        than it was spoken), and how the connection ended."""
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


class _Refusal(Exception):
    """Bad input from a client: `message` is sent, then the connection closes with `code`."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class _Message:
    """One audio message of a stream waiting in `Ticks`: its samples (None: the stream's end), how
    many of them ticks have taken, and the future its frames go to once all are taken."""

    samples: np.ndarray | None
    future: asyncio.Future
    taken: int = 0


class Ticks:
    """Runs a `StreamScheduler`'s ticks one at a time in a worker thread, on a cadence.

    `submit(id, chunk)` queues a stream's audio message and gives the future of its frames, done once
    ticks have taken all of it; a stream may have any number of messages queued. A tick starts
    `tick_s` after the previous one started (at once if that time has passed) and takes every
    stream's queued audio, at most `max_tick_audio_s` seconds of each: streams whose chunks arrive
    out of phase are stepped together, a stream that fell behind catches up at up to
    `max_tick_audio_s / tick_s` times real time, and a stream that sends faster than real time gets
    its audio stepped a tick's share at a time, the rest left queued, so that it cannot make the
    others' ticks long; a message counts as at least `min_message_s` of audio against that share,
    so that a flood of tiny (or empty) messages is held back as audio is. A message's frames are
    those that came out since the stream's previous message completed. Streams open (`open`) and
    close (`close`) on the event loop; a stream closed while a tick computes is freed once it has."""

    def __init__(
        self, scheduler: StreamScheduler, tick_s: float, max_tick_audio_s: float, min_message_s: float
    ) -> None:
        self.scheduler = scheduler
        self.tick_s = tick_s
        self.max_tick_audio_s = max_tick_audio_s
        self.min_message_s = min_message_s
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="gesture-ticks")
        self._queues: dict[int, deque[_Message]] = {}
        self._kept: dict[int, list[np.ndarray]] = {}
        self._closing: list[int] = []
        self._running: asyncio.Task | None = None
        self._last_start = -math.inf
        self._idle = asyncio.Event()  # set while no tick computes
        self._idle.set()

    async def open(self, sample_rate: int) -> int:
        """A new stream of the scheduler (InputError for a bad rate), opened between ticks."""
        while not self._idle.is_set():
            await self._idle.wait()
        return self.scheduler.open(sample_rate)

    def submit(self, stream_id: int, chunk: np.ndarray | None) -> asyncio.Future:
        """Queue `chunk` (samples; None: the stream's end, after which it is closed) behind the
        stream's other messages; the future gives the frames `(n, channels)` that came out once all
        of it was stepped."""
        future = asyncio.get_running_loop().create_future()
        self._queues.setdefault(stream_id, deque()).append(_Message(chunk, future))
        if self._running is None:
            self._running = asyncio.create_task(self._run())
        return future

    def close(self, stream_id: int) -> None:
        """Free a stream's state and queue, now or (its state) after the tick that is computing."""
        self._queues.pop(stream_id, None)
        self._kept.pop(stream_id, None)
        if self._idle.is_set():
            self.scheduler.close(stream_id)
        else:
            self._closing.append(stream_id)

    def _take(self) -> tuple[dict[int, np.ndarray | None], dict[int, int]]:
        """The next tick: each stream's queued audio up to `max_tick_audio_s` (None: its end), and how
        many of its messages the tick completes."""
        chunks, completed = {}, {}
        for stream_id, queue in self._queues.items():
            if not queue or stream_id not in self.scheduler.streams:
                continue
            if queue[0].samples is None:
                chunks[stream_id], completed[stream_id] = None, 1
                continue
            rate = self.scheduler.streams[stream_id].sample_rate
            budget = max(1, round(self.max_tick_audio_s * rate))
            floor = round(self.min_message_s * rate)
            pieces, done = [], 0
            for message in queue:
                if message.samples is None or budget <= 0:
                    break
                take = min(message.samples.shape[0] - message.taken, budget)
                pieces.append(message.samples[message.taken : message.taken + take])
                message.taken += take
                budget -= take
                if message.taken < message.samples.shape[0]:
                    break
                budget -= max(0, floor - message.samples.shape[0])  # a short message costs the floor
                done += 1
            chunks[stream_id], completed[stream_id] = np.concatenate(pieces), done
        return chunks, completed

    def _deliver(self, frames: dict[int, np.ndarray], completed: dict[int, int]) -> None:
        """Hand each stream's new frames to the messages the tick completed (all to the first)."""
        for stream_id, values in frames.items():
            queue = self._queues.get(stream_id)
            if queue is None:  # closed while the tick computed
                continue
            kept = self._kept.setdefault(stream_id, [])
            kept.append(values)
            for _ in range(completed[stream_id]):
                message = queue.popleft()
                if not message.future.done():  # done: its handler was cancelled
                    message.future.set_result(np.concatenate(kept))
                kept[:] = [values[:0]]
            if not queue and stream_id not in self.scheduler.streams:
                self._queues.pop(stream_id)
                self._kept.pop(stream_id, None)

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        try:
            while any(self._queues.values()):
                # sleep(0) when behind still lets `open` in between back-to-back ticks
                await asyncio.sleep(max(0.0, self._last_start + self.tick_s - time.perf_counter()))
                self._last_start = time.perf_counter()
                chunks, completed = self._take()
                if not chunks:
                    continue
                self._idle.clear()
                try:
                    frames = await loop.run_in_executor(self.pool, self.scheduler.step, chunks)
                except Exception as error:  # a bug: every stream of the tick reports it
                    for stream_id in chunks:
                        for message in self._queues.pop(stream_id, ()):
                            if not message.future.done():
                                message.future.set_exception(error)
                else:
                    self._deliver(frames, completed)
                finally:
                    self._idle.set()
                    for stream_id in self._closing:
                        self.scheduler.close(stream_id)
                    self._closing.clear()
        finally:
            self._running = None


@dataclass
class _Pending:
    """A connection's message read but not answered yet: the future of its frames, when it was read
    (perf_counter seconds), its audio's seconds and whether it is the end message; or, in its
    place, the refusal of a bad message (sent once the frames of the messages before it are)."""

    frames: asyncio.Future | None
    arrived: float
    seconds: float
    end: bool = False
    refusal: _Refusal | None = None


class _Outbox:
    """A connection's messages between their reading and their frames' sending, in order, and the
    read-ahead: the reader waits while the messages hold `read_ahead_s` seconds of audio or more,
    each counting at least `min_message_s`."""

    def __init__(self, read_ahead_s: float, min_message_s: float) -> None:
        self.read_ahead_s = read_ahead_s
        self.min_message_s = min_message_s
        self._pending: asyncio.Queue[_Pending] = asyncio.Queue()
        self._held_s = 0.0
        self._room = asyncio.Event()
        self._room.set()

    def put(self, pending: _Pending) -> None:
        self._pending.put_nowait(pending)
        self._hold(self._cost(pending))

    def sent(self, pending: _Pending) -> None:
        self._hold(-self._cost(pending))

    def _cost(self, pending: _Pending) -> float:
        """Seconds a message holds of the read-ahead: its audio's, at least `min_message_s`."""
        return max(pending.seconds, self.min_message_s)

    async def room(self) -> None:
        """Return once less than `read_ahead_s` seconds of audio are held."""
        while not self._room.is_set():
            await self._room.wait()

    async def next(self) -> _Pending:
        """The oldest message not yet handed out, once there is one."""
        return await self._pending.get()

    def _hold(self, seconds: float) -> None:
        self._held_s += seconds
        if self._held_s < self.read_ahead_s:
            self._room.set()
        else:
            self._room.clear()


class StreamingServer:
    """Serves `model` to every client that connects (see the module docstring)."""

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

    async def handle(self, connection: ServerConnection) -> None:
        """One client, from its header to its close."""
        host, port = connection.remote_address[:2]
        record = _Connection(f"{host}:{port}")
        if self.active >= self.settings.max_connections:
            message = f"the server is full (max_connections={self.settings.max_connections}); try later"
            await self._refuse(connection, message, TRY_LATER)
            log.info("%s: refused: %s", record.peer, message)
            return
        self.active += 1
        self.connections.add(connection)
        try:
            outcome = await self._stream(connection, record)
        except _Refusal as refusal:
            outcome = f"refused: {refusal}"
            await self._refuse(connection, str(refusal), refusal.code)
        except _Dropped as dropped:
            outcome = f"dropped: {dropped}"
        except ConnectionClosed as closed:
            outcome = _closed(closed)
        except Exception as error:  # a bug: report it to the client and the log, keep serving the others
            log.exception("%s: stream failed", record.peer)
            outcome = f"failed: {error}"
            await self._refuse(connection, f"internal error: {error}", 1011)
        finally:
            self.active -= 1
            self.connections.discard(connection)
        log.info("%s", record.summary(outcome, self.settings.behind_s))

    async def _stream(self, connection: ServerConnection, record: _Connection) -> str:
        try:
            header = parse_header(await self._receive(connection), self.settings.limits)
        except InputError as error:
            raise _Refusal(str(error), POLICY) from None
        record.sample_rate = header.sample_rate
        try:
            stream_id = await self.ticks.open(header.sample_rate)
        except InputError as error:
            raise _Refusal(str(error), POLICY) from None
        try:
            return await self._frames(connection, record, header, stream_id)
        finally:
            self.ticks.close(stream_id)

    async def _frames(
        self, connection: ServerConnection, record: _Connection, header: StreamHeader, stream_id: int
    ) -> str:
        """The audio messages of an open stream in, its frames out, up to its end message: one task
        reads messages into the ticks' queue as they arrive, another sends each message's frames
        once they are stepped, so that ticks take all the audio that arrived since the last."""
        latency_s = self.model.latency_s(header.sample_rate)
        await self._send_within(connection, hierarchy_message(self.model.template, self.model.fps, latency_s))
        outbox = _Outbox(self.settings.read_ahead_s, self.settings.min_message_s)
        tasks = [
            asyncio.create_task(self._read(connection, record, header, stream_id, outbox)),
            asyncio.create_task(self._send(connection, record, outbox)),
        ]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_EXCEPTION)
        finally:
            for task in tasks:
                task.cancel()
            ended = await asyncio.gather(*tasks, return_exceptions=True)
        for result in ended:  # a closed connection (either task) or a refusal (the sender's, in order)
            if isinstance(result, Exception):
                raise result
        return "finished"

    async def _read(
        self,
        connection: ServerConnection,
        record: _Connection,
        header: StreamHeader,
        stream_id: int,
        outbox: _Outbox,
    ) -> None:
        """Read a stream's messages up to its end message, each into the ticks' queue and `outbox`
        at once, while `outbox` holds less than its read-ahead of audio. A bad message goes into
        `outbox` as its refusal, and reading stops."""
        try:
            while True:
                await outbox.room()
                message = await self._receive(connection)
                arrived = time.perf_counter()
                if isinstance(message, str):
                    self._check_end(message)
                    outbox.put(_Pending(self.ticks.submit(stream_id, None), arrived, 0.0, end=True))
                    return
                samples, seconds = self._samples(header, message)
                record.read(samples.shape[0], seconds, arrived)
                outbox.put(_Pending(self.ticks.submit(stream_id, samples), arrived, seconds))
        except _Refusal as refusal:
            outbox.put(_Pending(None, time.perf_counter(), 0.0, refusal=refusal))

    def _samples(self, header: StreamHeader, message: bytes) -> tuple[np.ndarray, float]:
        """An audio message's mono float32 samples and its seconds; _Refusal when it is bad."""
        seconds = header.duration_s(message)
        if seconds > self.settings.limits.max_message_s:
            raise _Refusal(
                f"an audio message of {seconds:.3g} s is over the limit of "
                f"{self.settings.limits.max_message_s:g} s (max_message_s); send smaller chunks",
                TOO_BIG,
            )
        try:
            return header.samples(message, self.settings.limits.max_amplitude), seconds
        except InputError as error:
            raise _Refusal(str(error), UNSUPPORTED) from None

    async def _send(self, connection: ServerConnection, record: _Connection, outbox: _Outbox) -> None:
        """Send each message's frames in order as ticks step them; after the end message's, the
        end reply and the close; at a refusal, raise it."""
        chunk = 0
        while True:
            pending = await outbox.next()
            if pending.refusal is not None:
                raise pending.refusal
            values = await pending.frames
            await self._send_within(connection, frames_message(chunk, record.frames, self.model.fps, values))
            record.sent(values.shape[0], pending.arrived, self.model.fps, pending.end)
            outbox.sent(pending)
            chunk += 1
            if pending.end:
                await self._send_within(connection, json.dumps({"type": "end", "frames": record.frames}))
                await self._close(connection, 1000, "")
                return

    async def _send_within(self, connection: ServerConnection, message: str) -> None:
        """Send `message`; a client that reads nothing for `idle_timeout_s` (its socket full) is
        dropped: its connection is aborted, and _Dropped says so."""
        try:
            async with asyncio.timeout(self.settings.idle_timeout_s):
                await connection.send(message)
        except TimeoutError:
            connection.transport.abort()
            raise _Dropped(
                f"the client read no reply for {self.settings.idle_timeout_s:g} s (idle_timeout_s)"
            ) from None

    async def _receive(self, connection: ServerConnection) -> str | bytes:
        """The next message, within the idle timeout and the size limit."""
        try:
            message = await asyncio.wait_for(connection.recv(), self.settings.idle_timeout_s)
        except TimeoutError:
            raise _Refusal(
                f"no message for {self.settings.idle_timeout_s:g} s (idle_timeout_s)", POLICY
            ) from None
        if len(message) > self.settings.max_message_bytes:
            raise _Refusal(
                f"a message of {len(message)} bytes is over the limit of {self.settings.max_message_bytes} "
                "(max_message_bytes); send smaller chunks",
                TOO_BIG,
            )
        return message

    @staticmethod
    def _check_end(message: str) -> None:
        try:
            ending = json.loads(message).get("type") == "end"
        except (json.JSONDecodeError, AttributeError):
            ending = False
        if not ending:
            raise _Refusal('after the header, text messages must be {"type": "end"}', POLICY)

    async def _refuse(self, connection: ServerConnection, message: str, code: int) -> None:
        """Send `message` as an error, then close with `code` (`_close`)."""
        try:
            await self._send_within(connection, error_message(message))
        except (ConnectionClosed, _Dropped):
            return
        await self._close(connection, code, message)

    async def _close(self, connection: ServerConnection, code: int, reason: str) -> None:
        """Close with `code` and `reason` (cut to what a close frame holds), reading and dropping
        what the client still sends meanwhile, so that its close frame, behind audio that nobody
        reads any more, arrives; after `close_timeout_s` the connection is aborted."""

        async def drain() -> None:
            with contextlib.suppress(ConnectionClosed):
                async for _ in connection:
                    pass

        draining = asyncio.create_task(drain())
        try:
            async with asyncio.timeout(self.settings.close_timeout_s):
                await connection.close(code, close_reason(reason))
        except (TimeoutError, WebSocketException):
            connection.transport.abort()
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


def _setting(cfg: DictConfig, key: str, kind: type[int] | type[float]) -> int | float:
    """`cfg[key]` as `kind`; InputError naming the key when it is missing or not such a number."""
    value = cfg.get(key)
    if value is None:
        raise InputError(f"{key} is not set: conf/serve.yaml has every setting of the server")
    if isinstance(value, bool):
        raise InputError(f"{key}={value!r} is not a number")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{key}={value!r} is not a number") from None
    if kind is int and not number.is_integer():
        raise InputError(f"{key}={value!r} must be a whole number")
    return kind(number)


def settings_from(cfg: DictConfig) -> ServeSettings:
    """The server's settings from its config (conf/serve.yaml); InputError naming a bad one."""
    limits = StreamLimits(
        min_sample_rate=_setting(cfg, "min_sample_rate", int),
        max_sample_rate=_setting(cfg, "max_sample_rate", int),
        max_channels=_setting(cfg, "max_channels", int),
        max_message_s=_setting(cfg, "max_message_s", float),
        max_amplitude=_setting(cfg, "max_amplitude", float),
    )
    return ServeSettings(
        max_message_bytes=_setting(cfg, "max_message_bytes", int),
        unread_message_bytes=_setting(cfg, "unread_message_bytes", int),
        idle_timeout_s=_setting(cfg, "idle_timeout_s", float),
        limits=limits,
        tick_s=_setting(cfg, "tick_ms", float) / 1000,
        max_tick_audio_s=_setting(cfg, "max_tick_audio_s", float),
        max_connections=_setting(cfg, "max_connections", int),
        max_queue=_setting(cfg, "max_queue", int),
        read_ahead_s=_setting(cfg, "read_ahead_s", float),
        min_message_s=_setting(cfg, "min_message_s", float),
        close_timeout_s=_setting(cfg, "close_timeout_s", float),
        behind_s=_setting(cfg, "behind_s", float),
    )


async def serve_until_stopped(cfg: DictConfig) -> None:
    threads = _setting(cfg, "threads", int)
    if threads < 1:
        raise InputError(f"threads must be at least 1, got {threads}")
    torch.set_num_threads(threads)
    settings = settings_from(cfg)
    model = load_streaming_model(cfg.checkpoint, cfg.decoder_weights)
    server = StreamingServer(model, settings)
    async with await server.start(cfg.host, cfg.port) as listening:
        port = listening.sockets[0].getsockname()[1]
        log.info(
            "serving %s on ws://%s:%d (algorithmic latency %.3f s at %d Hz, more at other rates)",
            cfg.checkpoint, cfg.host, port, model.algorithmic_latency_s, model.sample_rate,
        )  # fmt: skip
        try:
            await listening.serve_forever()
        finally:
            await server.shut_down(listening)


def serve_until_interrupted(cfg: DictConfig) -> None:
    """Serve until Ctrl-C, which stops the server with a log line instead of a traceback."""
    try:
        asyncio.run(serve_until_stopped(cfg))
    except KeyboardInterrupt:
        log.info("stopped (Ctrl-C)")


main = command("serve")(serve_until_interrupted)


if __name__ == "__main__":
    main()
