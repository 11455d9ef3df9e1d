"""Pose features -> BVH channel values for many streams at once, equal to converting each whole motion.

`gesture.motion.from_pose_features` writes each joint's rotation as Euler angles continuous along
the motion: a frame may take the twin triple (a + 180, 180 - b, c + 180) of its angles, and every
angle is unwrapped against the previous frame. Here each stream's new frames are converted together
with the last frame before them, which the conversion keeps as decomposed; the new frames then
follow the branch and the unwrapping that frame had in the stream's output so far. All streams of a
call are decomposed in one vectorised pass (`PoseChannels`, frames along axis 0, streams along 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gesture.motion import Motion, PoseChannels
from gesture.motion.retarget import Retargeter

TWIN_SHIFT = np.array([180.0, 0.0, 180.0])
"""Added to (a, b, c), with b replaced by 180 - b, gives the same rotation (the twin triple)."""


@dataclass
class MotionTrack:
    """One stream's last frame: its pose features `(pose_dim,)` and its output values `(channels,)`
    (None before the first frame); retargeted, its values on the target skeleton too."""

    features: np.ndarray | None = None
    values: np.ndarray | None = None
    retargeted: np.ndarray | None = None


class StreamingMotion:
    """`convert(tracks, features (B, T, pose_dim), counts)` raw pose features of B streams, stream b's
    first `counts[b]` rows new -> each stream's `(counts[b], channels)` float64 channel values of
    `template`'s skeleton in BVH channel order: the rows `from_pose_features` gives for its whole
    motion so far, up to float rounding. Rows past a stream's count are ignored. With a `retargeter`
    (docs/character.md), the rows are then moved onto its target skeleton, continuing each stream's
    angles without jumps."""

    def __init__(self, template: Motion, joints: Sequence[str], retargeter: Retargeter | None = None) -> None:
        self.layout = PoseChannels(template, joints)
        self.retargeter = retargeter
        self.channels = (
            template.skeleton.num_channels if retargeter is None else retargeter.target.num_channels
        )

    def convert(
        self, tracks: Sequence[MotionTrack], features: np.ndarray, counts: Sequence[int]
    ) -> list[np.ndarray]:
        if features.shape[1] == 0:
            return [np.zeros((0, self.channels)) for _ in tracks]
        # Row 0 of each stream: its last frame so far, or its first new frame again (no motion: no
        # branch switch, nothing to unwrap), so that the new rows continue from it.
        before = np.stack(
            [f[0] if t.features is None else t.features for t, f in zip(tracks, features, strict=True)]
        )
        joined = np.concatenate([before[:, None], features], axis=1).transpose(1, 0, 2)
        values = self.layout.values(joined)  # (1 + T, B, channels)
        columns = self.layout.rotation_columns
        angles = values[..., columns]  # (1 + T, B, joints, 3); row 0 as decomposed
        previous = np.stack(
            [angles[0, b] if t.values is None else t.values[columns] for b, t in enumerate(tracks)]
        )  # (B, joints, 3) as output before
        twin = np.abs((previous[..., 0] - angles[0, ..., 0] + 180.0) % 360.0 - 180.0) > 90.0
        new = np.where(twin[..., None], angles[1:] + TWIN_SHIFT, angles[1:])
        new[..., 1] = np.where(twin, 180.0 - angles[1:, ..., 1], angles[1:, ..., 1])
        path = np.unwrap(np.concatenate([previous[None], new]), period=360.0, axis=0)
        rows = values[1:]
        rows[..., columns] = path[1:]
        out = []
        for b, (track, count) in enumerate(zip(tracks, counts, strict=True)):
            out.append(rows[:count, b].copy())
            if count:
                track.features, track.values = features[b, count - 1], out[-1][-1]
                if self.retargeter is not None:
                    out[-1] = self.retargeter.values(out[-1], previous=track.retargeted)
                    track.retargeted = out[-1][-1]
        return out
