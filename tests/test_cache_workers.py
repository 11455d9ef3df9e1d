"""Cold caching in worker processes: the same entries as one process, errors named, a run killed in
the middle leaves only whole entries, which the next run keeps, and its workers exit with it. A warm
cache is read within the open-file limit, and from a read-only folder."""

from __future__ import annotations

import errno
import multiprocessing
import os
import resource
import signal
import time
from pathlib import Path

import numpy as np
import pytest

import gesture.data.mapped as mapped_module
from gesture.data.cache import CachedRecording, cached_recordings, load_entry
from gesture.data.layouts.recordings import Recording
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
    rng = np.random.default_rng(list(recording.audio.read_bytes()))
    frames = int(rng.integers(20, 60))
    audio = rng.normal(size=(frames, 4)).astype(np.float32)
    poses = rng.normal(size=(frames, 6)).astype(np.float32)
    return CachedRecording(recording.name, key, audio, poses, (Word(0.0, 0.5, recording.name),))


def slow_synthetic(recording: Recording, key: str) -> CachedRecording:
    time.sleep(0.4)
    return synthetic(recording, key)


def broken_synthetic(recording: Recording, key: str) -> CachedRecording:
    if recording.name == "rec5":
        raise InputError(f"{recording.audio}: unreadable audio")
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


def pid_then_sleep(recording: Recording, key: str) -> CachedRecording:
    """Leaves this worker's process id in a file beside the inputs, then computes for a long time."""
    (recording.audio.parent / f"worker-{os.getpid()}").touch()
    time.sleep(60)
    return synthetic(recording, key)


def fill_cache_slowly(inputs: list[Recording], cache: Path) -> None:
    cached_recordings(inputs, cache, SETTINGS, pid_then_sleep, workers=2, progress=False)


def running(pid: int) -> bool:
    """Whether process `pid` exists and is not a zombie waiting to be reaped."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] == "Z")


def test_workers_exit_when_the_caching_process_is_killed(tmp_path):
    inputs = recordings(tmp_path / "in")
    run = multiprocessing.get_context("fork").Process(
        target=fill_cache_slowly, args=(inputs, tmp_path / "cache")
    )
    run.start()
    deadline = time.monotonic() + 60
    while len(workers := list((tmp_path / "in").glob("worker-*"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)
    pids = [int(path.name.split("-")[1]) for path in workers]
    assert len(pids) == 2 and all(running(pid) for pid in pids)
    os.kill(run.pid, signal.SIGKILL)
    run.join()
    deadline = time.monotonic() + 5
    while any(running(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = [pid for pid in pids if running(pid)]
    for pid in alive:  # leave nothing behind when the test fails
        os.kill(pid, signal.SIGKILL)
    assert not alive, "workers outlive the killed caching process"


@pytest.fixture
def warm_cache(tmp_path) -> tuple[list[Recording], Path]:
    inputs, cache = recordings(tmp_path / "in"), tmp_path / "cache"
    cached_recordings(inputs, cache, SETTINGS, synthetic, workers=1, progress=False)
    return inputs, cache


def test_a_low_open_file_limit_is_raised_for_the_mapped_entries(warm_cache):
    inputs, cache = warm_cache
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    open_now = len(os.listdir("/dev/fd"))
    resource.setrlimit(resource.RLIMIT_NOFILE, (open_now + RECORDINGS // 2, hard))
    try:
        entries = cached_recordings(inputs, cache, SETTINGS, None, progress=False)
        raised = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
    assert raised >= open_now + RECORDINGS
    assert_same_entries(cached_recordings(inputs, cache, SETTINGS, None, progress=False), entries)


def test_too_few_open_files_is_a_one_line_error_not_a_rebuild(warm_cache, monkeypatch):
    inputs, cache = warm_cache
    monkeypatch.setattr(mapped_module.resource, "getrlimit", lambda which: (24, 24))
    with pytest.raises(InputError, match=r"open files are needed.*\(ulimit -n \d+\)"):
        cached_recordings(inputs, cache, SETTINGS, synthetic, progress=False)
    monkeypatch.undo()

    def out_of_files(*args, **kwargs):
        raise OSError(errno.EMFILE, "Too many open files")

    before = {path: path.stat().st_mtime_ns for path in cache.glob("rec*.npz")}
    monkeypatch.setattr(mapped_module.mmap, "mmap", out_of_files)
    with pytest.raises(InputError, match=r"rec0-\w+\.npz: .*too many open files.*ulimit -n"):
        cached_recordings(inputs, cache, SETTINGS, synthetic, progress=False)
    assert {path: path.stat().st_mtime_ns for path in cache.glob("rec*.npz")} == before, "no entry rebuilt"


def test_a_read_only_warm_cache_is_read(warm_cache, monkeypatch):
    inputs, cache = warm_cache
    want = cached_recordings(inputs, cache, SETTINGS, synthetic, progress=False)
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda path, mode: real_access(path, mode) and Path(path) != cache)
    before = sorted((path.name, path.stat().st_mtime_ns) for path in cache.iterdir())
    cache.chmod(0o555)  # refused writes also where this test runs as root (os.access above)
    try:
        got = cached_recordings(inputs, cache, SETTINGS, synthetic, progress=False)
    finally:
        cache.chmod(0o755)
    assert_same_entries(got, want)
    assert sorted((path.name, path.stat().st_mtime_ns) for path in cache.iterdir()) == before
