"""The feature cache under DDP, with 2 gloo processes through Lightning's Trainer (which calls
`prepare_data` in the first process of the machine, inside its own barrier, then `setup` in every
process): the first fills the cache while the other waits, then both read the same files; nothing is
computed twice, and a failure in the first stops the other with a one-line error instead of leaving
it waiting or dropping its connection."""

from __future__ import annotations

import json
import multiprocessing
import os
import socket
import time
from pathlib import Path

import lightning as L
import numpy as np
import soundfile as sf
import torch
from lightning.pytorch.strategies import DDPStrategy

import gesture.data.features as features_module
import gesture.data.statistics as statistics_module
from gesture.data.cache import CachedRecording
from gesture.data.features import RecordingFeatures
from gesture.data.layouts.recordings import Recording
from gesture.data.transcripts import read_transcript
from gesture.motion.representation import FEATURES_PER_JOINT
from tests.test_datamodule import SENTENCES, make_datamodule, mapped_view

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
    frames = int(sf.info(recording.audio).duration * self.fps)
    rng = np.random.default_rng(frames)
    audio = rng.normal(size=(frames, 2 * self.audio["n_mfcc"])).astype(np.float32)
    poses = (
        rng.normal(size=(frames, FEATURES_PER_JOINT * len(self.pose_joints))).astype(np.float32)
        if recording.motion
        else None
    )
    return CachedRecording(recording.name, key, audio, poses, tuple(read_transcript(recording.transcript)))


class TinyModule(L.LightningModule):
    """One weight fitted to the audio's mean: enough for Lightning to run a step."""

    def __init__(self):
        super().__init__()
        self.weight = torch.nn.Parameter(torch.zeros(()))

    def training_step(self, batch: dict, index: int) -> torch.Tensor:
        return (self.weight - batch["audio"].mean()) ** 2

    def validation_step(self, batch: dict, index: int) -> None:
        return None

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def rank_process(rank: int, port: int, root: Path, cache: Path, out: Path) -> None:
    """One DDP process as a launcher starts it: one step of `Trainer.fit`; writes what it read."""
    os.environ |= {"MASTER_ADDR": "127.0.0.1", "MASTER_PORT": str(port), "WORLD_SIZE": str(WORLD),
                   "NODE_RANK": "0", "LOCAL_RANK": str(rank), "RANK": str(rank)}  # fmt: skip
    features_module.RecordingFeatures.__call__ = counted(quick_entry, out / f"features-rank{rank}.log")
    statistics_module.ColumnMoments = counted(
        statistics_module.ColumnMoments, out / f"statistics-rank{rank}.log"
    )
    result: dict = {}
    dm = make_datamodule(root, cache, SENTENCES, "data.cache_workers=2")
    trainer = L.Trainer(
        accelerator="cpu", devices=WORLD, strategy=DDPStrategy(process_group_backend="gloo"), max_epochs=1,
        limit_train_batches=1, limit_val_batches=1, num_sanity_val_steps=0, use_distributed_sampler=False,
        logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
    )  # fmt: skip
    if rank == 0:
        time.sleep(0.5)  # the other process reaches setup first and must wait for the cache
    try:
        trainer.fit(TinyModule(), datamodule=dm)
        result["pose_std"] = dm.normalisation.pose_std.tolist()
        result["sentences"] = {s: [item["name"] for item in d] for s, d in dm.datasets.items()}
        result["mapped"] = all(mapped_view(x.poses) for x in dm.datasets["train"].samples)
    except Exception as error:  # what the command line prints: one line for an InputError
        result["error"] = f"{type(error).__name__}: {error}"
    (out / f"rank{rank}.json").write_text(json.dumps(result))


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def run_ranks(root: Path, cache: Path, out: Path) -> list[dict]:
    out.mkdir()
    context = multiprocessing.get_context("fork")
    port = free_port()
    processes = [context.Process(target=rank_process, args=(r, port, root, cache, out)) for r in range(WORLD)]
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
    assert first["error"].startswith("DataNotFoundError: ") and "no_dataset" in first["error"]
    assert other["error"] == (
        "InputError: another process stopped while filling the feature cache (data.cache_dir): "
        "see its error above"
    )
