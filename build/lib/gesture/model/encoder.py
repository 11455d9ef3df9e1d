"""The audio encoder: a Transformer encoder (Vaswani et al. 2017, post-norm) over audio features.

`TransformerEncoder`: frames `(B, T, audio_dim)` in, one latent vector z_t per frame out. Attention is
written here, not taken from `nn.MultiheadAttention`, because the paper's head width (d_k = d_v = 64,
8 heads: inner width 512) is independent of the model width (128). With `attention_window` each query
attends to a band of frames (`gesture.model.banded`); a stream computes new frames from the same
parts (`keys_values`, `attend`, `around_attention`). With full attention (the default) `forward` runs
the paper net's operations in their original order.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from gesture.model.banded import AttentionWindow, band_mask, check_attention_window
from gesture.model.positional import sinusoidal_positional_encoding


def attention_key_mask(padding_mask: torch.Tensor) -> torch.Tensor:
    """Which keys each query may attend to, `(B, 1, 1, T)` bool, True = attend.

    Padding frames are excluded; a sequence that is padding throughout (an empty window at
    inference) keeps all its keys, so that its rows are finite instead of NaN.
    """
    all_padding = padding_mask.all(dim=1, keepdim=True)
    return (~padding_mask | all_padding)[:, None, None, :]


class MultiHeadSelfAttention(nn.Module):
    """Scaled dot-product self-attention with `num_heads` heads of width `key_dim` / `value_dim`.

    Input and output `(B, T, model_dim)`; the heads work in `num_heads * key_dim` (queries, keys)
    and `num_heads * value_dim` (values), projected back to `model_dim`.
    """

    def __init__(self, model_dim: int, num_heads: int, key_dim: int, value_dim: int, dropout: float) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.key_dim = key_dim
        self.value_dim = value_dim
        self.dropout = dropout
        self.query = nn.Linear(model_dim, num_heads * key_dim)
        self.key = nn.Linear(model_dim, num_heads * key_dim)
        self.value = nn.Linear(model_dim, num_heads * value_dim)
        self.output = nn.Linear(num_heads * value_dim, model_dim)

    def _heads(self, x: torch.Tensor, width: int) -> torch.Tensor:
        """`(B, T, heads*width)` -> `(B, heads, T, width)`."""
        batch, frames, _ = x.shape
        return x.view(batch, frames, self.num_heads, width).transpose(1, 2)

    def forward(self, x: torch.Tensor, key_mask: torch.Tensor | None) -> torch.Tensor:
        """`x (B, T, model_dim)`, `key_mask (B, 1, 1 or T, T)` bool True = attend (or None) -> `(B, T, model_dim)`."""
        return self.output(
            self._attend_heads(
                self._heads(self.query(x), self.key_dim),
                self._heads(self.key(x), self.key_dim),
                self._heads(self.value(x), self.value_dim),
                key_mask,
            )
        )

    def keys_values(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`x (.., T, model_dim)` -> its frames' keys `(.., T, num_heads * key_dim)` and values
        `(.., T, num_heads * value_dim)` (a stream computes them once per frame)."""
        return self.key(x), self.value(x)

    def attend(
        self, queries: torch.Tensor, keys: torch.Tensor, values: torch.Tensor, key_mask: torch.Tensor | None
    ) -> torch.Tensor:
        """Projected `queries (B, Q, num_heads * key_dim)` (`self.query`) attending to `keys`, `values
        (B, T, ..)` (`keys_values`) as `key_mask (B, 1, 1 or Q, T)` allows -> the heads' outputs side
        by side, `(B, Q, num_heads * value_dim)`, before the output projection (`self.output`)."""
        return self._attend_heads(
            self._heads(queries, self.key_dim),
            self._heads(keys, self.key_dim),
            self._heads(values, self.value_dim),
            key_mask,
        )

    def _attend_heads(
        self, queries: torch.Tensor, keys: torch.Tensor, values: torch.Tensor, key_mask: torch.Tensor | None
    ) -> torch.Tensor:
        """Per-head `(B, heads, Q, width)` queries, keys and values -> `(B, Q, num_heads * value_dim)`."""
        batch, _, frames, _ = queries.shape
        attended = F.scaled_dot_product_attention(
            queries, keys, values, attn_mask=key_mask, dropout_p=self.dropout if self.training else 0.0
        )
        return attended.transpose(1, 2).reshape(batch, frames, self.num_heads * self.value_dim)


