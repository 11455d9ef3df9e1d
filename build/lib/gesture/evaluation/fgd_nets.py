"""FGD autoencoders over position chunks `(batch, frames, dims)`, each built from a settings dataclass
whose numbers live in conf/evaluate.yaml (`fgd.genea2022`, `fgd.small`).

`Genea2022Architecture`: the GENEA 2022 organisers' net (genea_numerical_evaluations
`FGD/embedding_net.py`); their MLP activations `LeakyReLU(True)` have slope 1.0, the identity,
which `mlp_negative_slope: 1.0` reproduces. `SmallArchitecture`: a lighter net with strided convs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from gesture.errors import InputError


class ChunkAutoencoder(nn.Module):
    """An encoder `(batch, frames, dims)` -> `(batch, latent)` and a decoder back to the chunk."""

    def __init__(self, encoder: nn.Module, decoder: nn.Module) -> None:
        super().__init__()
        self.encoder = encoder
        self.decoder = decoder

    def encode(self, chunks: torch.Tensor) -> torch.Tensor:
        """`(batch, frames, dims)` normalised chunks -> latent codes `(batch, latent)`."""
        return self.encoder(chunks.transpose(1, 2))

    def forward(self, chunks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`(batch, frames, dims)` -> (latent `(batch, latent)`, reconstruction like the input)."""
        latent = self.encode(chunks)
        return latent, self.decoder(latent).transpose(1, 2)


def mlp(widths: list[int], negative_slope: float) -> list[nn.Module]:
    """Linear layers through `widths`, each but the last followed by BatchNorm and LeakyReLU."""
    layers: list[nn.Module] = []
    for k, (width_in, width_out) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        layers.append(nn.Linear(width_in, width_out))
        if k < len(widths) - 2:
            layers += [nn.BatchNorm1d(width_out), nn.LeakyReLU(negative_slope)]
    return layers


