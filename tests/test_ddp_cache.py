"""The feature cache under DDP, with 2 gloo processes: the first process of the machine fills it
while the other waits, then both read the same files; nothing is computed twice, and a failure in
the first stops the other with a one-line error instead of leaving it waiting."""

from __future__ import annotations

import json
import multiprocessing
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import soundfile as sf
import torch.distributed as dist

import gesture.data.datamodule as datamodule_module
import gesture.data.features as features_module
from gesture.data.cache import CachedRecording
from gesture.data.features import RecordingFeatures
from gesture.data.genea import Recording
from gesture.data.transcripts import read_transcript
from gesture.motion.representation import FEATURES_PER_JOINT
from tests.test_datamodule import make_datamodule, mapped_view

WORLD = 2


def counted(function, log: Path):
    """`function`, appending a line to `log` at each call (from any process)."""

    def counting(*args, **kwargs):
        with log.open("a") as file:
            file.write("call\n")
        return function(*args, **kwargs)

    return counting


def quick_entry(self: RecordingFeatures, recording: Recording, key: str) -> CachedRecording:
    """Random features as long as the recording and its real words: the test is about who computes."""
    frames = int(sf.info(recording.wav).duration * self.fps)
    rng = np.random.default_rng(frames)
    audio = rng.normal(size=(frames, 2 * self.audio["n_mfcc"])).astype(np.float32)
    poses = (
        rng.normal(size=(frames, FEATURES_PER_JOINT * len(self.pose_joints))).astype(np.float32)
        if recording.bvh
        else None
    )
    return CachedRecording(recording.name, key, audio, poses, tuple(read_transcript(recording.tsv)))


def rank_process(rank: int, root: Path, cache: Path, out: Path) -> None:
    """One DDP process: `setup("fit")` as Lightning calls it on every rank; writes what it read."""
    dist.init_process_group("gloo", init_method=f"file://{out / 'rendezvous'}", rank=rank, world_size=WORLD)
    features_module.RecordingFeatures.__call__ = counted(quick_entry, out / f"features-rank{rank}.log")
    datamodule_module.ColumnMoments = counted(
        datamodule_module.ColumnMoments, out / f"statistics-rank{rank}.log"
    )
    result: dict = {}
    try:
        dm = make_datamodule(root, cache, "data.cache_workers=2")
        dm.trainer = SimpleNamespace(local_rank=rank, global_rank=rank, world_size=WORLD)
        if rank == 0:
            time.sleep(0.5)  # the other process reaches setup first and must wait for the cache
        dm.setup("fit")
        result["pose_std"] = dm.normalisation.pose_std.tolist()
        result["sentences"] = {s: [item["name"] for item in d] for s, d in dm.datasets.items()}
        result["mapped"] = all(mapped_view(x.poses) for x in dm.datasets["train"].samples)
    except ValueError as error:
        result["error"] = str(error)
    (out / f"rank{rank}.json").write_text(json.dumps(result))
    dist.destroy_process_group()


def run_ranks(root: Path, cache: Path, out: Path) -> list[dict]:
    out.mkdir()
    context = multiprocessing.get_context("fork")
    processes = [context.Process(target=rank_process, args=(r, root, cache, out)) for r in range(WORLD)]
    for process in processes:
        process.start()
    for process in processes:
        process.join(timeout=300)
        assert process.exitcode == 0
    return [json.loads((out / f"rank{r}.json").read_text()) for r in range(WORLD)]


def calls(log: Path) -> int:
    return len(log.read_text().splitlines()) if log.exists() else 0


def test_the_first_process_fills_the_cache_and_the_other_reads_it(demo_dataset, tmp_path):
    cache, out = tmp_path / "cache", tmp_path / "out"
    first, other = run_ranks(demo_dataset, cache, out)
    assert "error" not in first and "error" not in other, (first, other)
    recordings = len(list(demo_dataset.glob("*/wav/*.wav")))
    assert calls(out / "features-rank0.log") == recordings, "each recording computed once"
    assert calls(out / "features-rank1.log") == 0, "the other process computes no features"
    assert calls(out / "statistics-rank1.log") == 0, "nor the statistics"
    assert first == other and first["mapped"]
    assert not list(cache.glob(".*")), "no temporary file is left"


def test_a_failure_in_the_first_process_stops_the_other(tmp_path):
    first, other = run_ranks(tmp_path / "no_dataset", tmp_path / "cache", tmp_path / "out")
    assert "no_dataset" in first["error"]
    assert "process that fills the feature cache (data.cache_dir) failed" in other["error"]
