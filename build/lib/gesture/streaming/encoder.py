"""Incremental banded encoder for many streams at once: the latent frames z of `HybridSeq2Seq.encode`.

A banded encoder (`model.encoder.attention_window = [past, future]`) encodes on a fixed grid of
windows (`gesture.model.banded`). Each window of a stream keeps every block's outputs so far, and
each block's keys and values of them (computed once per frame). Block k's output at a frame is
computed once block k-1's outputs reach `future` frames past it (or the window has all its frames),
attending to block k-1's keys from `past` frames before it to `future` after it, as its band allows.
A frame's z, the cross-fade of the windows that hold it, is known when every such window has
computed it: `receptive_field(window, num_blocks)[1]` frames after it.

`StreamingEncoder.push` advances any number of streams together: one embedding product for all
their new frames, and per block one key/value product, one query and one output product and one
feed-forward pass over the new frames of every window of every stream; the attention itself runs
per window, on its cached keys and values (no copies). Each stream's frames equal its frames
alone, up to float rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import torch

from gesture.model.banded import band_mask, banded_window_weights
from gesture.model.encoder import TransformerEncoder
from gesture.model.positional import sinusoidal_positional_encoding


class _WindowEncoding:
    """One grid window of a stream: frames `start` to `start + capacity`, positions from 0."""

    def __init__(self, encoder: TransformerEncoder, start: int, capacity: int, overlap: int) -> None:
        self.start = start
        self.capacity = capacity
        self.weights = banded_window_weights(start, capacity, overlap)
        like = encoder.embedding.weight
        blocks = len(encoder.blocks)
        attention = encoder.blocks[0].attention
        # layers[0]: the embedded input; layers[k]: block k's outputs; done[k]: frames computed.
        self.layers = [like.new_empty(capacity, encoder.model_dim) for _ in range(blocks + 1)]
        self.done = [0] * (blocks + 1)
        # keys[k], values[k]: block k's keys and values of layers[k - 1] (k >= 1); projected[k]: frames.
        self.keys = [None] + [like.new_empty(capacity, attention.key.out_features) for _ in range(blocks)]
        self.values = [None] + [like.new_empty(capacity, attention.value.out_features) for _ in range(blocks)]
        self.projected = [0] * (blocks + 1)
        self.closed = False

    @property
    def received(self) -> int:
        return self.done[0]

    @property
    def encoded(self) -> int:
        """Frames of this window whose final output is known."""
        return self.done[-1]


@dataclass
class EncoderTrack:
    """One stream's encoder state: its open windows, frames received and frames given out."""

    frames_in: int = 0
    frames_out: int = 0
    windows: list[_WindowEncoding] = field(default_factory=list)


@dataclass(frozen=True)
class _Queries:
    """New outputs of block k in one window: frames `first..stop`, attending to keys `keys_start..keys_stop`."""

    window: _WindowEncoding
    first: int
    stop: int
    keys_start: int
    keys_stop: int


