"""`GestureModule`: L1 training of the seq2seq net on standardised poses, with a curriculum.

The module holds the training split's normalisation statistics as buffers and writes, into every
checkpoint, everything generation needs besides the weights: the pose-joint list, a one-frame
template BVH of the skeleton, and the resolved run config (the format: `gesture.checkpoint`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import lightning as L
import numpy as np
import torch
from torchmetrics import MeanMetric

from gesture.checkpoint import ENTRY, STATISTICS, write_payload
from gesture.decoding import build_decoding
from gesture.decoding.look_ahead import LookAheadSteps
from gesture.errors import InputError
from gesture.model.decoder import LSTMDecoder
from gesture.model.encoder import TransformerEncoder
from gesture.model.precision import check_float32_precision, set_float32_precision
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.training.curriculum import curriculum_teacher_mask
from gesture.training.whole_recordings import live_generator, score_recordings

log = logging.getLogger(__name__)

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


def masked_l1(prediction: torch.Tensor, target: torch.Tensor, padding_mask: torch.Tensor) -> torch.Tensor:
    """Mean absolute error over the frames that are not padding, a float32 scalar (float64 for a
    float64 `prediction`, as in a `64-true` run).

    prediction, target: (B, T, D) of any float dtype; padding_mask: (B, T) bool, True on padded
    frames. The sum and the element count are at least float32 whatever the inputs' dtype (under
    float16 autocast either would pass float16's largest value, 65504, in a batch of a few hundred
    frames).
    """
    dtype = torch.promote_types(prediction.dtype, torch.float32)
    error = (prediction.to(dtype) - target.to(dtype)).abs().masked_fill(padding_mask.unsqueeze(-1), 0.0)
    elements = (~padding_mask).sum() * prediction.shape[-1]
    return error.sum() / elements.clamp_min(1).to(dtype)


class GestureModule(L.LightningModule):
    """Trains a `HybridSeq2Seq` net with L1 on standardised poses.

    Args:
        encoder, decoder, encoder_window, encoder_overlap: the parts of the net (`HybridSeq2Seq`);
            the config keeps them at the top of `model` so sweeps read `model.decoder.hidden_size=...`.
        optimizer: a partial optimizer (Hydra `_partial_: true`), called with the parameters.
        scheduler: optional partial LR scheduler, called with the optimizer; it steps on `val/loss`.
        figure_joint: the joint whose height the validation figure plots.
        cuda_graph_look_ahead: on CUDA, run the curriculum's self-fed steps as CUDA graph replays
            (`HybridSeq2Seq`); the results are the same either way.
        cuda_graph_cache: at most this many such graphs (one per batch size and run length).
        float32_precision: "ieee" or "tf32" (`gesture.model.precision`), set for the process when
            the module is set up (training) or loaded for inference, for the fused LSTM and the
            stepper alike.
        preroll_frames: decoder steps on the first frame's encoding before free-running decoding
            starts (`HybridSeq2Seq.with_preroll`); 0 in checkpoints written before it existed.
    """

    def __init__(
        self,
        encoder: TransformerEncoder,
        decoder: LSTMDecoder,
        encoder_window: int,
        encoder_overlap: int,
        optimizer: Callable,
        scheduler: Callable | None = None,
        figure_joint: str = "b_r_wrist",
        cuda_graph_look_ahead: bool = True,
        cuda_graph_cache: int | None = None,
        float32_precision: str = "ieee",
        preroll_frames: int = 0,
    ):
        super().__init__()
        self.net = HybridSeq2Seq(encoder, decoder, encoder_window, encoder_overlap, preroll_frames)
        self.look_ahead = LookAheadSteps(cuda_graph_look_ahead, cuda_graph_cache, "model.cuda_graph_cache")
        self.float32_precision = check_float32_precision(float32_precision)
        self.optimizer_factory = optimizer
        self.scheduler_factory = scheduler
        self.figure_joint = figure_joint
        # (self-fed frames p, teacher-forced frames q); CurriculumCallback sets it every epoch.
        self.curriculum: tuple[int, int] = (0, 1)
        self.audio_dim = encoder.audio_dim
        self.pose_dim = decoder.pose_dim
        self.register_buffer("audio_mean", torch.zeros(self.audio_dim))
        self.register_buffer("audio_std", torch.ones(self.audio_dim))
        self.register_buffer("pose_mean", torch.zeros(self.pose_dim))
        self.register_buffer("pose_std", torch.ones(self.pose_dim))
        self.pose_joints: list[str] | None = None
        self.template_bvh: str | None = None
        self.run_config: dict = {}
        # Frame-weighted epoch means, summed over processes as floats: Lightning's own `sync_dist`
        # mean averages each process's frame count as an integer, truncating it when they differ.
        self.epoch_losses = torch.nn.ModuleDict({_metric_key(n): MeanMetric() for n in LOGGED_LOSSES})

    # ----- data statistics and checkpoint contents -------------------------------------------------

    def setup(self, stage: str) -> None:
        set_float32_precision(self.float32_precision)
        datamodule = getattr(self.trainer, "datamodule", None)
        if datamodule is None or datamodule.normalisation is None:
            return
        if (datamodule.audio_dim, datamodule.pose_dim) != (self.audio_dim, self.pose_dim):
            raise ValueError(
                f"the data gives {datamodule.audio_dim}-d audio features and {datamodule.pose_dim}-d poses, "
                f"but the net expects {self.audio_dim} and {self.pose_dim} "
                "(set model.encoder.audio_dim / model.decoder.pose_dim to match data.audio.n_mfcc and data.pose_joints)"
            )
        norm = datamodule.normalisation
        for name in STATISTICS:
            getattr(self, name).copy_(torch.from_numpy(getattr(norm, name)))
        self.pose_joints = list(datamodule.pose_joints)
        self.template_bvh = datamodule.template_bvh

    def _apply(self, fn: Callable, recurse: bool = True) -> GestureModule:
        """Every conversion of the module (`.to`, `.cuda`, `.double`, ...) moves the normalisation
        statistics and the epoch-loss sums with it but leaves them float32, whatever the net's dtype.

        A true-precision run (`trainer.precision=bf16-true`, `64-true`) converts the whole module.
        In bfloat16 (8 significant bits) the statistics would shift generated pose features by up to
        1.25 of their standard deviations on the demo data (a mean of 9.3 beside a standard deviation
        of 0.01), and the metrics' frame counts would stop growing (bfloat16's spacing at 2**18 is
        2048 and sums round to nearest, so a batch of fewer than 1024 frames adds nothing). The
        statistics are converted to float32 from the values they held before the conversion, so a
        bfloat16 conversion loses none of their float32 digits (and float64 statistics, as
        `load_state_dict(..., assign=True)` leaves them, become float32 at the next conversion);
        the metrics are set back to float32 (Lightning converts the module before their first
        update, while they hold zeros).
        """
        statistics = {name: self._buffers[name] for name in STATISTICS}
        super()._apply(fn, recurse)
        for name, kept in statistics.items():
            if self._buffers[name].dtype != torch.float32:
                self._buffers[name] = kept.to(self._buffers[name].device, torch.float32)
        for metric in self.epoch_losses.values():
            if metric.dtype != torch.float32:
                metric.set_dtype(torch.float32)
        return self

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        statistics = {name: getattr(self, name) for name in STATISTICS}
        write_payload(checkpoint, statistics, self.pose_joints, self.template_bvh, self.run_config)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        """Take what the checkpoint carries besides the weights. A run that resumes (or tests) a
        checkpoint keeps its own `run_config`, so the checkpoints it writes carry its own output
        folder and settings; a module rebuilt for inference (empty `run_config`) takes the saved one."""
        extra = checkpoint.get(ENTRY, {})
        self.pose_joints = extra.get("pose_joints") or self.pose_joints
        self.template_bvh = extra.get("template_bvh") or self.template_bvh
        self.run_config = self.run_config or extra.get("config") or {}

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
        prediction = self.net(
            batch["audio"],
            batch["poses"],
            batch["padding_mask"],
            self.teacher_mask(batch),
            batch["start_pose"],
            self.look_ahead,
        )
        loss = masked_l1(prediction, batch["poses"], batch["padding_mask"])
        self._log_loss("train/loss", loss, batch["padding_mask"], on_step=True, prog_bar=True)
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        prediction = self.net(
            batch["audio"], batch["poses"], batch["padding_mask"], None, batch["start_pose"]
        )
        loss = masked_l1(prediction, batch["poses"], batch["padding_mask"])
        self._log_loss("val/loss", loss, batch["padding_mask"], prog_bar=True)
        return loss

    def test_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        prediction = self.generate(batch["audio"], batch["padding_mask"])
        loss = masked_l1(prediction, batch["poses"], batch["padding_mask"])
        self._log_loss("test/free_run_l1", loss, batch["padding_mask"])
        return loss

    def on_test_epoch_end(self) -> None:
        """The whole-recording scores of every test recording with motion (`test/recording_l1`,
        `test/recording_joint_cm`)."""
        self._log_recording_scores("test")

    def _log_recording_scores(self, split: str) -> None:
        """`{split}/recording_l1` and `{split}/recording_joint_cm`: the datamodule's evaluation
        recordings of `split` generated as `gesture.generate` generates them, by the module as it
        is now (`gesture.training.whole_recordings`), weighted by their frames. Every process
        scores the same recordings."""
        datamodule = getattr(self.trainer, "datamodule", None)
        recordings = [] if datamodule is None else datamodule.evaluation_recordings(split)
        if not recordings:
            return
        generator = live_generator(self, datamodule.fps, datamodule.audio_settings)
        l1, joints = (
            self.epoch_losses[_metric_key(f"{split}/{n}")] for n in ("recording_l1", "recording_joint_cm")
        )
        for score in score_recordings(generator, recordings, datamodule.batch_size):
            weight = torch.tensor(float(score.frames), device=l1.device)
            l1.update(torch.tensor(score.l1, device=l1.device), weight=weight)
            joints.update(torch.tensor(score.joint_cm, device=joints.device), weight=weight)
        self.log(f"{split}/recording_l1", l1, on_step=False, on_epoch=True)
        self.log(f"{split}/recording_joint_cm", joints, on_step=False, on_epoch=True)

    def _log_loss(
        self,
        name: str,
        loss: torch.Tensor,
        padding_mask: torch.Tensor,
        on_step: bool = False,
        prog_bar: bool = False,
    ) -> None:
        """Log a batch's `masked_l1` weighted by its real frames (`padding_mask (B, T)`), so that an
        epoch's value is the L1 over all its frames, whatever the batches and however many
        processes share them. With `on_step` the batch's own value is logged too, as `NAME_step`
        (the epoch's is then `NAME_epoch`)."""
        metric = self.epoch_losses[_metric_key(name)]
        metric.update(loss.detach(), weight=(~padding_mask).sum().float())
        if on_step:
            self.log(f"{name}_step", loss.detach(), on_step=True, on_epoch=False, prog_bar=prog_bar)
            self.log(f"{name}_epoch", metric, on_step=False, on_epoch=True)
        else:
            self.log(name, metric, on_step=False, on_epoch=True, prog_bar=prog_bar)

    def generate(self, audio: torch.Tensor, padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        """Free-running standardised poses (B, T, pose_dim) from standardised audio (B, T, audio_dim),
        starting from the training mean pose (zero in standardised units)."""
        start = audio.new_zeros((audio.shape[0], self.pose_dim))
        return self.net.generate(audio, start, build_decoding(self.net), padding_mask)

    def on_validation_epoch_end(self) -> None:
        """The whole-recording scores (`val/recording_l1`, `val/recording_joint_cm`) of the
        datamodule's evaluation recordings, and the free-running L1 (and a figure) of its
        `val_free_run_sentences` fixed val sentences, each decoded alone (`val/free_run_l1`)."""
        if self.trainer.sanity_checking:
            return
        self._log_recording_scores("val")
        datamodule = getattr(self.trainer, "datamodule", None)
        if datamodule is None or datamodule.val_free_run_sentences <= 0:
            return
        # As Lightning's loops treat their batches: floats in the precision of a true-precision run
        # (`64-true`, `bf16-true`: the net's dtype; unchanged otherwise), then onto the device.
        batch = self.trainer.precision_plugin.convert_input(datamodule.free_run_batch())
        batch = {k: v.to(self.device) if torch.is_tensor(v) else v for k, v in batch.items()}
        with torch.no_grad():
            generated = self.generate(batch["audio"], batch["padding_mask"])
        free_l1 = masked_l1(generated, batch["poses"], batch["padding_mask"])
        self._log_loss("val/free_run_l1", free_l1, batch["padding_mask"])
        if self.trainer.is_global_zero:
            self._log_figure(generated[0, : batch["lengths"][0]], batch["poses"][0, : batch["lengths"][0]])

    def _log_figure(self, generated: torch.Tensor, natural: torch.Tensor) -> None:
        """Height of `figure_joint` over time, generated vs natural, to TensorBoard."""
        experiment = getattr(self.logger, "experiment", None)
        if not hasattr(experiment, "add_figure") or not self.template_bvh:
            return
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from gesture.motion import from_pose_features, joint_positions, parse_bvh

        template = parse_bvh(self.template_bvh, source="checkpoint template")
        fig, ax = plt.subplots(figsize=(8, 3))
        for label, poses in (("natural", natural), ("generated", generated)):
            features = (poses * self.pose_std + self.pose_mean).cpu().numpy()
            motion = from_pose_features(features, template, joints=self.pose_joints)
            height = joint_positions(motion, joints=[self.figure_joint])[:, 0, 1]
            ax.plot(np.arange(len(height)) / motion.fps, height, label=label)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{self.figure_joint} height")
        ax.legend(loc="upper right")
        fig.tight_layout()
        experiment.add_figure("val/free_run_joint_height", fig, global_step=self.global_step)
        plt.close(fig)

    def configure_optimizers(self):
        """The optimizer (and scheduler) of the module's parameters, refused where the weights'
        dtype cannot hold its `eps` (`check_eps_representable`); works without a Trainer too."""
        optimizer = self.optimizer_factory(params=self.parameters())
        check_eps_representable(optimizer, None if self._trainer is None else self._trainer.precision)
        if self.scheduler_factory is None:
            return optimizer
        scheduler = self.scheduler_factory(optimizer=optimizer)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "monitor": "val/loss"}}


