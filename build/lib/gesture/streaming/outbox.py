"""A connection's back-pressure: its messages between their reading and their frames' sending."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from gesture.streaming.protocol import Refusal


@dataclass
class Pending:
    """A connection's message read but not answered yet: the future of its frames, when it was read
    (perf_counter seconds), its audio's seconds and whether it is the end message; or, in its
    place, the refusal of a bad message (sent once the frames of the messages before it are)."""

    frames: asyncio.Future | None
    arrived: float
    seconds: float
    end: bool = False
    refusal: Refusal | None = None


class Outbox:
    """A connection's pending messages, in order, and the read-ahead: the reader waits while they hold
    `read_ahead_s` seconds of audio or more, each counting at least `min_message_s`."""

    def __init__(self, read_ahead_s: float, min_message_s: float) -> None:
        self.read_ahead_s = read_ahead_s
        self.min_message_s = min_message_s
        self._pending: asyncio.Queue[Pending] = asyncio.Queue()
        self._held_s = 0.0
        self._room = asyncio.Event()
        self._room.set()

    def put(self, pending: Pending) -> None:
        self._pending.put_nowait(pending)
        self._hold(self._cost(pending))

    def sent(self, pending: Pending) -> None:
        self._hold(-self._cost(pending))

    def _cost(self, pending: Pending) -> float:
        """Seconds a message holds of the read-ahead: its audio's, at least `min_message_s`."""
        return max(pending.seconds, self.min_message_s)

    async def room(self) -> None:
        """Return once less than `read_ahead_s` seconds of audio are held."""
        while not self._room.is_set():
            await self._room.wait()

    async def next(self) -> Pending:
        """The oldest message not yet handed out, once there is one."""
        return await self._pending.get()

    def _hold(self, seconds: float) -> None:
        self._held_s += seconds
        if self._held_s < self.read_ahead_s:
            self._room.set()
        else:
            self._room.clear()


class AudioAllowance:
    """How long a connection may still wait for audio: `window_s` seconds at first and at most;
    waiting uses it up, each second of audio received gives back `1 / min_fraction` seconds, so a
    client that sends less than `min_fraction` of real time runs out (pauses up to `window_s` pass)."""

    def __init__(self, window_s: float, min_fraction: float) -> None:
        self.window_s = window_s
        self.min_fraction = min_fraction
        self.left_s = window_s

    def waited(self, seconds: float, audio_s: float) -> None:
        """Count a wait of `seconds` for a message that held `audio_s` seconds of audio."""
        self.left_s = min(self.window_s, self.left_s - seconds + audio_s / self.min_fraction)
