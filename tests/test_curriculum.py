"""The Dance Revolution curriculum: schedule, teacher mask, and the callback in a real Trainer.fit."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
from lightning.pytorch import LightningModule, Trainer
from lightning.pytorch.loggers import CSVLogger
from torch.utils.data import DataLoader, TensorDataset

from gesture.training.curriculum import (
    SELF_FED_METRIC,
    CurriculumCallback,
    curriculum_self_fed_frames,
    curriculum_teacher_mask,
)


@pytest.mark.parametrize(
    ("epoch", "lam", "p_max", "expected"),
    [
        (0, 0.01, 10, 0),
        (99, 0.01, 10, 0),
        (100, 0.01, 10, 1),
        (499, 0.01, 10, 4),
        (100, 0.29, 50, 29),
        (7, 0.5, 10, 3),
        (40, 0.5, 10, 10),
        (3, 2.0, 100, 6),
    ],
)
def test_self_fed_frames_follow_floor_epoch_times_rate_capped(
    epoch: int, lam: float, p_max: int, expected: int
) -> None:
    assert curriculum_self_fed_frames(epoch, lam, p_max) == expected


def test_schedule_refuses_negative_settings() -> None:
    with pytest.raises(ValueError, match="callbacks.curriculum.rate"):
        curriculum_self_fed_frames(3, -0.1, 10)


@pytest.mark.parametrize(("length", "p", "q"), [(25, 3, 2), (7, 10, 10), (40, 10, 10), (9, 1, 1), (6, 2, 0)])
def test_teacher_mask_alternates_p_self_fed_then_q_teacher_forced(length: int, p: int, q: int) -> None:
    mask = curriculum_teacher_mask(length, p, q)
    assert mask.shape == (length,) and mask.dtype == torch.bool
    expected: list[bool] = []
    while len(expected) < length:
        expected += [False] * p + [True] * q
    assert mask.tolist() == expected[:length]


def test_p_zero_is_plain_teacher_forcing() -> None:
    assert curriculum_teacher_mask(17, 0, 10).all()
    assert curriculum_teacher_mask(17, 0, 0).all()


class TinyModule(LightningModule):
    """Records the curriculum it sees in every training step."""

    def __init__(self) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(2, 1)
        self.curriculum = (0, 1)
        self.seen: list[tuple[int, tuple[int, int]]] = []

    def training_step(self, batch, batch_idx):
        self.seen.append((self.current_epoch, self.curriculum))
        (x,) = batch
        return self.layer(x).abs().mean()

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.01)

    def train_dataloader(self):
        return DataLoader(TensorDataset(torch.randn(4, 2)), batch_size=2)


def fit(module: TinyModule, root: Path, epochs: int, ckpt_path: str | None = None) -> Trainer:
    trainer = Trainer(
        max_epochs=epochs,
        accelerator="cpu",
        logger=CSVLogger(root, name="run", version=0),
        callbacks=[CurriculumCallback(teacher_frames=10, rate=0.5, max_self_fed=2)],
        default_root_dir=root,
        enable_progress_bar=False,
        enable_model_summary=False,
        enable_checkpointing=False,
        log_every_n_steps=1,
    )
    trainer.fit(module, ckpt_path=ckpt_path)
    return trainer


def logged_self_fed_frames(root: Path) -> dict[int, float]:
    with open(root / "run" / "version_0" / "metrics.csv", newline="") as file:
        return {
            int(row["epoch"]): float(row[SELF_FED_METRIC])
            for row in csv.DictReader(file)
            if row[SELF_FED_METRIC]
        }


def test_callback_sets_and_logs_p_by_epoch_and_a_resumed_run_gets_it_back(tmp_path: Path) -> None:
    schedule = {epoch: min(epoch // 2, 2) for epoch in range(6)}
    module = TinyModule()
    trainer = fit(module, tmp_path / "full", epochs=6)
    assert {epoch: curriculum for epoch, curriculum in module.seen} == {
        e: (p, 10) for e, p in schedule.items()
    }
    assert logged_self_fed_frames(tmp_path / "full") == {e: float(p) for e, p in schedule.items()}
    assert trainer.callback_metrics[SELF_FED_METRIC].item() == schedule[5]

    first = fit(TinyModule(), tmp_path / "first", epochs=3)
    checkpoint = tmp_path / "after_3_epochs.ckpt"
    first.save_checkpoint(checkpoint)
    resumed = TinyModule()
    fit(resumed, tmp_path / "resumed", epochs=6, ckpt_path=str(checkpoint))
    assert {epoch: curriculum for epoch, curriculum in resumed.seen} == {
        e: (schedule[e], 10) for e in (3, 4, 5)
    }
    assert logged_self_fed_frames(tmp_path / "resumed") == {e: float(schedule[e]) for e in (3, 4, 5)}


def test_callback_refuses_no_teacher_frames() -> None:
    with pytest.raises(ValueError, match="teacher_frames"):
        CurriculumCallback(teacher_frames=0, rate=0.01, max_self_fed=10)
