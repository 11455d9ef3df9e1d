"""Two demo trainings with the same seed on the CPU give the same losses; another seed does not
(docs/bad_input.md, "Determinism", says which settings make it so)."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.demo_training import TINY_NET, environment

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
EPOCHS = 2


def train(demo_dataset: Path, log_dir: Path, cache: Path, seed: int) -> Path:
    """Two epochs of the tiny net on the CPU with `seed`; returns the run folder."""
    command = [
        sys.executable, "-m", "gesture.train", "+experiment=demo", f"seed={seed}", f"data.root={demo_dataset}",
        "data.builder=null", f"data.cache_dir={cache}", f"paths.log_dir={log_dir}", "logger=csv",
        "trainer=cpu", "trainer.deterministic=true", "data.num_workers=0", f"trainer.max_epochs={EPOCHS}",
        "data.val_free_run_sentences=2", "data.val_recordings=1", *TINY_NET,
    ]  # fmt: skip
    done = subprocess.run(command, cwd=REPO, env=environment(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (run,) = log_dir.glob("train/demo/runs/*")
    return run


def losses(run: Path) -> dict[tuple[int, str], float]:
    """(epoch, metric) -> value for the epoch-level losses of a run's CSV log."""
    names = ("val/loss", "val/free_run_l1", "train/loss_epoch")
    with (run / "csv" / "version_0" / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    return {(int(row["epoch"]), name): float(row[name]) for row in rows for name in names if row.get(name)}


@pytest.mark.real
def test_same_seed_same_losses_other_seed_other_losses(demo_dataset, tmp_path):
    cache = tmp_path / "cache"
    first, second, other = (
        train(demo_dataset, tmp_path / name, cache, seed)
        for name, seed in (("first", 1234), ("second", 1234), ("other", 99))
    )
    a, b, c = losses(first), losses(second), losses(other)
    assert {epoch for epoch, _ in a} == set(range(EPOCHS)) and a.keys() == b.keys() == c.keys()
    for key, value in a.items():
        assert abs(value - b[key]) <= 1e-6, key
    assert max(abs(a[key] - c[key]) for key in a) > 1e-4, "the seed changes the run"
    weights = [
        torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)["state_dict"]
        for run in (first, second)
    ]
    assert all(torch.equal(weights[0][key], weights[1][key]) for key in weights[0])
