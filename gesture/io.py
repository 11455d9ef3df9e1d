"""Atomic file writes: a temporary file in the same folder, then a rename, so a killed process
leaves either the old file or the whole new one, never a partial file."""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

TEMPORARY_SUFFIX = ".tmp"


def remove_stale_temporaries(folder: Path, min_age_s: float) -> int:
    """Delete the temporary files that killed `atomic_write_bytes` calls left in `folder` (hidden
    `.NAME.*.tmp` files) once their last write is `min_age_s` seconds old, so a write still in
    progress elsewhere is left alone; returns how many were deleted."""
    removed = 0
    now = time.time()
    for tmp in folder.glob(f".*{TEMPORARY_SUFFIX}"):
        try:
            if now - tmp.stat().st_mtime >= min_age_s:
                tmp.unlink()
                removed += 1
        except FileNotFoundError:  # another process removed or renamed it meanwhile
            continue
    return removed


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
