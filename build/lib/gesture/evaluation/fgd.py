"""Fréchet Gesture Distance in feature space: an autoencoder per chunk length over normalised position
chunks (`frechet.make_chunks`), and the Fréchet distance between the latent codes of generated and
natural chunks.

`train_fgd` trains the models (by default the GENEA 2022 organisers' net and recipe,
`fgd_nets.Genea2022Architecture`; docs/evaluation.md, 'Feature-space FGD'), `save_fgd` writes them
atomically, `load_fgd` reads them back (`weights_only=True`), `fgd_scores` scores. A model records
the position convention, joint list and chunk lengths it was trained on and refuses other positions.
Train and save one (conf/fgd.yaml; `positions=` for BVH files, `npy_positions=` for `.npy` files):

    python -m gesture.evaluation.fgd natural=DIR fgd_model=FILE [positions=genea_official]
"""

from __future__ import annotations

import io
import logging
import pickle
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig

from gesture.cli import command
from gesture.errors import InputError
from gesture.evaluation.fgd_nets import ChunkAutoencoder, Genea2022Architecture, SmallArchitecture
from gesture.evaluation.frechet import (
    ChunkSettings,
    Normalisation,
    fgd_normalisation,
    frechet_distance_of_samples,
    make_chunks,
    require_chunks,
)
from gesture.evaluation.positions import PositionSet, joint_labels, load_positions_folder
from gesture.files import atomic_write_bytes

log = logging.getLogger(__name__)

# Version 2 records the position convention and joint list; version 1 files lack them.
FORMAT_VERSION = 2


@dataclass(frozen=True)
class FGDSettings(ChunkSettings):
    """FGD model and training settings; their values live in `conf/evaluate.yaml` (`fgd:`).

    architecture: `genea2022` or `small`, the net built from the field of that name. latent_dim:
    code width. epochs, batch_size, drop_last (skip the last short batch), learning_rate, betas:
    Adam over shuffled chunks (a batch larger than the chunks shrinks to them, logged).
    velocity_weight: weight of the frame-difference L1 term. seed: initialisation and shuffling.
    log_every_epochs: a progress line every that many epochs.
    """

    architecture: str
    genea2022: Genea2022Architecture
    small: SmallArchitecture
    latent_dim: int
    epochs: int
    batch_size: int
    drop_last: bool
    learning_rate: float
    betas: tuple[float, float]
    velocity_weight: float
    seed: int
    log_every_epochs: int

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "betas", tuple(float(b) for b in self.betas))
        if self.architecture not in ("genea2022", "small"):
            raise InputError(f"fgd.architecture must be genea2022 or small, got {self.architecture!r}")
        if self.epochs < 1 or self.batch_size < 2:
            raise InputError(
                f"fgd.epochs must be at least 1 and fgd.batch_size at least 2 (BatchNorm), got "
                f"{self.epochs} and {self.batch_size}"
            )

    def build(self, dims: int, chunk_length: int) -> ChunkAutoencoder:
        """An untrained autoencoder of the chosen architecture."""
        net = self.genea2022 if self.architecture == "genea2022" else self.small
        return net.build(dims, chunk_length, self.latent_dim)


def settings_from_dict(values: dict) -> FGDSettings:
    """FGDSettings from `asdict` output (as saved in a model file)."""
    values = dict(values)
    values["genea2022"] = Genea2022Architecture(**values["genea2022"])
    values["small"] = SmallArchitecture(**values["small"])
    return FGDSettings(**values)


@dataclass
class FGDModel:
    """Trained autoencoders (chunk length -> net), the normalisation they expect, and what they
    were trained on: `positions` (the convention, `fk` or `genea_official`, of BVH positions or
    position files alike) and `joints` (names, in column order). source: the file it came from,
    or a note."""

    settings: FGDSettings
    normalisation: Normalisation
    autoencoders: dict[int, ChunkAutoencoder]
    positions: str
    joints: list[str]
    source: str

    @property
    def dims(self) -> int:
        return int(self.normalisation.mean.shape[0])


