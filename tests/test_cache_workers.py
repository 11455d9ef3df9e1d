"""Cold caching in worker processes: the same entries as one process, errors named, and a run
killed in the middle leaves only whole entries, which the next run keeps."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from gesture.data.cache import CachedRecording, cached_recordings, load_entry
from gesture.data.genea import Recording
from gesture.data.transcripts import Word
from gesture.errors import InputError
from tests.test_datamodule import mapped_view

SETTINGS = {"fps": 30}
RECORDINGS = 8


def recordings(folder: Path) -> list[Recording]:
    """Tiny input files: only their bytes matter (they key the entries)."""
    folder.mkdir(parents=True, exist_ok=True)
    found = []
    for i in range(RECORDINGS):
        wav = folder / f"rec{i}.wav"
        wav.write_bytes(f"recording {i}".encode())
        found.append(Recording(f"rec{i}", wav, None, None))
    return found


def synthetic(recording: Recording, key: str) -> CachedRecording:
    """An entry that depends on the recording's bytes, seconds of frames long."""
    rng = np.random.default_rng(list(recording.wav.read_bytes()))
    frames = int(rng.integers(20, 60))
    audio = rng.normal(size=(frames, 4)).astype(np.float32)
    poses = rng.normal(size=(frames, 6)).astype(np.float32)
    return CachedRecording(recording.name, key, audio, poses, (Word(0.0, 0.5, recording.name),))


def slow_synthetic(recording: Recording, key: str) -> CachedRecording:
    time.sleep(0.4)
    return synthetic(recording, key)


def broken_synthetic(recording: Recording, key: str) -> CachedRecording:
    if recording.name == "rec5":
        raise InputError(f"{recording.wav}: unreadable audio")
    return synthetic(recording, key)


def entry_arrays(entry: CachedRecording) -> tuple:
    return entry.name, entry.key, np.array(entry.audio), np.array(entry.poses), entry.words


def assert_same_entries(got: list[CachedRecording], want: list[CachedRecording]) -> None:
    for a, b in zip(got, want, strict=True):
        name, key, audio, poses, words = entry_arrays(a)
        assert (name, key, words) == (b.name, b.key, b.words)
        np.testing.assert_array_equal(audio, b.audio)
        np.testing.assert_array_equal(poses, b.poses)


def test_workers_build_the_entries_one_process_builds(tmp_path):
    inputs = recordings(tmp_path / "in")
    parallel = cached_recordings(
        inputs, tmp_path / "parallel", SETTINGS, synthetic, workers=2, progress=False
    )
    serial = cached_recordings(inputs, tmp_path / "serial", SETTINGS, synthetic, workers=1, progress=False)
    assert [e.name for e in parallel] == [r.name for r in inputs]
    assert_same_entries(parallel, serial)
    assert all(mapped_view(e.audio) for e in parallel)


def test_an_error_in_a_worker_is_the_users_one_line_error(tmp_path):
    inputs = recordings(tmp_path / "in")
    with pytest.raises(InputError, match=r"rec5\.wav: unreadable audio"):
        cached_recordings(inputs, tmp_path / "cache", SETTINGS, broken_synthetic, workers=2, progress=False)


def fill_cache_in_own_group(inputs: list[Recording], cache: Path) -> None:
    os.setpgid(0, 0)  # so the test can kill this process and its workers at once
    cached_recordings(inputs, cache, SETTINGS, slow_synthetic, workers=2, progress=False)


def test_a_kill_in_the_middle_leaves_only_whole_entries(tmp_path):
    inputs, cache = recordings(tmp_path / "in"), tmp_path / "cache"
    run = multiprocessing.get_context("fork").Process(target=fill_cache_in_own_group, args=(inputs, cache))
    run.start()
    deadline = time.monotonic() + 60
    while len(list(cache.glob("rec*.npz"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(run.pid, signal.SIGKILL)
    run.join()
    written = sorted(cache.glob("rec*.npz"))
    assert 2 <= len(written) < RECORDINGS, "the kill came in the middle of the run"
    for path in written:
        name = path.name.split("-")[0]
        entry = load_entry(path, name, path.stem.split("-")[1])
        assert entry is not None, f"{path.name} is not a whole entry"
        (recording,) = [r for r in inputs if r.name == name]
        assert_same_entries([entry], [synthetic(recording, entry.key)])
    before = {path: path.stat().st_mtime_ns for path in written}
    again = cached_recordings(inputs, cache, SETTINGS, synthetic, workers=2, progress=False)
    assert_same_entries(again, [synthetic(r, e.key) for r, e in zip(inputs, again, strict=True)])
    assert {path: path.stat().st_mtime_ns for path in written} == before, "finished entries are kept"
