"""Incremental banded encoder: the latent frames z of `HybridSeq2Seq.encode`, from a stream of audio frames.

A banded encoder (`model.encoder.attention_window = [past, future]`) encodes on a fixed grid of
windows (`gesture.model.banded`). Each window here keeps every block's outputs so far; block k's
output at a frame is computed once block k-1's outputs reach `future` frames past it (or the
window has all its frames), from block k-1's outputs `past` frames before it to `future` after it,
the keys its band allows. A frame's z, the cross-fade of the windows that hold it, is known when
every such window has computed it: `receptive_field(window, num_blocks)[1]` frames after it.
"""

from __future__ import annotations

import torch

from gesture.model.banded import band_mask, banded_window_weights
from gesture.model.encoder import TransformerEncoder


class _WindowEncoding:
    """One grid window: frames `start` to `start + capacity` of the stream, positions from 0."""

    def __init__(self, encoder: TransformerEncoder, start: int, capacity: int, overlap: int) -> None:
        self.encoder = encoder
        self.start = start
        self.capacity = capacity
        self.weights = banded_window_weights(start, capacity, overlap)
        like = encoder.embedding.weight
        # layers[0]: the embedded input; layers[k]: block k's outputs; done[k]: frames computed.
        self.layers = [like.new_empty(capacity, encoder.model_dim) for _ in range(len(encoder.blocks) + 1)]
        self.done = [0] * (len(encoder.blocks) + 1)
        self.closed = False

    @property
    def received(self) -> int:
        return self.done[0]

    def add(self, audio: torch.Tensor) -> None:
        """Append standardised audio frames `(n, audio_dim)` (at most the room left)."""
        first = self.done[0]
        self.layers[0][first : first + audio.shape[0]] = self.encoder.embed(audio[None], first)[0]
        self.done[0] += audio.shape[0]
        self.closed = self.closed or self.done[0] == self.capacity

    def advance(self) -> None:
        """Compute every block output the frames so far determine."""
        past, future = self.encoder.attention_window
        for k, block in enumerate(self.encoder.blocks, start=1):
            below = self.done[k - 1]
            complete = self.closed and below == self.done[0]
            stop = below if complete else below - future
            first = self.done[k]
            if stop <= first:
                continue
            keys_start, keys_stop = max(0, first - past), min(below, stop + future)
            mask = band_mask(
                torch.arange(first, stop), torch.arange(keys_start, keys_stop), self.encoder.attention_window
            )
            keys = self.layers[k - 1][keys_start:keys_stop][None]
            queries = slice(first - keys_start, stop - keys_start)
            self.layers[k][first:stop] = block(keys, mask[None, None].to(keys.device), queries)[0]
            self.done[k] = stop

    @property
    def encoded(self) -> int:
        """Frames of this window whose final output is known."""
        return self.done[-1]


class StreamingEncoder:
    """`push(audio (n, audio_dim))` standardised feature frames -> the latent frames `(m, model_dim)`
    now determined, equal to `HybridSeq2Seq.encode` of the whole stream (batch 1) up to float
    rounding; `finish()` -> the rest. `encoder` must be banded and in eval mode."""

    def __init__(self, encoder: TransformerEncoder, window: int, overlap: int) -> None:
        if encoder.attention_window is None:
            raise ValueError("a full-attention encoder cannot stream (set model.encoder.attention_window)")
        self.encoder = encoder
        self.window = window
        self.overlap = overlap
        self.frames_in = 0
        self.frames_out = 0
        self._windows: list[_WindowEncoding] = []

    @torch.no_grad()
    def push(self, audio: torch.Tensor) -> torch.Tensor:
        stride = self.window - self.overlap
        for offset in range(audio.shape[0]):
            frame = self.frames_in + offset
            if frame % stride == 0:
                self._windows.append(_WindowEncoding(self.encoder, frame, self.window, self.overlap))
        end = self.frames_in + audio.shape[0]
        for window in self._windows:
            first = max(window.start + window.received, self.frames_in)
            last = min(window.start + window.capacity, end)
            if last > first:
                window.add(audio[first - self.frames_in : last - self.frames_in])
            window.advance()
        self.frames_in = end
        return self._collect()

    @torch.no_grad()
    def finish(self) -> torch.Tensor:
        for window in self._windows:
            window.closed = True
            window.advance()
        return self._collect()

    def _collect(self) -> torch.Tensor:
        """The frames from `frames_out` on that every window holding them has encoded."""
        ready = self.frames_in
        for window in self._windows:
            if window.encoded < window.received or not window.closed:
                ready = min(ready, window.start + window.encoded)
        start = self.frames_out
        like = self.encoder.embedding.weight
        encoding = like.new_zeros(max(0, ready - start), self.encoder.model_dim)
        for window in self._windows:
            first, last = max(start, window.start), min(ready, window.start + window.encoded)
            if last > first:
                rows = slice(first - window.start, last - window.start)
                weights = window.weights[rows].to(like)
                encoding[first - start : last - start] += window.layers[-1][rows] * weights[:, None]
        self.frames_out = max(start, ready)
        self._windows = [w for w in self._windows if w.start + w.capacity > self.frames_out or not w.closed]
        return encoding