def check_eps_representable(optimizer: torch.optim.Optimizer, precision: str | None = None) -> None:
    """InputError when an optimizer's non-zero `eps` is under the smallest normal value
    (`torch.finfo(dtype).tiny`) of the dtype of the weights it steps, naming `trainer.precision`
    when `precision` is given (Lightning calls `configure_optimizers` after a true-precision run has
    converted the weights). Float16's smallest normal value is 6.1e-5: Adam's default eps (1e-8)
    is 0 there, and a subnormal one keeps few bits (1e-7 becomes 1.19e-7); where the square of a
    gradient underflows to 0 the step divides by eps alone, and a `16-true` demo run with
    eps=1e-7 reached NaN weights within 3 epochs. Bfloat16's (and float32's) is 1.2e-38, so
    Adam's default passes under `bf16-true`."""
    for group in optimizer.param_groups:
        eps = group.get("eps")
        if not isinstance(eps, float) or eps == 0:
            continue
        for dtype in {parameter.dtype for parameter in group["params"]}:
            tiny = torch.finfo(dtype).tiny
            if eps < tiny:
                setting = "" if precision is None else f"trainer.precision={precision}: "
                fix = (
                    "use float32 or bfloat16 weights"
                    if precision is None
                    else "use trainer.precision=16-mixed (float32 weights) or bf16-true"
                )
                raise InputError(
                    f"{setting}the optimizer's eps={eps:g} is under the smallest normal {dtype} value "
                    f"({tiny:.2g}; it is {torch.tensor(eps, dtype=dtype).item():.3g} there): where a "
                    "gradient's square underflows to 0 the step divides by eps alone and can make "
                    f"weights NaN; {fix}, or an eps of at least {tiny:.2g} (e.g. +model.optimizer.eps=1e-4)"
                )


def _metric_key(name: str) -> str:
    """A logged name as a module key (`train/loss` -> `train_loss`)."""
    return name.replace("/", "_")
