"""In-process smoke runs of `gesture.train.train(cfg)` on the real experiment configs: one training
and one validation batch (`fast_dev_run`) of a tiny net on the session's demo dataset."""

from __future__ import annotations

import math

import pytest

from gesture.config import compose_config
from gesture.train import train
from tests.demo_training import TINY_NET


@pytest.mark.parametrize("experiment", ["demo", "genea22"])
def test_one_batch_of_each_experiment_trains_and_validates(
    experiment, demo_dataset, demo_cache, tmp_path, one_thread
):
    cfg = compose_config(
        "train",
        [f"+experiment={experiment}", f"data.root={demo_dataset}", "data.builder=null",
         f"data.cache_dir={demo_cache}", f"paths.output_dir={tmp_path}", f"paths.log_dir={tmp_path}",
         "data.num_workers=0", "data.batch_size=2", "data.val_free_run_sentences=2", "data.val_recordings=1", "logger=none",
         "+trainer.fast_dev_run=true", "trainer.accelerator=cpu", *TINY_NET],
    )  # fmt: skip
    metrics = train(cfg)
    for name in ("train/loss_epoch", "val/loss", "val/free_run_l1"):
        assert math.isfinite(metrics[name]) and metrics[name] > 0, (name, metrics)
