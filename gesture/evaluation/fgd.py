"""Fréchet Gesture Distance: a small convolutional autoencoder on position chunks, and the Fréchet
distance between the latent Gaussians of generated and natural chunks.

One autoencoder per chunk length (GENEA 2022: 30, 60 and 90 frames). Each chunk is
`(frames, 3 * joints)` positions standardised with the per-column mean and std of the natural
motion the autoencoder was trained on (std floored; the statistics are saved with the weights).
Training minimises the L1 reconstruction error plus the L1 error of the frame-to-frame velocity.

Train and save a model (settings from the `fgd:` block of conf/evaluate.yaml; the joint list and
position convention as in `python -m gesture.evaluate`):

    python -m gesture.evaluation.fgd natural=DIR fgd_model=FILE [fgd.train_steps=...]

`python -m gesture.evaluate ... fgd_model=FILE` then reads it. The file is written atomically and
loads with `torch.load(..., weights_only=True)`.
"""

from __future__ import annotations

import io
import logging
import pickle
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from torch import nn
from torch.nn import functional as F

from gesture.cli import run_reporting_input_errors
from gesture.errors import InputError
from gesture.evaluation.positions import load_positions_folder
from gesture.io import atomic_write_bytes

log = logging.getLogger(__name__)

FORMAT_VERSION = 1


@dataclass(frozen=True)
class FGDSettings:
    """FGD parameters; their values live in `conf/evaluate.yaml` (`fgd:`).

    chunk_lengths: frames per chunk, one autoencoder each. chunk_stride: step between chunk
    starts as a fraction of the chunk length. hidden_channels / latent_dim: autoencoder widths.
    train_steps, batch_size, learning_rate: Adam training. velocity_weight: weight of the L1
    velocity term. std_floor: smallest std (cm) used to standardise a column. seed: training seed.
    """

    chunk_lengths: tuple[int, ...]
    chunk_stride: float
    hidden_channels: int
    latent_dim: int
    train_steps: int
    batch_size: int
    learning_rate: float
    velocity_weight: float
    std_floor: float
    seed: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "chunk_lengths", tuple(int(n) for n in self.chunk_lengths))
        if not self.chunk_lengths or min(self.chunk_lengths) < 4:
            raise InputError(f"chunk_lengths must be at least 4 frames each, got {self.chunk_lengths}")
        if self.train_steps < 1 or self.batch_size < 1:
            raise InputError(
                f"train_steps and batch_size must be at least 1, got {self.train_steps} and {self.batch_size}"
            )
        if not 0 < self.chunk_stride <= 1:
            raise InputError(
                f"chunk_stride is a fraction of the chunk length in (0, 1], got {self.chunk_stride}"
            )

    def stride(self, chunk_length: int) -> int:
        return max(1, round(chunk_length * self.chunk_stride))


