"""Pose features -> BVH channel values, a few frames at a time, equal to converting the whole motion.

`gesture.motion.from_pose_features` writes each joint's rotation as Euler angles continuous along
the motion: a frame may take the twin triple (a + 180, 180 - b, c + 180) of its angles, and every
angle is unwrapped against the previous frame. Here each batch of frames is converted together with
the last frame before it, which `from_pose_features` keeps as decomposed; the batch then follows
the branch and the unwrapping that frame had in the output so far.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gesture.motion import Motion, from_pose_features

TWIN_SHIFT = np.array([180.0, 0.0, 180.0])
"""Added to (a, b, c), with b replaced by 180 - b, gives the same rotation (the twin triple)."""


class StreamingMotion:
    """`convert(features (n, pose_dim))` raw pose features -> `(n, channels)` float64 channel values
    of `template`'s skeleton, in BVH channel order: the rows `from_pose_features` gives for the
    whole motion so far, up to float rounding."""

    def __init__(self, template: Motion, joints: Sequence[str]) -> None:
        self.template = template
        self.joints = tuple(joints)
        skeleton = template.skeleton
        self.rotation_columns = np.stack([skeleton.rotation_columns(j)[0] for j in skeleton.indices(joints)])
        self._previous_features: np.ndarray | None = None
        self._previous_values: np.ndarray | None = None

    def convert(self, features: np.ndarray) -> np.ndarray:
        if features.shape[0] == 0:
            return np.zeros((0, self.template.skeleton.num_channels))
        if self._previous_features is None:
            values = from_pose_features(features, self.template, self.joints).values
        else:
            joined = np.concatenate([self._previous_features, features])
            values = from_pose_features(joined, self.template, self.joints).values
            values = self._continue(values)
        self._previous_features = features[-1:]
        self._previous_values = values[-1]
        return values

    def _continue(self, values: np.ndarray) -> np.ndarray:
        """`values` of the previous frame and the new ones, converted on their own -> the new rows on
        the previous frame's branch and unwrapping."""
        columns = self.rotation_columns
        angles = values[:, columns]  # (1 + n, joints, 3); row 0 as decomposed
        previous = self._previous_values[columns]  # (joints, 3) as output before
        twin = np.abs((previous[:, 0] - angles[0, :, 0] + 180.0) % 360.0 - 180.0) > 90.0
        new = angles[1:].copy()
        new[:, twin] = new[:, twin] + TWIN_SHIFT
        new[:, twin, 1] = 180.0 - angles[1:, twin, 1]
        path = np.unwrap(np.concatenate([previous[None], new]), period=360.0, axis=0)
        rows = values[1:].copy()
        rows[:, columns] = path[1:]
        return rows