def check_model_matches(model: FGDModel, positions: str, joints: list[str], what: str) -> None:
    """InputError naming both sides when `model` was trained on another convention or joint set."""
    if model.positions != positions:
        raise InputError(
            f"FGD model {model.source} was trained on positions={model.positions}, but {what} is in "
            f"positions={positions}; train one on it: python -m gesture.evaluation.fgd natural={what} "
            f"fgd_model=FILE positions={positions} npy_positions={positions}"
        )
    if model.joints != list(joints):
        raise InputError(
            f"FGD model {model.source} was trained on {len(model.joints)} joints ({', '.join(model.joints[:3])}, "
            f"...), but {what} has {len(joints)} ({', '.join(joints[:3])}, ...); evaluate on the model's "
            f"joint list (evaluation=...) or retrain it"
        )


@contextmanager
def single_torch_thread() -> Iterator[None]:
    """Run torch on one intra-op thread, then restore the previous count (the autoencoder is
    small: more threads only add synchronisation, costly on shared cores)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def reconstruction_loss(
    reconstruction: torch.Tensor, target: torch.Tensor, velocity_weight: float
) -> torch.Tensor:
    """Per chunk, the mean L1 error plus `velocity_weight` x the mean L1 error of frame differences;
    summed over the batch. Both tensors are `(batch, frames, dims)`."""
    position_term = (reconstruction - target).abs().mean(dim=(1, 2))
    velocity_term = (reconstruction.diff(dim=1) - target.diff(dim=1)).abs().mean(dim=(1, 2))
    return (position_term + velocity_weight * velocity_term).sum()


def train_autoencoder(chunks: np.ndarray, chunk_length: int, settings: FGDSettings) -> ChunkAutoencoder:
    """Fit one autoencoder on normalised chunks `(chunks, chunk_length, dims)`; returns it in eval mode."""
    net = settings.build(chunks.shape[2], chunk_length)
    optimiser = torch.optim.Adam(net.parameters(), lr=settings.learning_rate, betas=settings.betas)
    data = torch.from_numpy(chunks)
    batch_size = settings.batch_size
    if batch_size > len(data):
        log.warning(
            "FGD (%d frames): %d chunks, fewer than fgd.batch_size=%d: one batch of all of them per epoch",
            chunk_length, len(data), batch_size,
        )  # fmt: skip
        batch_size = len(data)
    shuffler = torch.Generator().manual_seed(settings.seed)
    net.train()
    for epoch in range(1, settings.epochs + 1):
        order = torch.randperm(len(data), generator=shuffler)
        total, count = 0.0, 0
        for start in range(0, len(data), batch_size):
            batch = data[order[start : start + batch_size]]
            if len(batch) < 2 or (settings.drop_last and len(batch) < batch_size):
                continue
            _, reconstruction = net(batch)
            loss = reconstruction_loss(reconstruction, batch, settings.velocity_weight)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total, count = total + loss.item(), count + len(batch)
        if epoch % settings.log_every_epochs == 0 or epoch == settings.epochs:
            log.info(
                "FGD autoencoder (%d frames, %d chunks): epoch %d/%d, loss per chunk %.4f",
                chunk_length, len(data), epoch, settings.epochs, total / max(count, 1),
            )  # fmt: skip
    return net.eval()


def train_fgd(
    natural: PositionSet, settings: FGDSettings, normalisation: Normalisation, joints: list[str]
) -> FGDModel:
    """Train one autoencoder per chunk length on the natural `(frames, joints, 3)` cm files.

    joints: the names of the position columns' joints (recorded with the model).
    """
    files = list(natural.positions.values())
    autoencoders = {}
    with torch.random.fork_rng(devices=[]), single_torch_thread():
        torch.manual_seed(settings.seed)
        for length in settings.chunk_lengths:
            chunks = make_chunks(
                files, length, settings.stride(length), normalisation.mean, normalisation.std
            )
            require_chunks(chunks, length, str(natural.folder))
            autoencoders[length] = train_autoencoder(chunks, length, settings)
    return FGDModel(
        settings=settings,
        normalisation=normalisation,
        autoencoders=autoencoders,
        positions=natural.convention,
        joints=list(joints),
        source=f"trained on {natural.folder}",
    )


def latent_codes(model: FGDModel, files: list[np.ndarray], chunk_length: int, what: str) -> np.ndarray:
    """Latent vectors `(chunks, latent_dim)` float64 of all chunks of `(frames, joints, 3)` files."""
    norm = model.normalisation
    chunks = make_chunks(files, chunk_length, model.settings.stride(chunk_length), norm.mean, norm.std)
    require_chunks(chunks, chunk_length, what)
    with torch.inference_mode(), single_torch_thread():
        codes = model.autoencoders[chunk_length].encode(torch.from_numpy(chunks))
    return codes.double().numpy()


def fgd_scores(
    model: FGDModel, generated: list[np.ndarray], natural: list[np.ndarray], what: str
) -> dict[int, float]:
    """Feature-space FGD per chunk length between generated and natural `(frames, joints, 3)` cm files."""
    dims = 3 * generated[0].shape[1]
    if dims != model.dims:
        raise InputError(f"{what}: {dims} position columns, but the FGD model was trained on {model.dims}")
    return {
        length: frechet_distance_of_samples(
            latent_codes(model, generated, length, what),
            latent_codes(model, natural, length, "natural motion"),
        )
        for length in model.settings.chunk_lengths
    }


def save_fgd(model: FGDModel, path: Path) -> None:
    """Write `model` to `path` atomically (temp file in the same folder, then rename)."""
    settings = asdict(model.settings)
    payload = {
        "format_version": FORMAT_VERSION,
        "settings": settings,
        "positions": model.positions,
        "joints": list(model.joints),
        "chunk_lengths": list(model.settings.chunk_lengths),
        "normalisation_source": model.normalisation.source,
        "mean": torch.from_numpy(model.normalisation.mean),
        "std": torch.from_numpy(model.normalisation.std),
        "autoencoders": {str(length): net.state_dict() for length, net in model.autoencoders.items()},
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_fgd(path: Path) -> FGDModel:
    """Read a model written by `save_fgd` (with `weights_only=True`).

    InputError naming the file when it is not such a model, or is of an older format without the
    record of its positions (the message says how to retrain).
    """
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError) as error:
        raise InputError(f"{path}: not a readable FGD model ({error})") from error
    version = payload.get("format_version") if isinstance(payload, dict) else None
    if version == 1:
        raise InputError(
            f"{path}: an FGD model of an older format that does not record its position convention and "
            f"joints; retrain it: python -m gesture.evaluation.fgd natural=DIR fgd_model={path} positions=..."
        )
    if version != FORMAT_VERSION:
        raise InputError(f"{path}: not an FGD model of format version {FORMAT_VERSION}")
    settings = settings_from_dict(payload["settings"])
    mean = payload["mean"].numpy()
    autoencoders = {}
    for length in settings.chunk_lengths:
        net = settings.build(mean.shape[0], length)
        net.load_state_dict(payload["autoencoders"][str(length)])
        autoencoders[length] = net.eval()
    normalisation = Normalisation(
        mean=mean, std=payload["std"].numpy(), source=payload["normalisation_source"]
    )
    return FGDModel(
        settings=settings,
        normalisation=normalisation,
        autoencoders=autoencoders,
        positions=payload["positions"],
        joints=list(payload["joints"]),
        source=str(path),
    )


def train_from_config(cfg: DictConfig) -> Path:
    """Train an FGD model on `cfg.natural` and write it to `cfg.fgd_model`; returns the file."""
    if cfg.fgd_model is None or cfg.fgd is None:
        raise InputError("pass fgd_model=FILE (where to write the model) and keep the fgd: settings")
    natural = load_positions_folder(
        Path(cfg.natural),
        list(cfg.evaluation.joints),
        cfg.positions,
        cfg.metrics.fps,
        cfg.official_drop_last_frame,
        cfg.npy_positions,
    )
    settings: FGDSettings = instantiate(cfg.fgd)
    joints = joint_labels(natural, list(cfg.evaluation.joints))
    statistics = Path(cfg.fgd_statistics) if cfg.fgd_statistics is not None else None
    normalisation = fgd_normalisation(
        statistics, joints, list(natural.positions.values()), settings.std_floor, natural.convention
    )
    model = train_fgd(natural, settings, normalisation, joints)
    path = Path(cfg.fgd_model)
    save_fgd(model, path)
    log.info("FGD model written to %s", path)
    return path


main = command("fgd")(train_from_config)


if __name__ == "__main__":
    main()
