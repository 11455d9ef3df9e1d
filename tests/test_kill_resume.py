"""Killed runs: a SIGKILLed training resumes where its last.ckpt stopped (epoch, step, curriculum,
random generators) and ends as an uninterrupted run would, a SIGKILLed caching run leaves no partial cache entry, and checkpoints, BVH and MP4 files are
written to a temporary file beside the target and renamed into place."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import hydra
import numpy as np
import pytest
import torch

import gesture.data.features as features_module
import gesture.files
from gesture.config import compose_config
from gesture.errors import InputError
from gesture.motion import read_bvh, write_bvh
from gesture.render import render_contact_sheet, render_video
from gesture.training.checkpoint_io import AtomicCheckpointIO
from gesture.training.curriculum import SELF_FED_METRIC, curriculum_self_fed_frames
from tests.demo_training import TINY_NET, environment
from tests.rest_motion import rest_pose

REPO = Path(__file__).resolve().parents[1]
POLL_S = 0.02
WAIT_S = 240.0


def wait_for(condition, process: subprocess.Popen) -> None:
    """Poll `condition()` until it holds; fail if `process` ends first or WAIT_S passes."""
    deadline = time.monotonic() + WAIT_S
    while not condition():
        if process.poll() is not None:
            raise AssertionError(f"the process ended (status {process.returncode}) before the condition held")
        if time.monotonic() > deadline:
            process.kill()
            raise AssertionError(f"the condition did not hold within {WAIT_S} s")
        time.sleep(POLL_S)


def kill(process: subprocess.Popen) -> None:
    os.kill(process.pid, signal.SIGKILL)
    assert process.wait(timeout=60) == -signal.SIGKILL


# ----- training -------------------------------------------------------------------------------------


def train_command(demo_dataset: Path, log_dir: Path, cache: Path, *overrides: str) -> list[str]:
    return [
        sys.executable, "-m", "gesture.train", "+experiment=demo", f"data.root={demo_dataset}",
        "data.builder=null", f"data.cache_dir={cache}", f"paths.log_dir={log_dir}", "logger=csv",
        "data.val_free_run_sentences=2", "data.val_recordings=1", *TINY_NET, *overrides,
    ]  # fmt: skip


def epoch_metrics(metrics_csv: Path, name: str) -> dict[int, float]:
    """epoch -> value of an epoch-level metric in a CSVLogger metrics.csv."""
    with metrics_csv.open() as f:
        return {int(row["epoch"]): float(row[name]) for row in csv.DictReader(f) if row.get(name)}


def last_checkpoint(run: Path) -> dict:
    return torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)


@pytest.mark.slow
@pytest.mark.real
def test_killed_training_resumes_equal_to_an_uninterrupted_run(demo_dataset, tmp_path):
    """SIGKILL after the first last.ckpt, then `ckpt_path=last test=true`: the epochs, global step
    and curriculum continue from the saved ones, and with dropout on the weights and every resumed
    epoch's validation scores equal, bit for bit, those of a run that was never interrupted. The
    resume deletes the killed run's stale checkpoint temporaries, and its checkpoints carry its config."""
    log_dir, cache, epochs = tmp_path / "logs", tmp_path / "cache", 4
    common = (f"trainer.max_epochs={epochs}", "+trainer.limit_train_batches=4", "model.encoder.dropout=0.3")
    first = subprocess.Popen(
        train_command(demo_dataset, log_dir, cache, *common),
        cwd=REPO, env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    wait_for(lambda: any(log_dir.glob("train/demo/runs/*/checkpoints/last.ckpt")), first)
    kill(first)
    (killed_run,) = log_dir.glob("train/demo/runs/*")
    saved = last_checkpoint(killed_run)
    epoch, step = saved["epoch"], saved["global_step"]
    assert step > 0 and epoch < epochs - 1
    stale, in_progress = (
        killed_run / "checkpoints" / ".last.ckpt.dead.tmp",
        killed_run / "checkpoints" / ".x.tmp",
    )
    stale.write_bytes(b"partial")
    in_progress.write_bytes(b"partial")
    hours_ago = time.time() - 2 * 3600
    os.utime(stale, (hours_ago, hours_ago))  # a write killed long ago; the other may be in progress

    done = subprocess.run(
        train_command(demo_dataset, log_dir, cache, *common, "ckpt_path=last", "test=true"),
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr[-3000:]
    assert "test/free_run_l1" in done.stdout
    assert not stale.exists() and in_progress.exists()
    (resumed_run,) = set(log_dir.glob("train/demo/runs/*")) - {killed_run}
    metrics = resumed_run / "csv" / "version_0" / "metrics.csv"
    self_fed = epoch_metrics(metrics, SELF_FED_METRIC)
    assert sorted(self_fed) == list(range(epoch + 1, epochs)), "the epochs continue after the saved one"
    curriculum = compose_config("train", ["+experiment=demo", "paths.output_dir=unused"]).callbacks.curriculum
    for resumed_epoch, p in self_fed.items():
        assert p == curriculum_self_fed_frames(resumed_epoch, curriculum.rate, curriculum.max_self_fed)
    assert self_fed[epoch + 1] > 0, "the curriculum is not back at plain teacher forcing"
    with metrics.open() as f:
        steps = [int(row["step"]) for row in csv.DictReader(f) if row.get("train/loss_step")]
    assert min(steps) > step, "the global step continues from the saved one"
    final = last_checkpoint(resumed_run)
    assert final["epoch"] == epochs - 1 and final["global_step"] == step * epochs // (epoch + 1)
    assert final["gesture"]["config"]["paths"]["output_dir"] == str(resumed_run)

    uninterrupted_logs = tmp_path / "uninterrupted"
    done = subprocess.run(
        train_command(demo_dataset, uninterrupted_logs, cache, *common),
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (uninterrupted_run,) = uninterrupted_logs.glob("train/demo/runs/*")
    reference = last_checkpoint(uninterrupted_run)
    assert final["global_step"] == reference["global_step"]
    assert all(
        torch.equal(final["state_dict"][k], reference["state_dict"][k]) for k in reference["state_dict"]
    )
    reference_metrics = uninterrupted_run / "csv" / "version_0" / "metrics.csv"
    for name in ("val/loss", "val/free_run_l1"):
        expected = {e: v for e, v in epoch_metrics(reference_metrics, name).items() if e > epoch}
        assert epoch_metrics(metrics, name) == expected, name


# ----- the feature cache ----------------------------------------------------------------------------

# A caching run whose features take a while and whose second cache entry stalls between being
# written to its temporary file and being renamed (the parent kills it there).
SLOW_CACHING = """
import os, sys, time
from pathlib import Path
import hydra
import gesture.data.features as features_module
from gesture.config import compose_config

root, cache = sys.argv[1], Path(sys.argv[2])
features = features_module.extract_audio_features
def slow_features(*args, **kwargs):
    time.sleep(0.2)
    return features(*args, **kwargs)
features_module.extract_audio_features = slow_features
rename = os.replace
def stalled_rename(source, target):
    if str(target).endswith(".npz") and any(cache.glob("*.npz")):
        time.sleep(600)
    rename(source, target)
os.replace = stalled_rename
overrides = ["+experiment=demo", f"data.root={root}", f"data.cache_dir={cache}", "data.builder=null",
             "data.cache_workers=1", "paths.output_dir=unused"]
hydra.utils.instantiate(compose_config("train", overrides).data).prepare_data()
"""


def make_datamodule(root: Path, cache: Path):
    overrides = [
        "+experiment=demo",
        f"data.root={root}",
        f"data.cache_dir={cache}",
        "data.builder=null",
        "data.cache_workers=1",
    ]  # one process: the calls below are counted in this one
    return hydra.utils.instantiate(compose_config("train", [*overrides, "paths.output_dir=unused"]).data)


@pytest.mark.real
def test_killed_caching_leaves_whole_entries_and_the_next_run_computes_the_rest(
    demo_dataset, tmp_path, monkeypatch
):
    cache = tmp_path / "cache"
    script = tmp_path / "slow_caching.py"
    script.write_text(SLOW_CACHING)
    child = subprocess.Popen(
        [sys.executable, str(script), str(demo_dataset), str(cache)],
        cwd=REPO, env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    wait_for(lambda: any(cache.glob("*.npz")) and any(cache.glob(".*.tmp")), child)
    kill(child)

    entries = sorted(cache.glob("*.npz"))
    assert len(entries) == 1 and len(list(cache.glob(".*.tmp"))) == 1
    with np.load(entries[0], allow_pickle=False) as entry:
        assert entry["audio"].shape[1] == 40 and entry["poses"].shape == (entry["audio"].shape[0], 672)

    (left,) = cache.glob(".*.tmp")
    hours_ago = time.time() - 2 * 3600
    os.utime(left, (hours_ago, hours_ago))  # the killed run's file, as the next day's run finds it
    in_progress = cache / ".other-run.npz.abcd.tmp"  # a write another process is doing right now
    in_progress.write_bytes(b"partial")

    calls = []
    features = features_module.extract_audio_features
    monkeypatch.setattr(
        features_module,
        "extract_audio_features",
        lambda path, **kw: calls.append(path) or features(path, **kw),
    )
    datamodule = make_datamodule(demo_dataset, cache)
    datamodule.prepare_data()
    splits = datamodule.hparams.splits
    recordings = [r for split in splits for r in datamodule.split_recordings(split, build=False)]
    assert len(calls) == len(recordings) - 1, "only the recordings without a whole entry are computed"
    assert len(set(calls)) == len(calls)
    entries = [p for p in cache.glob("*.npz") if not p.name.startswith("normalisation-")]
    assert len(entries) == len(recordings)
    assert not left.exists(), "the stale temporary file of the killed run is deleted"
    assert in_progress.exists(), "a fresh temporary file may be another run's write: kept"


# ----- atomic files -----------------------------------------------------------------------------------


def leftovers(folder: Path) -> list[Path]:
    """Temporary files (`.NAME.XXXX.tmp`) left in a folder."""
    return sorted(folder.glob(".*.tmp"))


def failing_fsync(fd: int) -> None:
    raise OSError(28, "No space left on device")


def record_renames(monkeypatch) -> list[tuple[Path, Path]]:
    """Record every os.replace(source, target) (and still rename)."""
    renames: list[tuple[Path, Path]] = []
    rename = os.replace

    def recording(source, target):
        renames.append((Path(source), Path(target)))
        rename(source, target)

    monkeypatch.setattr(os, "replace", recording)
    return renames


def assert_written_beside_and_renamed(renames: list[tuple[Path, Path]], target: Path) -> None:
    (source,) = [s for s, t in renames if t == target]
    assert source.parent == target.parent and source.name.startswith(f".{target.name}.")


def test_checkpoints_are_written_beside_the_target_and_renamed(tmp_path, monkeypatch):
    target = tmp_path / "checkpoints" / "last.ckpt"
    io = AtomicCheckpointIO(stale_temporary_s=300)
    renames = record_renames(monkeypatch)
    io.save_checkpoint({"epoch": 3, "weights": torch.arange(5.0)}, target)
    assert_written_beside_and_renamed(renames, target)
    assert torch.load(target, weights_only=True)["epoch"] == 3

    monkeypatch.setattr(gesture.files.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="No space left"):
        io.save_checkpoint({"epoch": 4, "weights": torch.arange(5.0)}, target)
    assert torch.load(target, weights_only=True)["epoch"] == 3, "a failed save keeps the previous checkpoint"
    assert leftovers(target.parent) == []


def test_checkpoint_saves_delete_the_stale_temporaries_of_killed_writes(tmp_path):
    folder = tmp_path / "checkpoints"
    folder.mkdir()
    stale, recent = folder / ".last.ckpt.dead.tmp", folder / ".epoch_001.ckpt.busy.tmp"
    for leftover in (stale, recent):
        leftover.write_bytes(b"partial")
    hours_ago = time.time() - 2 * 3600
    os.utime(stale, (hours_ago, hours_ago))
    AtomicCheckpointIO(stale_temporary_s=300).save_checkpoint({"epoch": 1}, folder / "last.ckpt")
    assert leftovers(folder) == [recent], (
        "only the old leftover is deleted; a recent one may be a write in progress"
    )


def test_training_configs_save_checkpoints_atomically(tmp_path):
    for trainer in ("cpu", "gpu", "ddp"):
        cfg = compose_config(
            "train",
            [
                "+experiment=demo",
                f"trainer={trainer}",
                "trainer.accelerator=cpu",
                f"paths.output_dir={tmp_path}",
            ],
        )
        built = hydra.utils.instantiate(cfg.trainer, logger=False, enable_progress_bar=False)
        assert isinstance(built.strategy.checkpoint_io, AtomicCheckpointIO), trainer


def test_bvh_files_are_written_beside_the_target_and_renamed(tmp_path, monkeypatch):
    target = tmp_path / "out.bvh"
    renames = record_renames(monkeypatch)
    write_bvh(rest_pose(5), target)
    assert_written_beside_and_renamed(renames, target)

    monkeypatch.setattr(gesture.files.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="No space left"):
        write_bvh(rest_pose(9), target)
    assert read_bvh(target).num_frames == 5, "a failed write keeps the previous file"
    assert leftovers(tmp_path) == []


def test_videos_and_sheets_are_written_beside_the_target_and_renamed(tmp_path, monkeypatch):
    video, sheet = tmp_path / "out.mp4", tmp_path / "out.png"
    renames = record_renames(monkeypatch)
    render_video(rest_pose(6), None, video)
    render_contact_sheet(rest_pose(6), sheet, frames=2)
    assert_written_beside_and_renamed(renames, video)
    assert_written_beside_and_renamed(renames, sheet)
    before = video.read_bytes()

    not_audio = tmp_path / "speech.wav"
    not_audio.write_bytes(b"not audio at all")
    with pytest.raises(InputError, match="ffmpeg could not write"):
        render_video(rest_pose(6), not_audio, video)
    assert video.read_bytes() == before, "a failed render keeps the previous video"
    assert leftovers(tmp_path) == []
