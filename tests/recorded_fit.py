"""Real training runs for tests, recorded: which sentences each process sees in each batch, and
whether a resumed run's data is standardised with the statistics of the checkpoint it resumes."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import numpy as np
import torch

from gesture.checkpoint import STATISTICS
from gesture.config import compose_config
from gesture.train import train
from tests.demo_training import TINY_NET


class BatchRecorder(L.Callback):
    """Appends one JSON line per batch to `folder/rank<global rank>.jsonl`:
    `{"stage": "train" | "sanity" | "val" | "test", "epoch": int, "names": [...]}`, and one per
    training epoch of a resumed fit: `{"stage": "statistics", "epoch": int, "mismatch": float}`, the
    largest difference between the statistics the training data is standardised with and those of
    the checkpoint the fit resumed.

    Added to a run from the command line: `recorder_overrides(folder)`.
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def _write(self, trainer: L.Trainer, line: dict) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        with (self.folder / f"rank{trainer.global_rank}.jsonl").open("a") as file:
            file.write(json.dumps({**line, "epoch": trainer.current_epoch}) + "\n")

    def _record(self, trainer: L.Trainer, stage: str, batch: dict) -> None:
        self._write(trainer, {"stage": stage, "names": list(batch["names"])})

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        if trainer.ckpt_path is None:
            return
        saved = torch.load(trainer.ckpt_path, map_location="cpu", weights_only=True)["gesture"]
        data = trainer.datamodule.datasets["train"].norm
        mismatch = max(float(np.abs(getattr(data, name) - saved[name].numpy()).max()) for name in STATISTICS)
        self._write(trainer, {"stage": "statistics", "mismatch": mismatch})

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self._record(trainer, "train", batch)

    def on_validation_batch_start(self, trainer, pl_module, batch, batch_idx, dataloader_idx=0) -> None:
        self._record(trainer, "sanity" if trainer.sanity_checking else "val", batch)

    def on_test_batch_start(self, trainer, pl_module, batch, batch_idx, dataloader_idx=0) -> None:
        self._record(trainer, "test", batch)


def recorder_overrides(folder: Path) -> list[str]:
    """Hydra overrides that add a `BatchRecorder` writing into `folder`."""
    return [
        "+callbacks.record._target_=tests.recorded_fit.BatchRecorder",
        f"+callbacks.record.folder={folder}",
    ]


def read_records(folder: Path, stage: str, field: str = "names") -> dict[int, dict[int, list]]:
    """rank -> epoch -> the `field` of every record of `stage` (for batches: the lists of sentence
    names), in the order they ran."""
    records: dict[int, dict[int, list]] = {}
    for path in sorted(folder.glob("rank*.jsonl")):
        rank = int(path.stem.removeprefix("rank"))
        for line in path.read_text().splitlines():
            record = json.loads(line)
            if record["stage"] == stage:
                records.setdefault(rank, {}).setdefault(record["epoch"], []).append(record[field])
    return records


EPOCHS = 3
# Small batches from small buckets, so that the demo's few sentences make many different batches.
SMALL_BATCHES = [
    "data.batch_size=2",
    "data.bucket_factor=2",
    "data.val_free_run_sentences=2",
    "data.val_recordings=1",
]


def fit(root: Path, run_dir: Path, cache: Path, *overrides: str) -> dict[int, list[list[str]]]:
    """An in-process `gesture.train.train` of the tiny net on the demo dataset at `root`, EPOCHS epochs,
    recorded into `run_dir / "batches"`; returns epoch -> its training batches."""
    cfg = compose_config(
        "train",
        ["+experiment=demo", f"data.root={root}", "data.builder=null", f"data.cache_dir={cache}",
         f"paths.log_dir={run_dir}", f"paths.output_dir={run_dir}", "logger=csv", f"trainer.max_epochs={EPOCHS}",
         *TINY_NET, *SMALL_BATCHES, *recorder_overrides(run_dir / "batches"), *overrides],
    )  # fmt: skip
    train(cfg)
    (batches,) = read_records(run_dir / "batches", "train").values()
    return batches
