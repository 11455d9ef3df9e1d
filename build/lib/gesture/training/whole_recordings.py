"""Whole-recording scores: recordings decoded as `gesture.generate` decodes them, against natural motion.

`score_recordings(generator, recordings, pose_std)` runs a `Generator` over the raw audio features of
whole recordings (`Generator.generate_features`), passes the poses through BVH values
(`Generator.to_motion`) and back to pose features, as a written BVH file gives them, and scores every
frame that has natural motion: L1 in units of `recording_pose_std`, the spread of the whole training
recordings as their files hold them (the same whatever a run trains on: `data.training_samples`, the
shuffled-audio control). `live_generator(net,
datamodule)` is the `Generator` of a training as it stands: what a checkpoint written now generates.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from gesture.checkpoint import STATISTICS
from gesture.data.batching import SentenceSample
from gesture.data.statistics import ColumnMoments
from gesture.decoding import build_decoding
from gesture.generator import Generator
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.motion import from_pose_features, joint_positions, parse_bvh, to_pose_features


@dataclass(frozen=True)
class RecordingScore:
    """One recording's score over its `frames` frames with natural motion: `l1`, the mean absolute
    difference of the pose features divided by a per-column std (`recording_pose_std`), and
    `joint_cm`, the mean distance between generated and natural positions of the pose joints in
    file units (cm for GENEA)."""

    name: str
    frames: int
    l1: float
    joint_cm: float


def recording_pose_std(recordings: Sequence[SentenceSample], floor: float) -> np.ndarray:
    """`(pose_dim,)` float32: the per-column std of the pose features over every frame of
    `recordings` (whole recordings with motion), at least `floor`. ValueError for no frames."""
    moments = ColumnMoments()
    for recording in recordings:
        moments.add(recording.poses)
    return np.maximum(moments.std, floor).astype(np.float32)


def live_generator(net: HybridSeq2Seq, datamodule) -> Generator:
    """The `Generator` of a training's net as it is now (in float32: a float32 copy when a
    true-precision run holds it in another dtype) and of its set-up `GestureDataModule`'s
    statistics, pose joints, skeleton template and feature settings, decoding with float32
    decoder weights and no CUDA graphs."""
    if any(parameter.dtype != torch.float32 for parameter in net.parameters()):
        net = copy.deepcopy(net).float()
    device = next(net.parameters()).device
    norm = datamodule.normalisation
    statistics = {name: torch.tensor(getattr(norm, name), device=device) for name in STATISTICS}
    return Generator(
        net=net,
        pose_joints=tuple(datamodule.pose_joints),
        template=parse_bvh(datamodule.template_bvh, source="the data's skeleton template"),
        fps=datamodule.hparams.fps,
        audio_settings=datamodule.hparams.audio,
        decoding=build_decoding(net, "float32"),
        **statistics,
    )


def score_recordings(
    generator: Generator, recordings: Sequence[SentenceSample], batch_size: int, pose_std: np.ndarray
) -> list[RecordingScore]:
    """Scores of whole recordings (samples of all their frames with `poses`, raw features),
    decoded `batch_size` at a time, L1 in units of `pose_std` `(pose_dim,)`; in the order given.
    ValueError for a recording without motion."""
    scores = []
    for first in range(0, len(recordings), batch_size):
        batch = recordings[first : first + batch_size]
        generated = generator.generate_features([np.array(recording.audio) for recording in batch])
        scores += [score_generated(generator, r, g, pose_std) for r, g in zip(batch, generated, strict=True)]
    return scores


def mean_scores(scores: Sequence[RecordingScore]) -> tuple[float, float]:
    """`(l1, joint_cm)` over all frames of `scores` (each recording weighted by its frames)."""
    frames = np.array([s.frames for s in scores], dtype=np.float64)
    l1 = np.array([s.l1 for s in scores])
    joints = np.array([s.joint_cm for s in scores])
    return float((l1 * frames).sum() / frames.sum()), float((joints * frames).sum() / frames.sum())


def score_generated(
    generator: Generator, recording: SentenceSample, generated: np.ndarray, pose_std: np.ndarray
) -> RecordingScore:
    """One recording's score of its raw generated pose features `(frames, pose_dim)` (see `RecordingScore`);
    ValueError for a recording without motion."""
    if recording.poses is None:
        raise ValueError(f"{recording.recording}: no natural motion to score against")
    frames = min(len(generated), len(recording.poses))
    motion = generator.to_motion(generated[:frames])
    features = to_pose_features(motion, joints=generator.pose_joints)
    natural = np.asarray(recording.poses[:frames], dtype=np.float32)
    l1 = float(np.mean(np.abs(features - natural) / pose_std, dtype=np.float64))
    natural_motion = from_pose_features(natural, generator.template, joints=generator.pose_joints)
    distance = np.linalg.norm(
        joint_positions(motion, joints=generator.pose_joints)
        - joint_positions(natural_motion, joints=generator.pose_joints),
        axis=-1,
    )
    return RecordingScore(recording.recording, frames, l1, float(distance.mean()))
