"""Per-recording feature cache: audio features, pose features and words, keyed by content.

`cached_recordings` returns one `CachedRecording` per recording, computing only the missing entries.
An entry is one `.npz` file `<recording>-<key>.npz`, the key hashing the bytes of the recording's
WAV, BVH and TSV and every setting that changes the result (feature settings, pose joints, fps,
`CACHE_VERSION`). Entries are written atomically (a killed run's hidden temporary is deleted once
`STALE_TEMPORARY_S` old); reading one runs no audio, BVH or transcript code, and its audio and poses
are memory-mapped (`gesture.data.mapped`). File digests: `gesture.data.digests`.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import logging
import mmap
import os
import threading
import time
import zipfile
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.data.digests import FileDigests
from gesture.data.genea import Recording
from gesture.data.mapped import allow_open_files, map_entry, map_member
from gesture.data.transcripts import Word
from gesture.errors import InputError
from gesture.files import atomic_write_bytes, ensure_dir, remove_stale_temporaries

log = logging.getLogger(__name__)

CACHE_VERSION = 1
_PARENT_POLL_S = 0.5
"""Seconds between a caching worker's checks that the process that started it is alive."""
CACHE_FOLDER = "feature cache folder (data.cache_dir)"
STALE_TEMPORARY_S = 3600.0
"""A temporary entry file untouched this long (seconds) was left by a killed run: it is deleted.
Writing an entry takes well under a second, so no live write is that old."""


@dataclass(frozen=True)
class CachedRecording:
    """What the cache holds for one recording.

    audio: (frames, audio_dim) float32 features at the dataset's fps.
    poses: (frames, pose_dim) float32 pose features, or None for audio-only (test) recordings;
        when present it has the same number of frames as `audio`.
    words: the transcript, seconds.
    mapping: the memory map of the entry file that `audio` and `poses` view, when read from the cache.
    """

    name: str
    key: str
    audio: np.ndarray
    poses: np.ndarray | None
    words: tuple[Word, ...]
    mapping: mmap.mmap | None = None


def available_cores() -> int:
    """The CPU cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def settings_digest(settings: dict) -> str:
    """A short digest of a JSON-able settings dict (keys sorted), including CACHE_VERSION."""
    text = json.dumps({"version": CACHE_VERSION, **settings}, sort_keys=True, default=str)
    return hashlib.blake2b(text.encode(), digest_size=10).hexdigest()


def entry_key(recording: Recording, digests: FileDigests, settings_key: str) -> str:
    """The cache key of one recording: its input files' digests and the settings digest."""
    parts = [settings_key]
    for path in (recording.wav, recording.bvh, recording.tsv):
        parts.append(digests.digest(path) if path is not None else "-")
    return hashlib.blake2b("|".join(parts).encode(), digest_size=12).hexdigest()


def entry_path(cache_dir: Path, recording: Recording, key: str) -> Path:
    return cache_dir / f"{recording.name}-{key}.npz"


def save_entry(path: Path, entry: CachedRecording) -> None:
    """Write one entry atomically."""
    words = entry.words
    arrays = {
        "version": np.array(CACHE_VERSION),
        "audio": entry.audio.astype(np.float32),
        "word_times": np.array([[w.start, w.end] for w in words], dtype=np.float64).reshape(-1, 2),
        "word_texts": np.array([w.text for w in words], dtype=np.str_),
    }
    if entry.poses is not None:
        arrays["poses"] = entry.poses.astype(np.float32)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    atomic_write_bytes(path, buffer.getvalue())


def load_entry(path: Path, name: str, key: str) -> CachedRecording | None:
    """Read one entry, its audio and poses memory-mapped (`map_member`); None when it is missing,
    unreadable or of another CACHE_VERSION."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if int(data["version"]) != CACHE_VERSION:
                return None
            times = data["word_times"]
            texts = data["word_texts"]
            words = tuple(Word(float(s), float(e), str(t)) for (s, e), t in zip(times, texts, strict=True))
            members = {info.filename: info for info in data.zip.infolist()}
        mapping = map_entry(path)
        audio = map_member(mapping, members["audio.npy"])
        poses = map_member(mapping, members["poses.npy"]) if "poses.npy" in members else None
        return CachedRecording(name=name, key=key, audio=audio, poses=poses, words=words, mapping=mapping)
    except OSError as error:
        if error.errno in (errno.EMFILE, errno.ENFILE):  # the entry is fine: the process is out of files
            raise InputError(
                f"{path}: cannot open the feature cache entry: too many open files ({error.strerror}); "
                "each cached recording keeps one open: raise the limit (ulimit -n)"
            ) from None
        log.warning("cache entry %s is unreadable (%s); it will be rebuilt", path, error)
        return None
    except (ValueError, KeyError, zipfile.BadZipFile) as error:
        log.warning("cache entry %s is unreadable (%s); it will be rebuilt", path, error)
        return None


def release_pages(entry: CachedRecording) -> None:
    """Drop the entry's mapped pages from this process (they stay in the page cache, and are read
    again when touched): a pass over every entry then holds one entry's pages at a time."""
    if entry.mapping is not None:
        entry.mapping.madvise(mmap.MADV_DONTNEED)


