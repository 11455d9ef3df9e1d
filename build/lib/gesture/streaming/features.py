"""Incremental speech features: the offline MFCC + delta frames (gesture.audio.features), from a stream.

Samples arrive in chunks of any length at the features' own rate (`data.audio.sample_rate`, a
multiple of fps). MFCC frame k is centred on sample `k * hop`: librosa's centred analysis pads
`n_fft / 2` zeros before the first sample, so frame k reads padded samples `k * hop` to
`k * hop + n_fft` and is computed as soon as they have arrived; at the end the same zero padding
closes the last frames. Frame k's delta reads MFCC frames k-4..k+4 (repeated at the edges, as
offline), so a feature frame is known `look_ahead_samples` after its centre:
4 hops + n_fft / 2 samples (0.176 s at 24 kHz, hop 800, n_fft 2048).

The log-mel floor must be per frame (`top_db=None`): librosa's default floors at the whole
recording's loudest frame minus 80 dB, which is not known until the end.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import groupby

import numpy as np
from scipy.signal import savgol_coeffs

from gesture.audio.features import DELTA_WIDTH, feature_frame_count, mfcc_frames

DELTA_WEIGHTS = savgol_coeffs(DELTA_WIDTH, 1, deriv=1, use="dot")
"""librosa's delta (a Savitzky-Golay first derivative of order 1) as weights: frame k's delta is
MFCC frames k-4..k+4 (edges repeated, as offline) times these."""


class StreamingFeatures:
    """MFCC + delta of a stream at `sample_rate` Hz, equal to
    `audio_features_from_samples(all samples, ...)` frame for frame (up to float rounding).

    `push(samples)` returns the feature frames now determined, `(n, 2 * n_mfcc)` float32; after
    the last chunk `finish()` returns the rest. `top_db` must be None (see the module docstring).
    """

    def __init__(
        self,
        *,
        fps: int,
        sample_rate: int,
        n_mfcc: int,
        n_fft: int,
        fmax_hz: float | None = None,
        top_db: float | None = None,
    ) -> None:
        if top_db is not None:
            raise ValueError(f"streamed features need a per-frame log-mel floor (top_db null), got {top_db}")
        self.fps = fps
        self.sample_rate = sample_rate
        self.hop = sample_rate // fps
        self.n_fft = n_fft
        self.settings = {"fps": fps, "n_mfcc": n_mfcc, "n_fft": n_fft, "fmax_hz": fmax_hz, "top_db": None}
        self.samples_in = 0
        # Padded samples (n_fft / 2 zeros first) from `_buffer_start` on: what MFCC frames to come read.
        self._buffer = np.zeros(n_fft // 2, dtype=np.float32)
        self._pending: list[np.ndarray] = []
        self._pending_samples = 0
        self._mfcc_frames = 0
        # MFCC frames from `_mfcc_start` on (the delta context of the frames still to come).
        self._mfcc = np.zeros((n_mfcc, 0), dtype=np.float32)
        self._mfcc_start = 0
        self.frames_out = 0

    @property
    def look_ahead_samples(self) -> int:
        """Samples after a frame's centre that its features read: half the delta window of hops
        plus half the FFT window."""
        return DELTA_WIDTH // 2 * self.hop + self.n_fft // 2

    def push(self, samples: np.ndarray) -> np.ndarray:
        """`(n,)` float32 samples -> the feature frames they complete, `(m, 2 * n_mfcc)` float32."""
        return push_streams([self], [samples])[0]

    def _receive(self, samples: np.ndarray) -> int:
        """Take `samples`; how many MFCC frames they complete."""
        samples = np.asarray(samples, dtype=np.float32).reshape(-1)
        self.samples_in += samples.shape[0]
        self._pending.append(samples)
        self._pending_samples += samples.shape[0]
        padded = self.n_fft // 2 + self.samples_in
        computable = 0 if padded < self.n_fft else (padded - self.n_fft) // self.hop + 1
        new = max(0, computable - self._mfcc_frames)
        if new:
            self._take_pending()
        return new

    def finish(self) -> np.ndarray:
        """The remaining frames, up to `feature_frame_count(samples, sample_rate, fps)` in all."""
        self._take_pending()
        self._buffer = np.concatenate([self._buffer, np.zeros(self.n_fft // 2, dtype=np.float32)])
        new = 1 + self.samples_in // self.hop - self._mfcc_frames
        if new > 0:
            self._add_mfcc(mfcc_frames(self._segment(new), self.sample_rate, center=False, **self.settings))
        total = feature_frame_count(self.samples_in, self.sample_rate, self.fps)
        return self._emit(total)

    def _no_frames(self) -> np.ndarray:
        return np.zeros((0, 2 * self._mfcc.shape[0]), dtype=np.float32)

    def _take_pending(self) -> None:
        if self._pending_samples:
            self._buffer = np.concatenate([self._buffer, *self._pending])
        self._pending, self._pending_samples = [], 0

    def _segment(self, new: int) -> np.ndarray:
        """The buffered samples the next `new` MFCC frames read."""
        return self._buffer[: (new - 1) * self.hop + self.n_fft]

    def _add_mfcc(self, mfcc: np.ndarray) -> None:
        """Append the next MFCC frames `(n_mfcc, new)`, then drop the samples no later frame reads."""
        self._mfcc = np.concatenate([self._mfcc, mfcc], axis=1)
        self._buffer = self._buffer[mfcc.shape[1] * self.hop :]
        self._mfcc_frames += mfcc.shape[1]

    def _emit(self, stop: int) -> np.ndarray:
        """Feature frames `frames_out` to `stop` (exclusive): MFCCs and their deltas, with the MFCC
        frames past the last computed one and before the first one repeated."""
        start = self.frames_out
        if stop <= start:
            return self._no_frames()
        half = DELTA_WIDTH // 2
        context = np.clip(np.arange(start - half, stop + half), 0, self._mfcc_frames - 1) - self._mfcc_start
        windows = np.lib.stride_tricks.sliding_window_view(self._mfcc[:, context], DELTA_WIDTH, axis=1)
        delta = windows @ DELTA_WEIGHTS  # (n_mfcc, stop - start)
        mfcc = self._mfcc[:, start - self._mfcc_start : stop - self._mfcc_start]
        features = np.concatenate([mfcc, delta], axis=0).T.astype(np.float32)
        keep = max(0, stop - half) - self._mfcc_start
        self._mfcc, self._mfcc_start = self._mfcc[:, keep:], self._mfcc_start + keep
        self.frames_out = stop
        return features


def push_streams(streams: Sequence[StreamingFeatures], samples: Sequence[np.ndarray]) -> list[np.ndarray]:
    """`StreamingFeatures.push` of many streams (of one setting) at once: the MFCC frames of all
    streams that complete as many frames are computed in one call."""
    new = [stream._receive(chunk) for stream, chunk in zip(streams, samples, strict=True)]
    waiting = sorted((n, k) for k, n in enumerate(new) if n)
    for n, group in groupby(waiting, key=lambda item: item[0]):
        members = [streams[k] for _, k in group]
        first = members[0]
        segments = np.stack([stream._segment(n) for stream in members])
        mfcc = mfcc_frames(segments, first.sample_rate, center=False, **first.settings)
        for stream, frames in zip(members, mfcc, strict=True):
            stream._add_mfcc(frames)
    return [stream._emit(stream._mfcc_frames - DELTA_WIDTH // 2) if n else stream._no_frames()
            for stream, n in zip(streams, new, strict=True)]  # fmt: skip
