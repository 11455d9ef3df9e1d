"""The frame-weighted epoch losses under DDP are the L1 over all frames of all processes.

Lightning's own `self.log(..., sync_dist=True, batch_size=frames)` syncs an epoch mean with the
"mean" op and floors the integer frame count (`_sync_ddp`: `result / world_size` copied into an
integer tensor), which put val/loss 4e-4 too high on the demo; the module's `MeanMetric`s sum
values and frames over processes as floats.
"""

from __future__ import annotations

import csv

import pytest

from tests.demo_training import TINY_NET, load_module, run, train_command
from tests.test_training_module import compose_and_set_up_data, per_frame_l1


@pytest.mark.slow
@pytest.mark.real
def test_ddp_val_loss_is_the_l1_over_all_frames(demo_dataset, tmp_path) -> None:
    """lr 0, no dropout: the net is its initial one, identical on both ranks, so val/loss under 2
    gloo processes must be the L1 over every val frame, each sentence run alone (as in 1 process)."""
    cache = tmp_path / "cache"
    done = run(train_command(tmp_path, demo_dataset, cache, "trainer=ddp", "trainer.accelerator=cpu",
                             "trainer.devices=2", "data.pin_memory=false", "trainer.max_epochs=1",
                             "logger=csv", "model.optimizer.lr=0.0", "model.encoder.dropout=0.0",
                             "data.batch_size=3", *TINY_NET))  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    (metrics,) = tmp_path.glob("train/demo/runs/*/csv/version_0/metrics.csv")
    with open(metrics, newline="") as file:
        (logged,) = [float(row["val/loss"]) for row in csv.DictReader(file) if row.get("val/loss")]
    (checkpoint,) = tmp_path.glob("train/demo/runs/*/checkpoints/last.ckpt")
    module = load_module(checkpoint).eval()
    expected = per_frame_l1(module, compose_and_set_up_data(demo_dataset, cache).datasets["val"])
    assert logged == pytest.approx(expected, rel=1e-6)
