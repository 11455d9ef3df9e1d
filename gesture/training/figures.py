"""The validation figure: one free-running val sentence, generated against natural, to the logger."""

from __future__ import annotations

import numpy as np
import torch
from lightning.pytorch import Callback, LightningModule, Trainer

from gesture.errors import InputError
from gesture.motion import from_pose_features, joint_positions, parse_bvh

FIGURE_TAG = "val/free_run_joint_height"


class FreeRunFigure(Callback):
    """After each validation (not the sanity check), in the first process, the height of `joint`
    over time (seconds) in the DataModule's first free-running val sentence, generated alone from
    the mean pose and natural, as the figure `FIGURE_TAG` of a logger that takes figures
    (`add_figure`: TensorBoard); nothing otherwise.

    `joint` null picks the first of `joint_candidates` that is a pose joint (GENEA's `b_r_wrist`,
    then the ZEGGS/BEAT `RightHand`, ...). At setup, before any training step, a configured `joint`
    that is not a pose joint, or no candidate among the pose joints, raises an `InputError` naming
    `callbacks.free_run_figure.joint`."""

    def __init__(self, joint: str | None = None, joint_candidates: list[str] | tuple[str, ...] = ()) -> None:
        super().__init__()
        self.configured = joint
        self.joint_candidates = tuple(joint_candidates)
        self.joint = joint

    def setup(self, trainer: Trainer, pl_module: LightningModule, stage: str) -> None:
        datamodule = getattr(trainer, "datamodule", None)
        if datamodule is None or not hasattr(datamodule, "pose_joints"):
            return
        self.joint = self.resolve(tuple(datamodule.pose_joints))

    def resolve(self, pose_joints: tuple[str, ...]) -> str:
        """The joint to plot among `pose_joints`: the configured one, else the first candidate."""
        if self.configured is not None:
            if self.configured not in pose_joints:
                raise InputError(
                    f"callbacks.free_run_figure.joint={self.configured} is not a pose joint of this data "
                    f"({len(pose_joints)} joints: {', '.join(pose_joints[:5])}, ...): pass one of them, "
                    "or callbacks.free_run_figure.joint=null to pick it from joint_candidates"
                )
            return self.configured
        for name in self.joint_candidates:
            if name in pose_joints:
                return name
        raise InputError(
            f"callbacks.free_run_figure.joint=null: none of joint_candidates ({', '.join(self.joint_candidates)}) "
            f"is a pose joint of this data ({', '.join(pose_joints[:5])}, ...): pass "
            "callbacks.free_run_figure.joint=NAME"
        )

    def on_validation_epoch_end(self, trainer: Trainer, pl_module: LightningModule) -> None:
        datamodule = trainer.datamodule
        if (
            trainer.sanity_checking
            or not trainer.is_global_zero
            or datamodule.hparams.val_free_run_sentences <= 0
        ):
            return
        experiment = getattr(pl_module.logger, "experiment", None)
        if not hasattr(experiment, "add_figure"):
            return
        batch = pl_module.loop_batch(datamodule.free_run_batch(1))
        with torch.no_grad():
            generated = pl_module.generate(batch["audio"], batch["padding_mask"])[0]
        figure = self.figure(datamodule, {"natural": batch["poses"][0], "generated": generated})
        experiment.add_figure(FIGURE_TAG, figure, global_step=trainer.global_step)

    def figure(self, datamodule, poses: dict[str, torch.Tensor]):
        """A matplotlib figure of `joint`'s height in each labelled `(frames, pose_dim)` run of
        standardised poses, on the DataModule's skeleton template (`add_figure` closes it)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        norm = datamodule.normalisation
        template = parse_bvh(datamodule.template_bvh, source="the data's skeleton template")
        figure, axes = plt.subplots(figsize=(8, 3))
        for label, standardised in poses.items():
            features = standardised.float().cpu().numpy() * norm.pose_std + norm.pose_mean
            motion = from_pose_features(features, template, joints=datamodule.pose_joints)
            height = joint_positions(motion, joints=[self.joint])[:, 0, 1]
            axes.plot(np.arange(len(height)) / motion.fps, height, label=label)
        axes.set_xlabel("time (s)")
        axes.set_ylabel(f"{self.joint} height")
        axes.legend(loc="upper right")
        figure.tight_layout()
        return figure
