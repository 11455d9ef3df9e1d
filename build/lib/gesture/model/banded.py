"""Banded attention: which keys a query sees, and how a banded encoder covers inputs of any length.

With `attention_window = (past, future)` the query at frame t attends to frames t - past .. t + future
in every block, so after `num_blocks` blocks frame t depends on `receptive_field` frames and is known
`num_blocks * future` frames after it arrives: the bounded look-ahead a stream needs. Inputs of any
length are encoded in windows of `window` frames starting every `window - overlap` frames
(`banded_windows`), positions from 0, cross-faded over their overlaps (`banded_window_weights`).
Unlike `gesture.model.seq2seq.encoder_windows`, the grid and weights do not depend on the input's
length: frame t's encoding never waits for the end, and a sequence encodes the same alone as padded.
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
