"""Banded attention: which keys a query sees, and how a banded encoder covers inputs of any length.

An encoder with `attention_window = (past, future)` lets the query at frame t attend to the keys at
frames t - past .. t + future only, in every block; after `num_blocks` blocks its output at frame t
depends on frames t - num_blocks * past .. t + num_blocks * future (`receptive_field`), so it is
known `num_blocks * future` frames after frame t arrives: a bounded look-ahead, which is what lets a
banded net stream (gesture.streaming).

Inputs of any length are encoded in windows of `window` frames that start every `window - overlap`
frames (`banded_windows`), each with positions from 0 as in training, cross-faded over their
overlaps. Unlike a full-attention encoder's windows (`gesture.model.seq2seq.encoder_windows`), the
grid and the weights (`banded_window_weights`) do not depend on the input's length: a window starts
wherever the grid says, also near the end, so frame t's encoding never waits for the end of the
input, and a sequence encodes the same alone as padded into a batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from gesture.errors import InputError

AttentionWindow = tuple[int, int]
"""`(past, future)`: frames before and after its own that a query attends to."""


def check_attention_window(window: Sequence[int] | None) -> AttentionWindow | None:
    """`model.encoder.attention_window` as `(past, future)`, None for full attention; InputError
    unless it is null or a list of two whole numbers >= 0."""
    if window is None:
        return None
    values = list(window) if isinstance(window, Sequence) and not isinstance(window, str) else [window]
    if len(values) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in values):
        raise InputError(
            f"model.encoder.attention_window must be null (full attention) or [past, future] frames, two "
            f"whole numbers >= 0, got {window!r}"
        )
    return values[0], values[1]


def band_mask(queries: torch.Tensor, keys: torch.Tensor, window: AttentionWindow) -> torch.Tensor:
    """`(.., Q, K)` bool, True where the query at frame `queries[.., i]` may attend to the key at
    frame `keys[.., j]` (`(.., Q)` and `(.., K)` frame indices): `-past <= keys[j] - queries[i] <= future`."""
    offset = keys[..., None, :] - queries[..., :, None]
    return (offset >= -window[0]) & (offset <= window[1])


def receptive_field(window: AttentionWindow, num_blocks: int) -> AttentionWindow:
    """Frames `(before, after)` of its own that an encoder's output at a frame depends on."""
    return window[0] * num_blocks, window[1] * num_blocks


def banded_windows(length: int, window: int, overlap: int) -> list[tuple[int, int]]:
    """`[(start, stop), ...]`: every window of the grid that starts before `length`, cut at `length`.
    Windows start every `window - overlap` frames."""
    stride = window - overlap
    return [(start, min(start + window, length)) for start in range(0, length, stride)]


def banded_window_weights(start: int, window: int, overlap: int) -> torch.Tensor:
    """`(window,)` cross-fade weights of the grid window starting at frame `start`: ramping up over
    its first `overlap` frames (unless it is the first window) and down over its last `overlap`
    frames, where the next window ramps up, so that the weights on every frame sum to 1."""
    weights = torch.ones(window)
    ramp = (torch.arange(overlap) + 0.5) / overlap
    if start > 0:
        weights[:overlap] = ramp
    weights[-overlap:] = weights[-overlap:] * ramp.flip(0)
    return weights


def encode_banded(
    encoder: torch.nn.Module,
    audio: torch.Tensor,
    padding_mask: torch.Tensor | None,
    window: int,
    overlap: int,
) -> torch.Tensor:
    """A banded `encoder`'s latent sequence for any length: `audio (B, T, audio_dim)`, `padding_mask
    (B, T)` bool True = padding (or None) -> `(B, T, model_dim)`, over `banded_windows`."""
    encoding = audio.new_zeros(audio.shape[0], audio.shape[1], encoder.model_dim)
    for start, stop in banded_windows(audio.shape[1], window, overlap):
        window_mask = None if padding_mask is None else padding_mask[:, start:stop]
        weights = banded_window_weights(start, window, overlap)[: stop - start].to(audio)
        encoding[:, start:stop] += encoder(audio[:, start:stop], window_mask) * weights[:, None]
    return encoding
