"""A sweep through the submitit launcher, run locally (`hydra/launcher=local`, the engine of
`hydra/launcher=slurm`): its config, each job's own run folder and checkpoints, and a resume of
the sweep from each job's own last checkpoint."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest
import torch

from tests.demo_training import TINY_NET, run, train_command

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
        reason="hydra-submitit-launcher is not installed (pip install -e '.[slurm]')",
    ),
]

SWEEP = ["model.optimizer.lr=1e-3,2e-3", "+trainer.limit_train_batches=2", "+trainer.limit_val_batches=1",
         "+trainer.num_sanity_val_steps=0", "data.val_free_run_sentences=1", "logger=csv", *TINY_NET]  # fmt: skip


def test_a_two_job_sweep_runs_and_resumes_through_the_submitit_launcher(demo_dataset, tmp_path):
    cache = tmp_path / "cache"
    first = run(train_command(tmp_path, demo_dataset, cache, "hydra/launcher=local", *SWEEP,
                              "trainer.max_epochs=1", multirun=True))  # fmt: skip
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-3000:]
    (sweep,) = tmp_path.glob("train/demo/multiruns/*")
    assert sorted(p.name for p in sweep.iterdir() if p.name.isdigit()) == ["0", "1"]
    assert list(sweep.glob(".submitit/*")), "the jobs ran through submitit"
    for job, lr in (("0", 1e-3), ("1", 2e-3)):
        saved = torch.load(sweep / job / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
        assert saved["epoch"] == 0
        config = saved["gesture"]["config"]
        assert config["model"]["optimizer"]["lr"] == pytest.approx(lr)
        assert Path(config["paths"]["output_dir"]) == sweep / job, "each job writes into its own folder"
    again = run(train_command(tmp_path, demo_dataset, cache, "hydra/launcher=local", *SWEEP,
                              "trainer.max_epochs=2", "ckpt_path=last", f"hydra.sweep.dir={sweep}",
                              multirun=True))  # fmt: skip
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-3000:]
    for job in ("0", "1"):
        saved = torch.load(sweep / job / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
        assert saved["epoch"] == 1
        with open(sweep / job / "csv" / "version_1" / "metrics.csv", newline="") as file:
            epochs = {row["epoch"] for row in csv.DictReader(file) if row["epoch"]}
        assert epochs == {"1"}, (
            f"job {job} resumed from its own checkpoint: the second run trained epoch 1 only"
        )
