"""Training end to end on the embedded demo dataset, as a user runs it (slow: real `fit` calls)."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from gesture.checkpoint import read_checkpoint
from gesture.training.curriculum import SELF_FED_METRIC
from tests.demo_training import TINY_NET, best_checkpoint, load_module, run, train_command, train_demo

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def shuffled_run(demo_dataset, tmp_path_factory) -> Path:
    """The control: the same training on audio shuffled across sentences."""
    log_dir = tmp_path_factory.mktemp("runs") / "shuffled"
    train_demo(log_dir, demo_dataset, "data.shuffle_train_audio=true", "experiment_name=demo_shuffled")
    return log_dir


def test_demo_training_writes_checkpoints_and_tensorboard(demo_run):
    log_dir, stdout = demo_run
    assert "best checkpoint:" in stdout and "tensorboard --logdir" in stdout
    assert list(log_dir.glob("train/demo/runs/*/checkpoints/last.ckpt"))
    assert list(log_dir.glob("train/demo/runs/*/checkpoints/epoch_*.ckpt"))
    assert list(log_dir.glob("train/demo/runs/*/tensorboard/events.out.tfevents.*"))


def free_running_l1(checkpoint: Path, demo_dataset: Path, cache: Path) -> tuple[float, float]:
    """(model, mean pose) free-running L1 over every validation sentence.

    Each model sees audio standardised with its own checkpoint's statistics; its output is mapped
    back to raw pose features and scored in the units of the real-pairing training statistics, so
    models trained on different data are compared on one scale.
    """
    from tests.test_datamodule import make_datamodule

    module = load_module(checkpoint).eval()
    stats = read_checkpoint(checkpoint)["gesture"]
    dm = make_datamodule(demo_dataset, cache)
    dm.setup("fit")
    norm = dm.normalisation
    model_error, mean_error, count = 0.0, 0.0, 0
    for sample in dm.datasets["val"].samples:
        audio = (torch.from_numpy(sample.audio) - stats["audio_mean"]) / stats["audio_std"]
        with torch.no_grad():
            generated = module.generate(audio[None])[0] * stats["pose_std"] + stats["pose_mean"]
        target = (sample.poses - norm.pose_mean) / norm.pose_std
        scored = (generated.numpy() - norm.pose_mean) / norm.pose_std
        model_error += float(np.abs(scored - target).sum())
        mean_error += float(np.abs(target).sum())
        count += target.size
    return model_error / count, mean_error / count


@pytest.mark.real
def test_demo_model_learns_from_the_audio(demo_checkpoint, shuffled_run, demo_dataset, tmp_path):
    real, mean_pose = free_running_l1(demo_checkpoint, demo_dataset, tmp_path / "cache")
    shuffled, _ = free_running_l1(best_checkpoint(shuffled_run), demo_dataset, tmp_path / "cache")
    print(
        f"free-running val L1: model {real:.4f}, shuffled-audio model {shuffled:.4f}, mean pose {mean_pose:.4f}"
    )
    assert real < mean_pose
    assert real < shuffled
    assert np.isfinite([real, shuffled, mean_pose]).all()


def test_checkpoint_carries_what_inference_needs(demo_checkpoint):
    content = torch.load(demo_checkpoint, map_location="cpu", weights_only=True)
    extra = content["gesture"]
    assert extra["format_version"] == 2
    assert len(extra["pose_joints"]) == 56 and extra["pose_mean"].shape == (672,)
    assert (
        extra["template_bvh"].startswith("HIERARCHY")
        and extra["config"]["model"]["decoder"]["hidden_size"] == 256
    )


def test_missing_genea_data_fails_at_once_without_traceback(tmp_path):
    done = run([sys.executable, "-m", "gesture.train", "+experiment=genea22", f"data.root={tmp_path / 'missing'}",
                f"paths.log_dir={tmp_path}"])  # fmt: skip
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert "genea-workshop" in done.stderr and "data.root=" in done.stderr


def test_unknown_config_key_is_a_clear_error(tmp_path):
    done = run(
        [
            sys.executable,
            "-m",
            "gesture.train",
            "+experiment=demo",
            "model.no_such_key=1",
            f"paths.log_dir={tmp_path}",
        ]
    )
    assert done.returncode != 0
    assert "no_such_key" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.real
def test_two_value_multirun_gives_two_result_folders(demo_dataset, tmp_path):
    done = run(train_command(tmp_path, demo_dataset, tmp_path / "cache", "trainer.max_epochs=1",
                             "model.decoder.hidden_size=32,48", "logger=csv", multirun=True))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    jobs = sorted(tmp_path.glob("train/demo/multiruns/*/[0-9]*"))
    assert [j.name for j in jobs] == ["0", "1"]
    for job in jobs:
        assert list(job.glob("checkpoints/last.ckpt"))


@pytest.mark.real
def test_ddp_with_two_cpu_processes(demo_dataset, tmp_path):
    """Two gloo processes train, and every epoch-level value is synchronised across them (Lightning
    warns, naming `sync_dist`, about any that is not)."""
    done = run(train_command(tmp_path, demo_dataset, tmp_path / "cache", "trainer=ddp", "trainer.accelerator=cpu",
                             "data.pin_memory=false", "trainer.devices=2", "trainer.max_epochs=1",
                             "logger=csv"))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "world_size: 2" in done.stdout + done.stderr or "MEMBER: 2/2" in done.stdout + done.stderr
    assert list(tmp_path.glob("train/demo/runs/*/checkpoints/last.ckpt"))
    assert "sync_dist" not in done.stdout + done.stderr


@pytest.mark.real
def test_mixed_precision_training_with_the_curriculum(demo_dataset, tmp_path):
    """bf16 autocast over the fused LSTM while the look-ahead and free-running validation step in
    float32; the curriculum's self-fed span is above zero from epoch 1 (demo rate 2 per epoch)."""
    done = run(train_command(tmp_path, demo_dataset, tmp_path / "cache", *TINY_NET, "trainer.precision=bf16-mixed",
                             "trainer.max_epochs=2", "logger=csv"))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (metrics,) = tmp_path.glob("train/demo/runs/*/csv/**/metrics.csv")
    with metrics.open() as file:
        rows = list(csv.DictReader(file))
    logged = {
        key: [float(row[key]) for row in rows if row[key]] for key in (SELF_FED_METRIC, "val/free_run_l1")
    }
    assert max(logged[SELF_FED_METRIC]) > 0
    assert logged["val/free_run_l1"] and np.isfinite(logged["val/free_run_l1"]).all()


@pytest.mark.real
def test_a_learning_rate_schedule_from_the_command_line(demo_dataset, tmp_path):
    """`model.scheduler` takes any partial torch scheduler; the logged learning rate follows it
    (StepLR halving once per epoch) and the run ends normally."""
    schedule = (
        "model.scheduler={_target_:torch.optim.lr_scheduler.StepLR,_partial_:true,step_size:1,gamma:0.5}"
    )
    done = run(train_command(tmp_path, demo_dataset, tmp_path / "cache", *TINY_NET, schedule,
                             "trainer.max_epochs=3", "logger=csv"))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (metrics,) = tmp_path.glob("train/demo/runs/*/csv/**/metrics.csv")
    with metrics.open() as file:
        rows = list(csv.DictReader(file))
    (column,) = [key for key in rows[0] if key.startswith("lr-")]
    rates = [float(row[column]) for row in rows if row[column]]
    assert len(rates) == 3
    assert [rates[1] / rates[0], rates[2] / rates[1]] == pytest.approx([0.5, 0.5])
