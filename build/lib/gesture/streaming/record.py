"""What a connection's log line reports, in fixed memory however long it streams (conf/serve.yaml)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

LATENESS_RANGE_S = (1e-4, 1e3)
"""The lateness histogram's range, s: below its first bin counts in that bin, above its last in the last."""


class LatenessHistogram:
    """Counts of values (s) in `bins_per_decade` log-spaced bins per decade over LATENESS_RANGE_S,
    and the largest value: percentiles within one bin, in memory that does not grow."""

    def __init__(self, bins_per_decade: int) -> None:
        low, high = LATENESS_RANGE_S
        self.bins_per_decade = bins_per_decade
        self.counts = np.zeros(round(math.log10(high / low) * bins_per_decade), dtype=np.int64)
        self.largest = 0.0

    def add(self, value_s: float, count: int = 1) -> None:
        """Count `value_s` seconds `count` times."""
        position = math.log10(max(value_s, LATENESS_RANGE_S[0]) / LATENESS_RANGE_S[0]) * self.bins_per_decade
        self.counts[min(int(position), self.counts.shape[0] - 1)] += count
        self.largest = max(self.largest, value_s)

    @property
    def total(self) -> int:
        return int(self.counts.sum())

    def percentile(self, q: float) -> float:
        """The `q`-th percentile (0..100), s: the geometric centre of its bin (`largest` at most)."""
        rank = q / 100 * (self.total - 1)
        index = int(np.searchsorted(np.cumsum(self.counts), rank, side="right"))
        centre = LATENESS_RANGE_S[0] * 10 ** ((index + 0.5) / self.bins_per_decade)
        return min(centre, self.largest)


class LagBlocks:
    """Means of consecutive blocks of values, at most `capacity` blocks (an even number above 1):
    when full, neighbouring blocks merge in pairs and blocks double in size. The growth from the
    first quarter of the values to the last comes within one block of the exact mean's."""

    def __init__(self, capacity: int) -> None:
        self.capacity = max(2, capacity - capacity % 2)
        self.size = 1  # values per full block
        self.sums: list[float] = []
        self.counts: list[int] = []

    def add(self, values: np.ndarray) -> None:
        """Append `values` `(n,)`, in order."""
        for value in values.tolist():
            if not self.counts or self.counts[-1] == self.size:
                if len(self.counts) == self.capacity:
                    self.sums = [a + b for a, b in zip(self.sums[::2], self.sums[1::2], strict=True)]
                    self.counts = [a + b for a, b in zip(self.counts[::2], self.counts[1::2], strict=True)]
                    self.size *= 2
                if not self.counts or self.counts[-1] == self.size:
                    self.sums.append(0.0)
                    self.counts.append(0)
            self.sums[-1] += value
            self.counts[-1] += 1

    @property
    def total(self) -> int:
        return sum(self.counts)

    def growth(self) -> float:
        """Seconds by which the mean of the last quarter of the values exceeds the first quarter's
        (`gesture.streaming.lateness.lateness_growth`), each quarter taken as whole blocks' means
        and a part of one; 0 with no values."""
        quarter = max(1, self.total // 4)
        return self._mean(quarter, reversed) - self._mean(quarter, iter)

    def _mean(self, count: int, order) -> float:
        """The mean of `count` values from one end: blocks in `order`, the last of them in part."""
        left, total = count, 0.0
        for block_sum, block_count in order(list(zip(self.sums, self.counts, strict=True))):
            taken = min(left, block_count)
            total += block_sum * taken / block_count
            left -= taken
            if left == 0:
                break
        return total / count if count else 0.0


@dataclass
class ConnectionRecord:
    """What one connection's log line reports: the audio read, the frames sent, each frame's lateness
    (seconds from the reading of the message whose reply carries it to that reply's sending) and its
    lag behind the speech it depicts (its sending minus `speech_start_s` plus its time; the end
    reply's frames, determined without look-ahead, are left out), both in fixed memory."""

    peer: str
    lateness: LatenessHistogram
    lag: LagBlocks
    samples: int = 0
    sample_rate: int = 0
    frames: int = 0
    speech_start_s: float | None = None  # perf_counter when the first message's speech began

    def summary(self, outcome: str, behind_s: float) -> str:
        """The log line: what was streamed, the frames' lateness as p50 / p95 / max, whether their
        lag behind the speech grew by over `behind_s` seconds, and `outcome`."""
        audio = (
            f"{self.samples / self.sample_rate:.2f} s of audio at {self.sample_rate} Hz"
            if self.sample_rate and self.samples
            else "no audio"
        )
        latency = "no frames"
        if self.lateness.total:
            p50, p95 = (self.lateness.percentile(q) * 1e3 for q in (50, 95))
            latency = (
                f"frame lateness p50 {p50:.1f} ms, p95 {p95:.1f} ms, max {self.lateness.largest * 1e3:.1f} ms"
            )
            if self.lag.total and self.lag.growth() > behind_s:
                latency += " (fell behind real time)"
        return f"{self.peer}: {audio}, {self.frames} frames, {latency}; {outcome}"

    @property
    def seconds(self) -> float:
        """Seconds of audio read (0 before the header)."""
        return self.samples / self.sample_rate if self.sample_rate else 0.0

    def read(self, samples: int, seconds: float, arrived: float) -> None:
        """Count an audio message of `samples` (`seconds` long) read at `arrived` (perf_counter s)."""
        if self.speech_start_s is None:
            self.speech_start_s = arrived - seconds
        self.samples += samples

    def sent(self, frames: int, arrived: float, fps: int, final: bool) -> None:
        """Count `frames` sent now, in the reply to a message read at `arrived` (`final`: the end's)."""
        now = time.perf_counter()
        if frames:
            self.lateness.add(now - arrived, frames)
        if frames and not final and self.speech_start_s is not None:
            times = (self.frames + np.arange(frames)) / fps
            self.lag.add(now - (self.speech_start_s + times))
        self.frames += frames
