"""`GestureModule`: L1 training of the seq2seq net on standardised poses, with a curriculum.

Every checkpoint it writes carries, besides the weights, what generation needs (`gesture.checkpoint`):
the DataModule's statistics, pose joints and skeleton template, and the resolved run config.
"""

from __future__ import annotations

from collections.abc import Callable

import lightning as L
import numpy as np
import torch
from torchmetrics import MeanMetric

from gesture.checkpoint import ENTRY, saved_data, upgrade_state_dict, write_payload
from gesture.decoding import build_decoding
from gesture.decoding.look_ahead import LookAheadSteps
from gesture.errors import InputError
from gesture.model.decoder import LSTMDecoder
from gesture.model.encoder import TransformerEncoder
from gesture.model.precision import check_eps_representable, check_float32_precision, set_float32_precision
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.training.curriculum import curriculum_teacher_mask
from gesture.training.whole_recordings import live_generator, recording_pose_std, score_recordings

LOGGED_LOSSES = (
    "train/loss",
    "val/loss",
    "val/free_run_l1",
    "test/free_run_l1",
    "val/recording_l1",
    "val/recording_joint_cm",
    "test/recording_l1",
    "test/recording_joint_cm",
)
"""The losses and scores logged as frame-weighted epoch means (`GestureModule._log_loss`)."""
ON_PROGRESS_BAR = ("train/loss", "val/loss")
STEP_LOGGED = ("train/loss",)
"""Losses also logged per step, as `NAME_step` (the epoch's mean is then `NAME_epoch`)."""


def masked_l1(prediction: torch.Tensor, target: torch.Tensor, padding_mask: torch.Tensor) -> torch.Tensor:
    """Mean absolute error over the frames that are not padding, a float32 scalar (float64 for a
    float64 `prediction`, as in a `64-true` run).

    prediction, target: (B, T, D) of any float dtype; padding_mask: (B, T) bool, True on padded
    frames. The sum and the element count are at least float32 (in float16 either could pass 65504).
    """
    dtype = torch.promote_types(prediction.dtype, torch.float32)
    error = (prediction.to(dtype) - target.to(dtype)).abs().masked_fill(padding_mask.unsqueeze(-1), 0.0)
    elements = (~padding_mask).sum() * prediction.shape[-1]
    return error.sum() / elements.clamp_min(1).to(dtype)


