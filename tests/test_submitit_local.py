"""A sweep through the submitit launcher, run locally (`hydra/launcher=local`, the engine of
`hydra/launcher=slurm`): its config, each job's own run folder and checkpoints, and a resume of
the sweep from each job's own last checkpoint.

The sweep's own process is this one (`gesture.train.main` on a patched command line); submitit
starts each job as a process of its own, as on SLURM. The jobs do the least that shows it: the
tiny net, one training batch an epoch, no validation, the features already cached."""

from __future__ import annotations

import csv
import logging
import sys
from pathlib import Path

import hydra
import pytest
import torch
from hydra.core.hydra_config import HydraConfig

from gesture.config import compose_config
from gesture.hydra_extras import plugin_installed
from tests.demo_training import REPO, TINY_NET, environment
from tests.real_programs import require_program

pytestmark = [
    pytest.mark.slow,
    require_program(
        "the Hydra submitit launcher",
        "pip install -e '.[slurm]'",
        found=plugin_installed("hydra_plugins.hydra_submitit_launcher"),
    ),
]

SWEEP = ["hydra/launcher=local", "model.optimizer.lr=1e-3,2e-3", "+trainer.limit_train_batches=1",
         "+trainer.limit_val_batches=0", "logger=csv", "data.builder=null", "data.num_workers=0", *TINY_NET]  # fmt: skip


@pytest.fixture
def filled_cache(demo_dataset, demo_cache) -> Path:
    """The session's feature cache, holding every demo recording and the statistics (so that the
    jobs compute no features)."""
    cfg = compose_config(
        "train", ["+experiment=demo", f"data.root={demo_dataset}", "data.builder=null",
                  f"data.cache_dir={demo_cache}", "paths.output_dir=unused"],
    )  # fmt: skip
    hydra.utils.instantiate(cfg.data).prepare_data()
    return demo_cache


@pytest.fixture
def sweep_here(monkeypatch):
    """`sweep_here(*overrides)` runs `python -m gesture.train -m ...` in this process, with the job
    processes' environment and working folder of a user's run; Hydra's logging and run state are
    put back afterwards."""
    for name, value in environment().items():
        monkeypatch.setenv(name, value)
    monkeypatch.chdir(REPO)
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    from gesture.train import main

    def sweep(*overrides: str) -> None:
        monkeypatch.setattr(sys, "argv", ["gesture.train", "-m", *overrides])
        main()

    yield sweep
    root.handlers[:], root.level = handlers, level
    HydraConfig.instance().cfg = None


def job_logs(sweep: Path) -> str:
    """The end of every job's stderr, for a failure message."""
    return "\n".join(log.read_text()[-2000:] for log in sweep.glob(".submitit/*/*_log.err"))


def test_a_two_job_sweep_runs_and_resumes_through_the_submitit_launcher(
    demo_dataset, filled_cache, sweep_here, tmp_path
):
    common = ["+experiment=demo", f"paths.log_dir={tmp_path}", f"data.root={demo_dataset}",
              f"data.cache_dir={filled_cache}", *SWEEP]  # fmt: skip
    sweep_here(*common, "trainer.max_epochs=1")
    (sweep,) = tmp_path.glob("train/demo/multiruns/*")
    assert sorted(p.name for p in sweep.iterdir() if p.name.isdigit()) == ["0", "1"], job_logs(sweep)
    assert list(sweep.glob(".submitit/*/*_log.out")), "the jobs ran through submitit"
    for job, lr in (("0", 1e-3), ("1", 2e-3)):
        saved = torch.load(sweep / job / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
        assert saved["epoch"] == 0
        config = saved["gesture"]["config"]
        assert config["model"]["optimizer"]["lr"] == pytest.approx(lr)
        assert Path(config["paths"]["output_dir"]) == sweep / job, "each job writes into its own folder"
    sweep_here(*common, "trainer.max_epochs=2", "ckpt_path=last", f"hydra.sweep.dir={sweep}")
    for job in ("0", "1"):
        saved = torch.load(sweep / job / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
        assert saved["epoch"] == 1, job_logs(sweep)
        with open(sweep / job / "csv" / "version_1" / "metrics.csv", newline="") as file:
            epochs = {row["epoch"] for row in csv.DictReader(file) if row["epoch"]}
        assert epochs == {"1"}, (
            f"job {job} resumed from its own checkpoint: the second run trained epoch 1 only"
        )
