"""Sinusoidal positional encoding (Vaswani et al. 2017): a fixed time stamp added to each frame."""

from __future__ import annotations

import math

import torch


def sinusoidal_positional_encoding(
    length: int,
    dim: int,
    *,
    device: torch.device | None = None,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """The encoding of positions 0..length-1: `(length, dim)` of `dtype`.

    Column 2i holds sin(pos / 10000^(2i/dim)) and column 2i+1 the cosine of the same angle, so the
    frequencies span wavelengths from 2*pi to 10000*2*pi frames. Computed in float64, then cast.
    """
    if length < 0 or dim < 1:
        raise ValueError(
            f"a positional encoding needs length >= 0 and dim >= 1, got length={length}, dim={dim}"
        )
    positions = torch.arange(length, dtype=torch.float64, device=device)[:, None]
    frequencies = torch.exp(
        torch.arange(0, dim, 2, dtype=torch.float64, device=device) * (-math.log(10000.0) / dim)
    )
    angles = positions * frequencies
    encoding = torch.empty(length, dim, dtype=torch.float64, device=device)
    encoding[:, 0::2] = torch.sin(angles)
    encoding[:, 1::2] = torch.cos(angles[:, : dim // 2])
    return encoding.to(dtype)
