"""The Transformer audio encoder: positional encoding, multi-head attention with its own head width,
padding masks."""

from __future__ import annotations

import math

import pytest
import torch

from gesture.model.encoder import MultiHeadSelfAttention, TransformerEncoder, attention_key_mask
from gesture.model.positional import sinusoidal_positional_encoding


def small_encoder(dropout: float = 0.0) -> TransformerEncoder:
    torch.manual_seed(0)
    return TransformerEncoder(
        audio_dim=6,
        model_dim=8,
        num_blocks=2,
        num_heads=3,
        key_dim=5,
        value_dim=4,
        feedforward_dim=16,
        dropout=dropout,
    )


@pytest.mark.parametrize("dim", [10, 7])
def test_positional_encoding_follows_vaswani(dim: int) -> None:
    encoding = sinusoidal_positional_encoding(50, dim, dtype=torch.float64)
    assert encoding.shape == (50, dim)
    for pos in (0, 1, 17, 49):
        for column in range(dim):
            angle = pos / 10000 ** (2 * (column // 2) / dim)
            expected = math.sin(angle) if column % 2 == 0 else math.cos(angle)
            assert encoding[pos, column].item() == pytest.approx(expected, abs=1e-12)


def test_attention_inner_width_is_heads_times_head_width() -> None:
    attention = MultiHeadSelfAttention(model_dim=8, num_heads=3, key_dim=5, value_dim=4, dropout=0.0)
    assert (attention.query.out_features, attention.key.out_features) == (15, 15)
    assert (attention.value.out_features, attention.output.in_features, attention.output.out_features) == (
        12,
        12,
        8,
    )


def test_attention_equals_the_textbook_formula_with_a_padding_mask() -> None:
    torch.manual_seed(1)
    attention = MultiHeadSelfAttention(model_dim=8, num_heads=3, key_dim=5, value_dim=4, dropout=0.0)
    x = torch.randn(2, 6, 8)
    padding = torch.zeros(2, 6, dtype=torch.bool)
    padding[1, 4:] = True
    got = attention(x, attention_key_mask(padding))

    q = attention.query(x).view(2, 6, 3, 5)
    k = attention.key(x).view(2, 6, 3, 5)
    v = attention.value(x).view(2, 6, 3, 4)
    scores = torch.einsum("bihd,bjhd->bhij", q, k) / math.sqrt(5)
    scores = scores.masked_fill(padding[:, None, None, :], float("-inf"))
    heads = torch.einsum("bhij,bjhd->bihd", scores.softmax(dim=-1), v).reshape(2, 6, 12)
    torch.testing.assert_close(got, attention.output(heads), atol=1e-6, rtol=1e-5)


def test_padding_frames_do_not_reach_real_frames() -> None:
    encoder = small_encoder().eval()
    audio = torch.randn(2, 12, 6)
    padding = torch.zeros(2, 12, dtype=torch.bool)
    padding[0, 9:] = True
    changed = audio.clone()
    changed[0, 9:] = torch.randn(3, 6) * 5
    torch.testing.assert_close(encoder(audio, padding)[:, :9], encoder(changed, padding)[:, :9])
    assert not torch.allclose(encoder(audio)[0, :9], encoder(changed)[0, :9])


def test_a_sequence_that_is_all_padding_stays_finite() -> None:
    encoder = small_encoder().eval()
    padding = torch.zeros(2, 5, dtype=torch.bool)
    padding[1] = True
    assert torch.isfinite(encoder(torch.randn(2, 5, 6), padding)).all()


def test_encoder_output_shape_and_dropout_in_train_mode() -> None:
    encoder = small_encoder(dropout=0.5)
    audio = torch.randn(3, 11, 6)
    assert encoder(audio).shape == (3, 11, 8)
    assert not torch.equal(encoder(audio), encoder(audio))
    encoder.eval()
    torch.testing.assert_close(encoder(audio), encoder(audio))


def paper_encoder(encoder: TransformerEncoder, audio: torch.Tensor, padding: torch.Tensor) -> torch.Tensor:
    """The full-attention encoder's operations in the order the paper net has always run them."""
    batch, frames, _ = audio.shape
    positions = sinusoidal_positional_encoding(frames, encoder.model_dim)
    x = encoder.dropout(encoder.embedding(audio) + positions)
    mask = attention_key_mask(padding)
    for block in encoder.blocks:
        a = block.attention
        attended = torch.nn.functional.scaled_dot_product_attention(
            a.query(x).view(batch, frames, a.num_heads, a.key_dim).transpose(1, 2),
            a.key(x).view(batch, frames, a.num_heads, a.key_dim).transpose(1, 2),
            a.value(x).view(batch, frames, a.num_heads, a.value_dim).transpose(1, 2),
            attn_mask=mask,
        )
        attended = a.output(attended.transpose(1, 2).reshape(batch, frames, a.num_heads * a.value_dim))
        x = block.attention_norm(x + block.dropout(attended))
        x = block.feedforward_norm(x + block.dropout(block.feedforward(x)))
    return x


def test_full_attention_outputs_and_gradients_are_bitwise_the_paper_nets() -> None:
    """Full attention (the default) must train exactly as before banded attention existed: the
    same operations in the same order give the same gradients to the last bit."""
    encoder = small_encoder()
    audio = torch.randn(3, 40, 6, requires_grad=True)
    padding = torch.zeros(3, 40, dtype=torch.bool)
    padding[1, 25:] = True
    results = []
    for forward in (encoder, lambda a, p: paper_encoder(encoder, a, p)):
        encoder.zero_grad()
        audio.grad = None
        out = forward(audio, padding)
        (out.sin() * torch.linspace(-1, 1, 40)[None, :, None]).sum().backward()
        results.append([out, audio.grad, *(p.grad for p in encoder.parameters())])
    assert all(torch.equal(a, b) for a, b in zip(*results, strict=True))