class Unflatten(nn.Module):
    """`(batch, channels * frames)` -> `(batch, channels, frames)`."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.channels = channels

    def forward(self, flat: torch.Tensor) -> torch.Tensor:
        return flat.view(flat.shape[0], self.channels, -1)


@dataclass(frozen=True)
class Genea2022Architecture:
    """The organisers' FGD autoencoder. conv_channels: widths of the conv blocks, kernel
    `conv_kernel` unpadded, except where `downsample` is true (kernel `downsample_kernel`, stride
    `downsample_stride`); code_channels: the last encoder conv; encoder_mlp / decoder_mlp: hidden
    widths of the MLPs; seed_channels: channels the decoder MLP's output is folded into (its
    width is seed_channels x frames); decoder_channels: width of the decoder's convs
    (`decoder_blocks` transposed convs with BatchNorm and LeakyReLU, then as many plain convs,
    the last to the pose columns); conv_negative_slope / mlp_negative_slope: LeakyReLU slopes."""

    conv_channels: tuple[int, ...]
    downsample: tuple[bool, ...]
    conv_kernel: int
    downsample_kernel: int
    downsample_stride: int
    code_channels: int
    encoder_mlp: tuple[int, ...]
    decoder_mlp: tuple[int, ...]
    seed_channels: int
    decoder_channels: int
    decoder_blocks: int
    conv_negative_slope: float
    mlp_negative_slope: float

    def __post_init__(self) -> None:
        for name in ("conv_channels", "downsample", "encoder_mlp", "decoder_mlp"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if len(self.downsample) != len(self.conv_channels):
            raise InputError(
                f"fgd.genea2022: downsample needs one flag per conv block, got {len(self.downsample)} "
                f"for {len(self.conv_channels)}"
            )

    def block_geometry(self, downsampling: bool) -> tuple[int, int]:
        """(kernel, stride) of a conv block."""
        return (self.downsample_kernel, self.downsample_stride) if downsampling else (self.conv_kernel, 1)

    def code_frames(self, chunk_length: int) -> int:
        """Frames left after the encoder's unpadded convs (e.g. 30 -> 10, 60 -> 25, 90 -> 40)."""
        frames = chunk_length
        for downsampling in self.downsample:
            kernel, stride = self.block_geometry(downsampling)
            frames = (frames - kernel) // stride + 1
        return frames - self.conv_kernel + 1

    def build(self, dims: int, chunk_length: int, latent_dim: int) -> ChunkAutoencoder:
        """The autoencoder for `dims` pose columns and `chunk_length`-frame chunks."""
        code_frames = self.code_frames(chunk_length)
        if code_frames < 1:
            raise InputError(f"FGD chunks of {chunk_length} frames are too short for the genea2022 encoder")
        encoder: list[nn.Module] = []
        width = dims
        for channels, downsampling in zip(self.conv_channels, self.downsample, strict=True):
            kernel, stride = self.block_geometry(downsampling)
            encoder += [
                nn.Conv1d(width, channels, kernel, stride=stride),
                nn.BatchNorm1d(channels),
                nn.LeakyReLU(self.conv_negative_slope),
            ]
            width = channels
        encoder += [nn.Conv1d(width, self.code_channels, self.conv_kernel), nn.Flatten()]
        encoder += mlp(
            [self.code_channels * code_frames, *self.encoder_mlp, latent_dim], self.mlp_negative_slope
        )
        decoder = mlp(
            [latent_dim, *self.decoder_mlp, self.seed_channels * chunk_length], self.mlp_negative_slope
        )
        decoder.append(Unflatten(self.seed_channels))
        width = self.seed_channels
        for _ in range(self.decoder_blocks):
            decoder += [
                nn.ConvTranspose1d(width, self.decoder_channels, self.conv_kernel),
                nn.BatchNorm1d(self.decoder_channels),
                nn.LeakyReLU(self.conv_negative_slope),
            ]
            width = self.decoder_channels
        for k in range(self.decoder_blocks):
            last = k == self.decoder_blocks - 1
            decoder.append(
                nn.Conv1d(self.decoder_channels, dims if last else self.decoder_channels, self.conv_kernel)
            )
        return ChunkAutoencoder(nn.Sequential(*encoder), nn.Sequential(*decoder))


class Upsample(nn.Module):
    """`(batch, channels, frames)` -> `(batch, channels, length)` by linear interpolation."""

    def __init__(self, length: int) -> None:
        super().__init__()
        self.length = length

    def forward(self, coarse: torch.Tensor) -> torch.Tensor:
        return F.interpolate(coarse, size=self.length, mode="linear", align_corners=False)


@dataclass(frozen=True)
class SmallArchitecture:
    """A light net: a kernel-1 conv to `hidden_channels`, two stride-2 convs (kernel 4) quartering
    the time axis, a linear map to the latent; the decoder maps back, upsamples linearly and
    convolves to the pose columns. negative_slope: its LeakyReLU slope."""

    hidden_channels: int
    negative_slope: float

    def build(self, dims: int, chunk_length: int, latent_dim: int) -> ChunkAutoencoder:
        """The autoencoder for `dims` pose columns and `chunk_length`-frame chunks."""
        hidden, coarse = self.hidden_channels, chunk_length // 4
        encoder = nn.Sequential(
            nn.Conv1d(dims, hidden, kernel_size=1),
            nn.LeakyReLU(self.negative_slope),
            nn.Conv1d(hidden, hidden, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(self.negative_slope),
            nn.Conv1d(hidden, hidden, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(self.negative_slope),
            nn.Flatten(),
            nn.Linear(hidden * coarse, latent_dim),
        )
        decoder = nn.Sequential(
            nn.Linear(latent_dim, hidden * coarse),
            Unflatten(hidden),
            Upsample(chunk_length),
            nn.LeakyReLU(self.negative_slope),
            nn.Conv1d(hidden, hidden, kernel_size=3, padding=1),
            nn.LeakyReLU(self.negative_slope),
            nn.Conv1d(hidden, dims, kernel_size=1),
        )
        return ChunkAutoencoder(encoder, decoder)