class EncoderBlock(nn.Module):
    """Self-attention then a ReLU feed-forward, each with dropout, a residual and a LayerNorm after it."""

    def __init__(
        self,
        model_dim: int,
        num_heads: int,
        key_dim: int,
        value_dim: int,
        feedforward_dim: int,
        dropout: float,
    ) -> None:
        super().__init__()
        self.attention = MultiHeadSelfAttention(model_dim, num_heads, key_dim, value_dim, dropout)
        self.attention_norm = nn.LayerNorm(model_dim)
        self.feedforward = nn.Sequential(
            nn.Linear(model_dim, feedforward_dim), nn.ReLU(), nn.Linear(feedforward_dim, model_dim)
        )
        self.feedforward_norm = nn.LayerNorm(model_dim)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, key_mask: torch.Tensor | None) -> torch.Tensor:
        """`(B, T, model_dim)`, a mask as `MultiHeadSelfAttention` takes -> `(B, T, model_dim)`."""
        return self.around_attention(x, self.attention(x, key_mask))

    def around_attention(self, x: torch.Tensor, attended: torch.Tensor) -> torch.Tensor:
        """The block's input at its queries `(.., Q, model_dim)` and their attention outputs -> the
        block's outputs: residual and norm, then the feed-forward with its residual and norm."""
        x = self.attention_norm(x + self.dropout(attended))
        return self.feedforward_norm(x + self.dropout(self.feedforward(x)))


class TransformerEncoder(nn.Module):
    """Audio features `(B, T, audio_dim)` -> latent sequence z `(B, T, model_dim)`.

    Linear embedding plus sinusoidal positions (frame 0 of the input is position 0), dropout, then
    `num_blocks` encoder blocks. Attention is bidirectional within the input, or within
    `attention_window = [past, future]` frames of each query (None: full attention); padding frames
    are never attended to.
    """

    def __init__(
        self,
        audio_dim: int,
        model_dim: int,
        num_blocks: int,
        num_heads: int,
        key_dim: int,
        value_dim: int,
        feedforward_dim: int,
        dropout: float,
        attention_window: list[int] | None = None,
    ) -> None:
        super().__init__()
        self.audio_dim = audio_dim
        self.model_dim = model_dim
        self.attention_window: AttentionWindow | None = check_attention_window(attention_window)
        self.embedding = nn.Linear(audio_dim, model_dim)
        self.dropout = nn.Dropout(dropout)
        self.blocks = nn.ModuleList(
            EncoderBlock(model_dim, num_heads, key_dim, value_dim, feedforward_dim, dropout)
            for _ in range(num_blocks)
        )

    def forward(self, audio: torch.Tensor, padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        """`audio (B, T, audio_dim)`, `padding_mask (B, T)` bool True = padding (or None) -> `(B, T, model_dim)`."""
        x = self.embed(audio)
        key_mask = None if padding_mask is None else attention_key_mask(padding_mask)
        if self.attention_window is not None:
            key_mask = self.band_key_mask(key_mask, audio.shape[1], audio.device)
        for block in self.blocks:
            x = block(x, key_mask)
        return x

    def embed(self, audio: torch.Tensor) -> torch.Tensor:
        """The first block's input: `audio (B, T, audio_dim)` -> `(B, T, model_dim)`, the embedding
        plus the positions 0..T-1, then dropout."""
        positions = sinusoidal_positional_encoding(
            audio.shape[1], self.model_dim, device=audio.device, dtype=audio.dtype
        )
        return self.dropout(self.embedding(audio) + positions)

    def band_key_mask(self, key_mask: torch.Tensor | None, frames: int, device: torch.device) -> torch.Tensor:
        """`key_mask (B, 1, 1, T)` (or None) restricted to the attention window: `(B or 1, 1, T, T)`.
        A query whose band holds only padding (a padding frame far past its sequence's end) keeps
        its whole band, so that its row stays finite."""
        index = torch.arange(frames, device=device)
        band = band_mask(index, index, self.attention_window)[None, None]
        if key_mask is None:
            return band
        allowed = band & key_mask
        return allowed | (band & ~allowed.any(dim=-1, keepdim=True))