class GestureModule(L.LightningModule):
    """Trains the net `net(encoder, decoder, encoder_window, encoder_overlap, preroll_frames)` with L1
    on standardised poses.

    Args:
        net: builds the net from its parts (Hydra `_partial_: true` of `HybridSeq2Seq`).
        encoder, decoder, encoder_window, encoder_overlap, preroll_frames: the net's parts and
            settings, at the top of `model` in the config (sweeps set `model.decoder.hidden_size=...`).
        optimizer: a partial optimizer (Hydra `_partial_: true`), called with the parameters.
        scheduler: optional partial LR scheduler, called with the optimizer; it steps on `val/loss`.
        cuda_graph_look_ahead, cuda_graph_cache: on CUDA, the curriculum's self-fed steps replay
            CUDA graphs, at most `cuda_graph_cache` of them (`LookAheadSteps`; same results).
        float32_precision: "ieee" or "tf32" (`gesture.model.precision`), set for the process when
            the module is set up.
    """

    def __init__(
        self,
        net: Callable[..., HybridSeq2Seq],
        encoder: TransformerEncoder,
        decoder: LSTMDecoder,
        encoder_window: int,
        encoder_overlap: int,
        optimizer: Callable,
        scheduler: Callable | None = None,
        cuda_graph_look_ahead: bool = True,
        cuda_graph_cache: int | None = None,
        float32_precision: str = "ieee",
        preroll_frames: int = 0,
    ):
        super().__init__()
        self.net = net(
            encoder=encoder,
            decoder=decoder,
            encoder_window=encoder_window,
            encoder_overlap=encoder_overlap,
            preroll_frames=preroll_frames,
        )
        self.look_ahead = LookAheadSteps(cuda_graph_look_ahead, cuda_graph_cache, "model.cuda_graph_cache")
        self.float32_precision = check_float32_precision(float32_precision)
        self.optimizer_factory = optimizer
        self.scheduler_factory = scheduler
        # (self-fed frames p, teacher-forced frames q); CurriculumCallback sets it every epoch.
        self.curriculum: tuple[int, int] = (0, 1)
        self.run_config: dict = {}
        # The whole-recording L1's per-column divisor (`recording_pose_std` of the training
        # recordings), computed at the first whole-recording validation or test.
        self._score_std: np.ndarray | None = None
        # Frame-weighted epoch means, summed over processes as floats: Lightning's own `sync_dist`
        # mean averages each process's frame count as an integer, truncating it when they differ.
        self.epoch_losses = torch.nn.ModuleDict({_metric_key(n): MeanMetric() for n in LOGGED_LOSSES})

    # ----- set-up and checkpoint contents ------------------------------------------------------------

    def setup(self, stage: str) -> None:
        """Set the float32 precision policy; InputError when the data's widths do not fit the net."""
        set_float32_precision(self.float32_precision)
        datamodule = self._datamodule()
        if datamodule is None:
            return
        widths = (self.net.encoder.audio_dim, self.net.decoder.pose_dim)
        if (datamodule.audio_dim, datamodule.pose_dim) != widths:
            raise InputError(
                f"the data gives {datamodule.audio_dim}-d audio features and {datamodule.pose_dim}-d poses, "
                f"but the net expects {widths[0]} and {widths[1]} (model.encoder.audio_dim and "
                "model.decoder.pose_dim follow data.audio.n_mfcc and data.pose_joints unless set)"
            )

    def on_fit_start(self) -> None:
        self._keep_epoch_losses_float32()

    def on_validation_start(self) -> None:
        self._keep_epoch_losses_float32()

    def on_test_start(self) -> None:
        self._keep_epoch_losses_float32()

    def _keep_epoch_losses_float32(self) -> None:
        """The epoch-loss sums in float32, also where a true-precision run (`bf16-true`, `64-true`)
        converted the module (a later move to a device makes `metric.dtype` say float32 while its
        sums stay converted, so every metric is cast)."""
        for metric in self.epoch_losses.values():
            metric.set_dtype(torch.float32)

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        data = self.trainer.datamodule
        write_payload(checkpoint, data.normalisation, data.pose_joints, data.template_bvh, self.run_config)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        """A resumed or tested run standardises its data with the checkpoint's statistics (and its
        template) and keeps its own `run_config`; a module rebuilt for inference takes the saved one."""
        upgrade_state_dict(checkpoint["state_dict"])
        self.run_config = self.run_config or checkpoint.get(ENTRY, {}).get("config") or {}
        datamodule = self._datamodule()
        if datamodule is not None:
            datamodule.restore(*saved_data(checkpoint))

    def _datamodule(self):
        """The trainer's DataModule (a `GestureDataModule`), None without one."""
        return None if self._trainer is None else getattr(self._trainer, "datamodule", None)

    # ----- steps -------------------------------------------------------------------------------------

    def teacher_mask(self, batch: dict) -> torch.Tensor | None:
        """(B, T) bool teacher-forcing mask of the current curriculum, on the CPU wherever the module
        runs (the net reads it on the host only); None for plain teacher forcing."""
        self_fed, teacher = self.curriculum
        if self_fed == 0:
            return None
        batch_size, length = batch["padding_mask"].shape
        mask = curriculum_teacher_mask(length, self_fed, teacher)
        return mask.unsqueeze(0).expand(batch_size, length)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self.model_step(batch, "train/loss", teacher_mask=self.teacher_mask(batch))

    def validation_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self.model_step(batch, "val/loss")

    def test_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self.model_step(batch, "test/free_run_l1", free_run=True)

    def model_step(
        self, batch: dict, name: str, teacher_mask: torch.Tensor | None = None, free_run: bool = False
    ) -> torch.Tensor:
        """The `masked_l1` of `batch`'s poses predicted teacher-forced (where `teacher_mask`, None:
        everywhere) or, with `free_run`, generated from the mean pose; logged as `name`."""
        audio, poses, padding = batch["audio"], batch["poses"], batch["padding_mask"]
        if free_run:
            prediction = self.generate(audio, padding)
        else:
            prediction = self.net(audio, poses, padding, teacher_mask, batch["start_pose"], self.look_ahead)
        loss = masked_l1(prediction, poses, padding)
        self._log_loss(name, loss, padding)
        return loss

    def _log_loss(self, name: str, loss: torch.Tensor, padding_mask: torch.Tensor) -> None:
        """Log a batch's `masked_l1` weighted by its real frames (`padding_mask (B, T)`), so that an
        epoch's value is the L1 over all its frames, whatever the batches and however many
        processes share them (`STEP_LOGGED` names are logged per step too)."""
        metric = self.epoch_losses[_metric_key(name)]
        metric.update(loss.detach(), weight=(~padding_mask).sum().float())
        prog_bar = name in ON_PROGRESS_BAR
        if name in STEP_LOGGED:
            self.log(f"{name}_step", loss.detach(), on_step=True, on_epoch=False, prog_bar=prog_bar)
            self.log(f"{name}_epoch", metric, on_step=False, on_epoch=True)
        else:
            self.log(name, metric, on_step=False, on_epoch=True, prog_bar=prog_bar)

    def generate(self, audio: torch.Tensor, padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        """Free-running standardised poses (B, T, pose_dim) from standardised audio (B, T, audio_dim),
        starting from the training mean pose (zero in standardised units), float32 decoder steps."""
        start = audio.new_zeros((audio.shape[0], self.net.decoder.pose_dim))
        return self.net.generate(audio, start, build_decoding(self.net), padding_mask)

    def loop_batch(self, batch: dict) -> dict:
        """`batch` as Lightning's loops hand one to a step: floats in a true-precision run's dtype
        (`64-true`, `bf16-true`; unchanged otherwise), tensors on the module's device."""
        batch = self.trainer.precision_plugin.convert_input(batch)
        return {k: v.to(self.device) if torch.is_tensor(v) else v for k, v in batch.items()}

    def on_validation_epoch_end(self) -> None:
        """The whole-recording scores (`val/recording_l1`, `val/recording_joint_cm`) of the
        datamodule's evaluation recordings, and the free-running L1 of its `val_free_run_sentences`
        fixed val sentences, decoded as one batch (`val/free_run_l1`)."""
        if self.trainer.sanity_checking:
            return
        self._log_recording_scores("val")
        datamodule = self._datamodule()
        if datamodule is None or datamodule.hparams.val_free_run_sentences <= 0:
            return
        with torch.no_grad():
            self.model_step(self.loop_batch(datamodule.free_run_batch()), "val/free_run_l1", free_run=True)

    def on_test_epoch_end(self) -> None:
        """The whole-recording scores of every test recording with motion (`test/recording_l1`,
        `test/recording_joint_cm`)."""
        self._log_recording_scores("test")

    def _log_recording_scores(self, split: str) -> None:
        """`{split}/recording_l1` and `{split}/recording_joint_cm`: the datamodule's evaluation
        recordings of `split` generated as `gesture.generate` generates them, by the module as it
        is now (`gesture.training.whole_recordings`), weighted by their frames. Every process
        scores the same recordings."""
        datamodule = self._datamodule()
        recordings = [] if datamodule is None else datamodule.evaluation_recordings(split)
        if not recordings:
            return
        generator = live_generator(self.net, datamodule)
        if self._score_std is None:
            self._score_std = recording_pose_std(datamodule.recordings["train"], datamodule.hparams.std_floor)
        l1, joints = (
            self.epoch_losses[_metric_key(f"{split}/{n}")] for n in ("recording_l1", "recording_joint_cm")
        )
        for score in score_recordings(generator, recordings, datamodule.hparams.batch_size, self._score_std):
            weight = torch.tensor(float(score.frames), device=l1.device)
            l1.update(torch.tensor(score.l1, device=l1.device), weight=weight)
            joints.update(torch.tensor(score.joint_cm, device=joints.device), weight=weight)
        self.log(f"{split}/recording_l1", l1, on_step=False, on_epoch=True)
        self.log(f"{split}/recording_joint_cm", joints, on_step=False, on_epoch=True)

    def configure_optimizers(self):
        """The optimizer (and scheduler) of the module's parameters; InputError where the weights'
        dtype cannot hold its `eps` (`check_eps_representable`). Works without a Trainer too."""
        optimizer = self.optimizer_factory(params=self.parameters())
        check_eps_representable(optimizer, None if self._trainer is None else self._trainer.precision)
        if self.scheduler_factory is None:
            return optimizer
        scheduler = self.scheduler_factory(optimizer=optimizer)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "monitor": "val/loss"}}


def _metric_key(name: str) -> str:
    """A logged name as a module key (`train/loss` -> `train_loss`)."""
    return name.replace("/", "_")
