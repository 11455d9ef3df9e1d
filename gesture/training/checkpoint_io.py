"""Checkpoints written atomically: a killed run leaves the previous checkpoint or the whole new one.

Lightning's own `TorchCheckpointIO` writes through an fsspec transaction whose temporary file lies
in the system temp folder; when that is on another filesystem than the run folder (a tmpfs /tmp,
a cluster's scratch disk) the final move is a copy into the checkpoint path, which a kill can cut
short. `AtomicCheckpointIO` writes to a temporary file in the checkpoint's own folder, syncs it
and renames it into place (`gesture.io.atomic_write_bytes`). The trainer configs pass it to the
Trainer as a plugin (conf/trainer/default.yaml).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.utilities.types import _PATH
from lightning.pytorch.plugins.io import TorchCheckpointIO

from gesture.io import atomic_write_bytes


class AtomicCheckpointIO(TorchCheckpointIO):
    """`TorchCheckpointIO` whose local saves go through a temporary file beside the target and a
    rename; remote URLs (`s3://...`) are left to Lightning's fsspec transaction."""

    def save_checkpoint(
        self, checkpoint: dict[str, Any], path: _PATH, storage_options: Any | None = None
    ) -> None:
        if "://" in str(path):
            super().save_checkpoint(checkpoint, path, storage_options)
            return
        if storage_options is not None:
            raise TypeError(
                f"{type(self).__name__}.save_checkpoint takes no storage_options, got {storage_options!r}"
            )
        buffer = io.BytesIO()
        torch.save(checkpoint, buffer)
        atomic_write_bytes(Path(path), buffer.getvalue())
