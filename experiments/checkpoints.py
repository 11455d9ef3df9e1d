"""Checkpoints with random weights in the format `gesture.train` writes, for benchmarks and tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import hydra
import numpy as np
import torch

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
    with random weights (seed 0), as `GestureModule.on_save_checkpoint` writes it: the skeleton
    `template` (its first frame the mean pose), the audio mean and std (arrays or one value for
    every column) and `pose_std` for every pose column; `edit` is applied before saving."""
    torch.manual_seed(0)
    module = hydra.utils.instantiate(config["model"])
    module.audio_mean.copy_(torch.as_tensor(audio_stats[0]))
    module.audio_std.copy_(torch.as_tensor(audio_stats[1]))
    module.pose_mean.copy_(torch.from_numpy(to_pose_features(template, GENEA_56)[0]))
    module.pose_std.fill_(pose_std)
    module.pose_joints, module.template_bvh, module.run_config = list(GENEA_56), format_bvh(template), config
    checkpoint = {"state_dict": module.state_dict(), "epoch": 0}
    module.on_save_checkpoint(checkpoint)
    if edit is not None:
        edit(checkpoint)
    torch.save(checkpoint, path)
    return path
