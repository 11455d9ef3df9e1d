"""The server's tick scheduler: every stream's queued audio stepped together, one tick at a time."""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from gesture.streaming.scheduler import StreamScheduler


@dataclass
class QueuedMessage:
    """One audio message of a stream waiting in `Ticks`: its samples (None: the stream's end), how
    many of them ticks have taken, and the future its frames go to once all are taken."""

    samples: np.ndarray | None
    future: asyncio.Future
    taken: int = 0


class Ticks:
    """Runs a `StreamScheduler`'s ticks one at a time in a worker thread, one every `tick_s` seconds
    (at once when behind).

    `submit(id, chunk)` queues a stream's audio message and gives the future of its frames, done once
    ticks have taken all of it. A tick takes every stream's queued audio, at most `max_tick_audio_s`
    seconds of each (the rest waits for its next ticks), a message counting as at least
    `min_message_s`; a message's frames are those that came out since the stream's previous message
    completed. `open` and `close` run on the event loop; a stream closed while a tick computes is
    freed once it has. docs/streaming.md says why ("Protocol")."""

    def __init__(
        self, scheduler: StreamScheduler, tick_s: float, max_tick_audio_s: float, min_message_s: float
    ) -> None:
        self.scheduler = scheduler
        self.tick_s = tick_s
        self.max_tick_audio_s = max_tick_audio_s
        self.min_message_s = min_message_s
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="gesture-ticks")
        self._queues: dict[int, deque[QueuedMessage]] = {}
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
        self._queues.setdefault(stream_id, deque()).append(QueuedMessage(chunk, future))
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
