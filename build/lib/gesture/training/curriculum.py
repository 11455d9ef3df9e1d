"""The Dance Revolution curriculum (Huang et al., ICLR 2021): a schedule of self-fed frames.

Within each training sequence the decoder alternates p self-fed frames (its own previous output,
detached) with q teacher-forced frames (the ground-truth previous pose); p grows with the epoch,
p = min(floor(epoch * rate), max_self_fed), and p = 0 is plain teacher forcing. Or, stated against
the run's length (`reach_cap_at`), p grows linearly to max_self_fed at that fraction of
`trainer.max_epochs` (`relative_self_fed_frames`). Because p is a function of the epoch (and the
run's settings) alone, a resumed run picks up the same p.
"""

from __future__ import annotations

import math
from fractions import Fraction

import torch
from lightning.pytorch import Callback, LightningModule, Trainer

from gesture.errors import InputError

SELF_FED_METRIC = "curriculum/self_fed_frames"


def curriculum_self_fed_frames(epoch: int, lam: float, p_max: int) -> int:
    """p = min(floor(epoch * lam), p_max) self-fed frames per span at `epoch` (0-based).

    `lam` is read as the decimal it was written as (0.29 is 29/100, not the float just below), so
    that epoch 100 at rate 0.29 gives 29 rather than 28.
    """
    if epoch < 0 or lam < 0 or p_max < 0:
        raise ValueError(
            f"curriculum epoch, callbacks.curriculum.rate and max_self_fed must be >= 0, "
            f"got {epoch}, {lam}, {p_max}"
        )
    return min(math.floor(epoch * Fraction(repr(float(lam)))), p_max)


def relative_self_fed_frames(epoch: int, max_epochs: int, reach_cap_at: float, p_max: int) -> int:
    """p = min(floor(p_max * epoch / (reach_cap_at * (max_epochs - 1))), p_max): p_max is reached at
    epoch `reach_cap_at * (max_epochs - 1)` (0-based, so 1.0 is the last epoch; `reach_cap_at` in
    (0, 1], read as the decimal it was written as; a 1-epoch run is at p_max). ValueError for a
    negative epoch or p_max, max_epochs < 1 or `reach_cap_at` outside (0, 1]."""
    if epoch < 0 or p_max < 0 or max_epochs < 1 or not 0 < reach_cap_at <= 1:
        raise ValueError(
            "a relative curriculum needs epoch >= 0, max_self_fed >= 0, trainer.max_epochs >= 1 and "
            f"0 < callbacks.curriculum.reach_cap_at <= 1, got {epoch}, {p_max}, {max_epochs}, {reach_cap_at}"
        )
    end = Fraction(repr(float(reach_cap_at))) * (max_epochs - 1)
    return p_max if end == 0 else min(math.floor(p_max * epoch / end), p_max)


def curriculum_teacher_mask(
    length: int, p: int, q: int, device: torch.device | str | None = None
) -> torch.Tensor:
    """`(length,)` bool, True = teacher-forced: p self-fed frames, then q teacher-forced, repeated.

    p = 0 gives all True; q = 0 (with p > 0) all False. The mask is the same for every sequence
    of a batch (expand it to `(B, length)`).
    """
    if length < 0 or p < 0 or q < 0:
        raise ValueError(f"curriculum teacher mask: length, p and q must be >= 0, got {length}, {p}, {q}")
    if p == 0:
        return torch.ones(length, dtype=torch.bool, device=device)
    return torch.arange(length, device=device) % (p + q) >= p


class CurriculumCallback(Callback):
    """Sets `pl_module.curriculum = (p, teacher_frames)` at the start of every training epoch.

    p = `curriculum_self_fed_frames(trainer.current_epoch, rate, max_self_fed)`, or with
    `reach_cap_at` (a fraction of `trainer.max_epochs`) `relative_self_fed_frames`, which ignores
    `rate`; it is logged as `curriculum/self_fed_frames`. The LightningModule builds each batch's
    teacher mask from `curriculum` with `curriculum_teacher_mask`.
    """

    def __init__(
        self, teacher_frames: int, rate: float, max_self_fed: int, reach_cap_at: float | None = None
    ) -> None:
        super().__init__()
        if teacher_frames < 1:
            raise InputError(f"callbacks.curriculum.teacher_frames must be >= 1, got {teacher_frames}")
        if rate < 0 or max_self_fed < 0:
            raise InputError(
                f"callbacks.curriculum.rate and max_self_fed must be >= 0, got {rate}, {max_self_fed}"
            )
        if reach_cap_at is not None and not 0 < reach_cap_at <= 1:
            raise InputError(
                f"callbacks.curriculum.reach_cap_at must be null or in (0, 1] (a fraction of "
                f"trainer.max_epochs), got {reach_cap_at}"
            )
        self.teacher_frames = teacher_frames
        self.rate = rate
        self.max_self_fed = max_self_fed
        self.reach_cap_at = reach_cap_at

    def self_fed_frames(self, epoch: int, max_epochs: int | None) -> int:
        """p at `epoch` of a run of `max_epochs` epochs (None or -1: unbounded, for `rate` only);
        InputError for a relative schedule without a bounded `max_epochs`."""
        if self.reach_cap_at is None:
            return curriculum_self_fed_frames(epoch, self.rate, self.max_self_fed)
        if max_epochs is None or max_epochs < 1:
            raise InputError(
                "callbacks.curriculum.reach_cap_at is a fraction of trainer.max_epochs, which is not set: "
                "set trainer.max_epochs, or reach_cap_at=null (p = epoch x rate)"
            )
        return relative_self_fed_frames(epoch, max_epochs, self.reach_cap_at, self.max_self_fed)

    def on_train_epoch_start(self, trainer: Trainer, pl_module: LightningModule) -> None:
        p = self.self_fed_frames(trainer.current_epoch, trainer.max_epochs)
        pl_module.curriculum = (p, self.teacher_frames)
        pl_module.log(SELF_FED_METRIC, float(p), on_step=False, on_epoch=True, sync_dist=True)