def cached_recordings(
    recordings: list[Recording],
    cache_dir: Path,
    settings: dict,
    compute: Callable[[Recording, str], CachedRecording] | None,
    workers: int = 1,
    progress: bool = True,
) -> list[CachedRecording]:
    """Every recording's entry (memory-mapped), in the order of `recordings`, computing and caching
    only those that are missing.

    `compute(recording, key)` builds an entry from the input files; it is called only on a miss, in
    `workers` processes at once when there is more than one miss (`compute` is then pickled: a
    module-level function or an instance of a module-level class). Each entry is written atomically
    as soon as it is computed, so a killed run keeps the entries it finished and leaves no partial
    one. `compute=None` reads only: a missing entry is an InputError (a process that waits for
    another to fill the cache).
    """
    allow_open_files(len(recordings))
    digests = FileDigests(cache_dir)
    settings_key = settings_digest(settings)
    found: list[CachedRecording | None] = []
    missing: list[tuple[int, Recording, str, Path]] = []
    for index, recording in enumerate(recordings):
        key = entry_key(recording, digests, settings_key)
        path = entry_path(cache_dir, recording, key)
        found.append(load_entry(path, recording.name, key))
        if found[-1] is None:
            missing.append((index, recording, key, path))
    if compute is None:
        if missing:
            raise InputError(
                f"{missing[0][3]}: feature cache entry missing after the first process of this machine "
                f"filled the cache ({len(missing)} missing); data.cache_dir must be one folder all of them see"
            )
        return found
    if missing:  # a warm cache is only read: it may be a read-only folder
        ensure_dir(cache_dir, CACHE_FOLDER)
        stale = remove_stale_temporaries(cache_dir, STALE_TEMPORARY_S)
        if stale:
            log.info("feature cache %s: deleted %d temporary file(s) left by a killed run", cache_dir, stale)
        log.info(
            "feature cache %s: %d cached, %d to compute", cache_dir, len(found) - len(missing), len(missing)
        )
    if os.access(cache_dir, os.W_OK | os.X_OK):
        digests.save()
    for index, recording, key, path in _build_entries(missing, compute, workers, progress):
        found[index] = load_entry(path, recording.name, key)
        if found[index] is None:
            raise InputError(f"{path}: the feature cache entry just written cannot be read back")
    return found


def _build_entry(
    compute: Callable[[Recording, str], CachedRecording],
    index: int,
    recording: Recording,
    key: str,
    path: Path,
) -> None:
    """Compute the entry of `recordings[index]` and write it atomically (in a worker process, or in
    this one)."""
    save_entry(path, compute(recording, key))


def _build_entries(
    missing: list[tuple[int, Recording, str, Path]],
    compute: Callable[[Recording, str], CachedRecording],
    workers: int,
    progress: bool,
) -> Iterator[tuple[int, Recording, str, Path]]:
    """Build the `missing` entries, in `workers` processes when more than one is missing; yields each
    one's (index, recording, key, path) once it is on disk, in the order they finish. The first error stops
    the others (those running finish their own entry, whole)."""
    from tqdm.auto import tqdm

    bar = tqdm(total=len(missing), desc="caching features", unit="rec", disable=not progress or not missing)
    with bar:
        if workers <= 1 or len(missing) <= 1:
            for item in missing:
                _build_entry(compute, *item)
                bar.update()
                yield item
            return
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(missing)), initializer=_exit_with_parent, initargs=(os.getpid(),)
        )
        with pool:
            futures = {pool.submit(_build_entry, compute, *item): item for item in missing}
            try:
                for future in as_completed(futures):
                    future.result()
                    bar.update()
                    yield futures[future]
            finally:
                for future in futures:
                    future.cancel()


def _exit_with_parent(parent: int) -> None:
    """In a caching worker: exit at once when the process `parent` that started it is gone (killed
    with SIGKILL, it cannot stop its workers), instead of computing on as an orphan."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
