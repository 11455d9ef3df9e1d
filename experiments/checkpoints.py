"""Checkpoints with random weights in the format `gesture.train` writes, for benchmarks and tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import hydra
import numpy as np
import torch

from gesture.checkpoint import write_payload
from gesture.data.batching import Normalisation
from gesture.motion import GENEA_56, Motion, format_bvh, to_pose_features


def random_checkpoint(
    path: Path,
    config: dict,
    template: Motion,
    audio_stats: tuple[np.ndarray | float, np.ndarray | float],
    edit: Callable[[dict], None] | None = None,
    pose_std: float = 0.05,
) -> Path:
    """Write a checkpoint of the module of a resolved run `config` (`{"model": ..., "data": ...}`)
    with random weights (seed 0), in the format `GestureModule.on_save_checkpoint` writes: the skeleton
    `template` (its first frame the mean pose), the audio mean and std (arrays or one value for
    every column) and `pose_std` for every pose column; `edit` is applied before saving."""
    torch.manual_seed(0)
    module = hydra.utils.instantiate(config["model"])
    pose_dim, audio_dim = module.net.decoder.pose_dim, module.net.encoder.audio_dim
    normalisation = Normalisation(
        audio_mean=np.broadcast_to(np.float32(audio_stats[0]), audio_dim).copy(),
        audio_std=np.broadcast_to(np.float32(audio_stats[1]), audio_dim).copy(),
        pose_mean=to_pose_features(template, GENEA_56)[0],
        pose_std=np.full(pose_dim, pose_std, dtype=np.float32),
    )
    checkpoint = {"state_dict": module.state_dict(), "epoch": 0}
    write_payload(checkpoint, normalisation, GENEA_56, format_bvh(template), config)
    if edit is not None:
        edit(checkpoint)
    torch.save(checkpoint, path)
    return path