class ChunkAutoencoder(nn.Module):
    """1-D convolutional autoencoder over time: `(batch, frames, dims)` -> latent `(batch, latent_dim)`.

    The encoder projects the position columns per frame to `hidden_channels` (a kernel-1
    convolution: the widest layer stays cheap on CPU), halves the time axis twice with strided
    convolutions and maps the result to the latent vector; the decoder maps it back, upsamples to
    `chunk_length`, convolves over time and projects back to the position columns.
    """

    def __init__(self, dims: int, chunk_length: int, hidden_channels: int, latent_dim: int) -> None:
        super().__init__()
        self.chunk_length = chunk_length
        self.hidden_channels = hidden_channels
        self.coarse_length = chunk_length // 4
        self.encoder = nn.Sequential(
            nn.Conv1d(dims, hidden_channels, kernel_size=1),
            nn.LeakyReLU(0.2),
            nn.Conv1d(hidden_channels, hidden_channels, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(0.2),
            nn.Conv1d(hidden_channels, hidden_channels, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(0.2),
            nn.Flatten(),
            nn.Linear(hidden_channels * self.coarse_length, latent_dim),
        )
        self.expand = nn.Linear(latent_dim, hidden_channels * self.coarse_length)
        self.decoder = nn.Sequential(
            nn.LeakyReLU(0.2),
            nn.Conv1d(hidden_channels, hidden_channels, kernel_size=3, padding=1),
            nn.LeakyReLU(0.2),
            nn.Conv1d(hidden_channels, dims, kernel_size=1),
        )

    def encode(self, chunks: torch.Tensor) -> torch.Tensor:
        """`(batch, chunk_length, dims)` standardised -> `(batch, latent_dim)`."""
        return self.encoder(chunks.transpose(1, 2))

    def forward(self, chunks: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`(batch, chunk_length, dims)` -> (latent `(batch, latent_dim)`, reconstruction like the input)."""
        latent = self.encode(chunks)
        coarse = self.expand(latent).view(-1, self.hidden_channels, self.coarse_length)
        upsampled = F.interpolate(coarse, size=self.chunk_length, mode="linear", align_corners=False)
        return latent, self.decoder(upsampled).transpose(1, 2)


@dataclass
class FGDModel:
    """Trained autoencoders (chunk length -> net) and the natural-motion statistics they expect.

    mean, std: `(dims,)` float32, cm, per column of the flattened `(frames, 3 * joints)` positions.
    """

    settings: FGDSettings
    mean: np.ndarray
    std: np.ndarray
    autoencoders: dict[int, ChunkAutoencoder]

    @property
    def dims(self) -> int:
        return int(self.mean.shape[0])


@contextmanager
def single_torch_thread() -> Iterator[None]:
    """Run torch on one intra-op thread, then restore the previous count.

    The autoencoder is tiny: extra threads only add synchronisation, and on shared CPU cores
    they made training 10-20x slower (measured on our 2-core machines).
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def flatten_positions(positions: np.ndarray) -> np.ndarray:
    """`(frames, joints, 3)` -> `(frames, 3 * joints)` float32."""
    return positions.reshape(positions.shape[0], -1).astype(np.float32)


def make_chunks(
    files: list[np.ndarray], chunk_length: int, stride: int, mean: np.ndarray, std: np.ndarray
) -> np.ndarray:
    """Standardised chunks `(chunks, chunk_length, dims)` float32 of `(frames, joints, 3)` files.

    Chunks start every `stride` frames and lie wholly inside a file; files shorter than
    `chunk_length` give none.
    """
    chunks = []
    for positions in files:
        flat = (flatten_positions(positions) - mean) / std
        for start in range(0, flat.shape[0] - chunk_length + 1, stride):
            chunks.append(flat[start : start + chunk_length])
    if not chunks:
        return np.zeros((0, chunk_length, mean.shape[0]), dtype=np.float32)
    return np.stack(chunks)


def reconstruction_loss(
    reconstruction: torch.Tensor, target: torch.Tensor, velocity_weight: float
) -> torch.Tensor:
    """L1 on positions plus `velocity_weight` x L1 on frame-to-frame differences.

    Both tensors are `(batch, frames, dims)`.
    """
    position_term = F.l1_loss(reconstruction, target)
    velocity_term = F.l1_loss(reconstruction.diff(dim=1), target.diff(dim=1))
    return position_term + velocity_weight * velocity_term


def require_chunks(chunks: np.ndarray, chunk_length: int, what: str) -> None:
    """ValueError naming `what` when there are fewer than 2 chunks (no covariance can be formed)."""
    if chunks.shape[0] < 2:
        raise InputError(
            f"{what}: {chunks.shape[0]} chunk(s) of {chunk_length} frames; FGD needs at least 2 "
            f"(longer files, or smaller fgd.chunk_lengths)"
        )


def train_autoencoder(chunks: np.ndarray, chunk_length: int, settings: FGDSettings) -> ChunkAutoencoder:
    """Fit one autoencoder on standardised chunks `(chunks, chunk_length, dims)`; returns it in eval mode."""
    net = ChunkAutoencoder(chunks.shape[2], chunk_length, settings.hidden_channels, settings.latent_dim)
    optimiser = torch.optim.Adam(net.parameters(), lr=settings.learning_rate)
    data = torch.from_numpy(chunks)
    sampler = torch.Generator().manual_seed(settings.seed)
    for _ in range(settings.train_steps):
        batch = data[torch.randint(0, data.shape[0], (settings.batch_size,), generator=sampler)]
        _, reconstruction = net(batch)
        loss = reconstruction_loss(reconstruction, batch, settings.velocity_weight)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    log.info(
        "FGD autoencoder (%d frames): %d chunks, final training loss %.4f",
        chunk_length,
        len(chunks),
        loss.item(),
    )
    return net.eval()


def train_fgd(natural: list[np.ndarray], settings: FGDSettings, what: str = "natural motion") -> FGDModel:
    """Train one autoencoder per chunk length on natural `(frames, joints, 3)` cm files."""
    flat = np.concatenate([flatten_positions(p) for p in natural], axis=0)
    mean = flat.mean(axis=0)
    std = np.maximum(flat.std(axis=0), settings.std_floor).astype(np.float32)
    autoencoders = {}
    with torch.random.fork_rng(devices=[]), single_torch_thread():
        torch.manual_seed(settings.seed)
        for length in settings.chunk_lengths:
            chunks = make_chunks(natural, length, settings.stride(length), mean, std)
            require_chunks(chunks, length, what)
            autoencoders[length] = train_autoencoder(chunks, length, settings)
    return FGDModel(settings=settings, mean=mean, std=std, autoencoders=autoencoders)


def latent_codes(model: FGDModel, files: list[np.ndarray], chunk_length: int, what: str) -> np.ndarray:
    """Latent vectors `(chunks, latent_dim)` float64 of all chunks of `(frames, joints, 3)` files."""
    chunks = make_chunks(files, chunk_length, model.settings.stride(chunk_length), model.mean, model.std)
    require_chunks(chunks, chunk_length, what)
    with torch.inference_mode(), single_torch_thread():
        codes = model.autoencoders[chunk_length].encode(torch.from_numpy(chunks))
    return codes.double().numpy()


def psd_sqrt(matrix: np.ndarray) -> np.ndarray:
    """Square root of a symmetric matrix, its negative eigenvalues (rounding noise) set to 0."""
    values, vectors = np.linalg.eigh((matrix + matrix.T) / 2)
    return (vectors * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T


def frechet_distance(mean_a: np.ndarray, cov_a: np.ndarray, mean_b: np.ndarray, cov_b: np.ndarray) -> float:
    """Fréchet distance between Gaussians N(mean_a, cov_a) and N(mean_b, cov_b), `(d,)` and `(d, d)`.

    d^2 = |mean_a - mean_b|^2 + tr(cov_a) + tr(cov_b) - 2 tr((cov_a cov_b)^(1/2)). The trace of the
    square root is taken through the symmetric matrix cov_a^(1/2) cov_b cov_a^(1/2), which has the
    same eigenvalues as cov_a cov_b, so singular or slightly non-PSD covariances stay real.
    """
    for array in (mean_a, cov_a, mean_b, cov_b):
        if not np.isfinite(array).all():
            raise InputError("Fréchet distance: a mean or covariance is not finite")
    root_a = psd_sqrt(cov_a)
    product = root_a @ cov_b @ root_a
    eigenvalues = np.linalg.eigvalsh((product + product.T) / 2)
    cross_trace = float(np.sqrt(np.clip(eigenvalues, 0.0, None)).sum())
    difference = mean_a - mean_b
    distance = float(difference @ difference + np.trace(cov_a) + np.trace(cov_b) - 2.0 * cross_trace)
    return max(distance, 0.0)  # never below 0; rounding can leave -1e-12 for identical sets


def gaussian(codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean `(d,)` and covariance `(d, d)` of latent codes `(n, d)`."""
    return codes.mean(axis=0), np.cov(codes, rowvar=False)


def fgd_scores(
    model: FGDModel, generated: list[np.ndarray], natural: list[np.ndarray], what: str
) -> dict[int, float]:
    """FGD per chunk length between generated and natural `(frames, joints, 3)` cm files."""
    dims = 3 * generated[0].shape[1]
    if dims != model.dims:
        raise InputError(f"{what}: {dims} position columns, but the FGD model was trained on {model.dims}")
    scores = {}
    for length in model.settings.chunk_lengths:
        generated_stats = gaussian(latent_codes(model, generated, length, what))
        natural_stats = gaussian(latent_codes(model, natural, length, "natural motion"))
        scores[length] = frechet_distance(*generated_stats, *natural_stats)
    return scores


def save_fgd(model: FGDModel, path: Path) -> None:
    """Write `model` to `path` atomically (temp file in the same folder, then rename)."""
    settings = asdict(model.settings)
    settings["chunk_lengths"] = list(model.settings.chunk_lengths)
    payload = {
        "format_version": FORMAT_VERSION,
        "settings": settings,
        "mean": torch.from_numpy(model.mean),
        "std": torch.from_numpy(model.std),
        "autoencoders": {str(length): net.state_dict() for length, net in model.autoencoders.items()},
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_fgd(path: Path) -> FGDModel:
    """Read a model written by `save_fgd` (with `weights_only=True`).

    InputError (a ValueError) naming the file when it is not such a model.
    """
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError) as error:
        raise InputError(f"{path}: not a readable FGD model ({error})") from error
    if not isinstance(payload, dict) or payload.get("format_version") != FORMAT_VERSION:
        raise InputError(f"{path}: not an FGD model of format version {FORMAT_VERSION}")
    settings = FGDSettings(**payload["settings"])
    mean = payload["mean"].numpy()
    autoencoders = {}
    for length in settings.chunk_lengths:
        net = ChunkAutoencoder(mean.shape[0], length, settings.hidden_channels, settings.latent_dim)
        net.load_state_dict(payload["autoencoders"][str(length)])
        autoencoders[length] = net.eval()
    return FGDModel(settings=settings, mean=mean, std=payload["std"].numpy(), autoencoders=autoencoders)


def train_from_config(cfg: DictConfig) -> Path:
    """Train an FGD model on `cfg.natural` and write it to `cfg.fgd_model`; returns the file."""
    if cfg.fgd_model is None or cfg.fgd is None:
        raise InputError("pass fgd_model=FILE (where to write the model) and keep the fgd: settings")
    natural = load_positions_folder(
        Path(cfg.natural), list(cfg.evaluation.joints), cfg.positions, cfg.metrics.fps
    )
    settings: FGDSettings = instantiate(cfg.fgd)
    model = train_fgd(list(natural.positions.values()), settings, what=str(natural.folder))
    path = Path(cfg.fgd_model)
    save_fgd(model, path)
    log.info("FGD model written to %s", path)
    return path


@hydra.main(version_base="1.3", config_path="../../conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    run_reporting_input_errors(lambda: train_from_config(cfg), debug=cfg.debug)


if __name__ == "__main__":
    main()
