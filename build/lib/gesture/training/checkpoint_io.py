"""Checkpoints written atomically: a killed run leaves the previous checkpoint or the whole new one.

`AtomicCheckpointIO` (a Trainer plugin, conf/trainer/default.yaml) writes to a temporary file in the
checkpoint's own folder, syncs it and renames it into place (`gesture.files.atomic_write_bytes`),
also where the system temp folder is on another filesystem (docs/bad_input.md, 'Killed runs'). A
killed write's hidden temporary (`.last.ckpt.XXXX.tmp`) is deleted once untouched for
`stale_temporary_s` seconds, from the folder a checkpoint is saved in and the one a run resumes from.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.utilities.types import _PATH
from lightning.pytorch.plugins.io import TorchCheckpointIO

from gesture.files import atomic_write_bytes, remove_stale_temporaries

log = logging.getLogger(__name__)


class AtomicCheckpointIO(TorchCheckpointIO):
    """`TorchCheckpointIO` whose local saves go through a temporary file beside the target and a
    rename; remote URLs (`s3://...`) are left to Lightning's fsspec transaction.

    Args:
        stale_temporary_s: age (seconds since the last write) from which a temporary file in a
            checkpoint folder counts as a killed write's leftover and is deleted.
    """

    def __init__(self, stale_temporary_s: float) -> None:
        super().__init__()
        self.stale_temporary_s = float(stale_temporary_s)

    def remove_leftovers(self, folder: Path) -> None:
        """Delete stale temporaries of killed checkpoint writes in `folder` (logged)."""
        if folder.is_dir() and (removed := remove_stale_temporaries(folder, self.stale_temporary_s)):
            log.info("%s: deleted %d temporary file(s) left by a killed checkpoint write", folder, removed)

    def load_checkpoint(self, path: _PATH, *args: Any, **kwargs: Any) -> dict[str, Any]:
        if "://" not in str(path):
            self.remove_leftovers(Path(path).parent)
        return super().load_checkpoint(path, *args, **kwargs)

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
        self.remove_leftovers(Path(path).parent)
        buffer = io.BytesIO()
        torch.save(checkpoint, buffer)
        atomic_write_bytes(Path(path), buffer.getvalue())
