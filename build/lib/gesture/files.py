"""File helpers shared by every stage: one way to make a folder (or stop with a one-line error that
names it) and one atomic writer (a temporary file in the same folder, then a rename, so a killed
process leaves either the old file or the whole new one, never a partial file)."""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gesture.errors import InputError

TEMPORARY_SUFFIX = ".tmp"


def ensure_dir(folder: Path | str, what: str = "output folder") -> Path:
    """Create `folder` with its parents if needed and check it is writable; `what` names it in the
    error (for example "feature cache folder (data.cache_dir)"). InputError when a file is in the
    way, permission is missing or the folder is read-only."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as error:
        raise InputError(
            f"{folder}: cannot create the {what}: a file is in the way ({error.filename})"
        ) from None
    except OSError as error:
        raise InputError(f"{folder}: cannot create the {what} ({error.strerror or error})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{folder}: the {what} is not writable")
    return folder


def remove_stale_temporaries(folder: Path, min_age_s: float) -> int:
    """Delete the temporary files that killed atomic writes left in `folder` (hidden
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


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """`with atomic_output(path) as temp:` a writer (our own, ffmpeg, matplotlib) fills `temp`, a
    temporary file beside `path` (folders created as needed); it is renamed to `path` when the block
    ends normally and removed when it raises. InputError when the folder cannot be created."""
    ensure_dir(path.parent, "folder")
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX)
    os.close(handle)
    temp = Path(name)
    try:
        yield temp
        os.chmod(temp, 0o644)  # mkstemp creates 0600; results are meant to be shared
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` atomically, flushed to disk before the rename."""
    with atomic_output(path) as temp, open(temp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