class StreamingEncoder:
    """`push(tracks, audio)`: per stream its state and its new standardised feature frames
    `(n_b, audio_dim)` -> per stream the latent frames `(m_b, model_dim)` now determined, equal to
    `HybridSeq2Seq.encode` of that stream's whole input (batch 1) up to float rounding;
    `finish(tracks)` closes those streams and returns the rest. `encoder` must be banded and in eval mode."""

    def __init__(self, encoder: TransformerEncoder, window: int, overlap: int) -> None:
        if encoder.attention_window is None:
            raise ValueError("a full-attention encoder cannot stream (set model.encoder.attention_window)")
        self.encoder = encoder
        self.window = window
        self.overlap = overlap
        like = encoder.embedding.weight
        # Positions 0..window-1 of a window's frames, which `encoder.embed` adds to the embedding.
        self.positions = sinusoidal_positional_encoding(
            window, encoder.model_dim, device=like.device, dtype=like.dtype
        )

    @torch.no_grad()
    def push(
        self,
        tracks: Sequence[EncoderTrack],
        audio: Sequence[torch.Tensor],
        closing: Sequence[bool] | None = None,
    ) -> list[torch.Tensor]:
        """`closing[b]`: stream b's input ends with these frames (its windows close)."""
        pieces = [
            piece for track, frames in zip(tracks, audio, strict=True) for piece in self._take(track, frames)
        ]
        if pieces:
            embedded = self.encoder.embedding(torch.cat([frames for _, _, frames in pieces]))
            row = 0
            for window, first, frames in pieces:
                rows = slice(first, first + frames.shape[0])
                window.layers[0][rows] = embedded[row : row + frames.shape[0]] + self.positions[rows]
                window.done[0] += frames.shape[0]
                window.closed = window.closed or window.done[0] == window.capacity
                row += frames.shape[0]
        for track, close in zip(tracks, closing or [False] * len(tracks), strict=True):
            for window in track.windows:
                window.closed = window.closed or close
        windows = [window for track in tracks for window in track.windows]
        for k, block in enumerate(self.encoder.blocks, start=1):
            self._project(k, block, windows)
            self._attend(k, block, windows)
        return [self._collect(track) for track in tracks]

    def _take(
        self, track: EncoderTrack, audio: torch.Tensor
    ) -> list[tuple[_WindowEncoding, int, torch.Tensor]]:
        """Open the grid windows that start in `audio`'s frames; `(window, first row, frames)` for
        every window that receives some of them."""
        stride = self.window - self.overlap
        start, end = track.frames_in, track.frames_in + audio.shape[0]
        for frame in range(-(-start // stride) * stride, end, stride):
            track.windows.append(_WindowEncoding(self.encoder, frame, self.window, self.overlap))
        pieces = []
        for window in track.windows:
            first = max(window.start + window.received, start)
            last = min(window.start + window.capacity, end)
            if last > first:
                pieces.append((window, first - window.start, audio[first - start : last - start]))
        track.frames_in = end
        return pieces

    @staticmethod
    def _project(k: int, block: torch.nn.Module, windows: list[_WindowEncoding]) -> None:
        """Block k's keys and values of every new frame of block k-1's outputs, in one product."""
        new = [(w, slice(w.projected[k], w.done[k - 1])) for w in windows if w.done[k - 1] > w.projected[k]]
        if not new:
            return
        keys, values = block.attention.keys_values(torch.cat([w.layers[k - 1][rows] for w, rows in new]))
        row = 0
        for window, rows in new:
            count = rows.stop - rows.start
            window.keys[k][rows] = keys[row : row + count]
            window.values[k][rows] = values[row : row + count]
            window.projected[k] = rows.stop
            row += count

    def _attend(self, k: int, block: torch.nn.Module, windows: list[_WindowEncoding]) -> None:
        """Every output of block k the frames so far determine, over all windows in one padded batch."""
        past, future = self.encoder.attention_window
        work = []
        for window in windows:
            below = window.done[k - 1]
            complete = window.closed and below == window.done[0]
            stop = below if complete else below - future
            first = window.done[k]
            if stop > first:
                work.append(_Queries(window, first, stop, max(0, first - past), min(below, stop + future)))
        if not work:
            return
        inputs = torch.cat([q.window.layers[k - 1][q.first : q.stop] for q in work])
        attention = block.attention
        queries = attention.query(inputs)
        attended, row = [], 0
        for q in work:
            rows = slice(row, row + q.stop - q.first)
            keys = q.window.keys[k][None, q.keys_start : q.keys_stop]
            values = q.window.values[k][None, q.keys_start : q.keys_stop]
            attended.append(attention.attend(queries[None, rows], keys, values, self._mask(q))[0])
            row = rows.stop
        outputs = block.around_attention(inputs, attention.output(torch.cat(attended)))
        row = 0
        for q in work:
            q.window.layers[k][q.first : q.stop] = outputs[row : row + q.stop - q.first]
            q.window.done[k] = q.stop
            row += q.stop - q.first

    def _mask(self, q: _Queries) -> torch.Tensor | None:
        """`(1, 1, Q, K)` bool: the band of `q`'s queries over its keys; None for one query (its keys
        are its band)."""
        if q.stop - q.first == 1:
            return None
        device = self.encoder.embedding.weight.device
        queries = torch.arange(q.first, q.stop, device=device)
        keys = torch.arange(q.keys_start, q.keys_stop, device=device)
        return band_mask(queries, keys, self.encoder.attention_window)[None, None]

    def _collect(self, track: EncoderTrack) -> torch.Tensor:
        """The frames from `frames_out` on that every window holding them has encoded."""
        ready = track.frames_in
        for window in track.windows:
            if window.encoded < window.received or not window.closed:
                ready = min(ready, window.start + window.encoded)
        start = track.frames_out
        like = self.encoder.embedding.weight
        encoding = like.new_zeros(max(0, ready - start), self.encoder.model_dim)
        for window in track.windows:
            first, last = max(start, window.start), min(ready, window.start + window.encoded)
            if last > first:
                rows = slice(first - window.start, last - window.start)
                weights = window.weights[rows].to(like)
                encoding[first - start : last - start] += window.layers[-1][rows] * weights[:, None]
        track.frames_out = max(start, ready)
        track.windows = [w for w in track.windows if w.start + w.capacity > track.frames_out or not w.closed]
        return encoding
