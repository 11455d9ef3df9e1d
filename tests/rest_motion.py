"""A shared test motion: a skeleton at rest, for tests that need some valid motion to write or draw."""

from __future__ import annotations

import numpy as np

from gesture.motion import Motion, Skeleton
from gesture.synthetic.skeleton import demo_skeleton


def rest_pose(frames: int = 1, skeleton: Skeleton | None = None) -> Motion:
    """`frames` frames of `skeleton` (default: the demo skeleton) at rest at 30 fps: position
    channels hold the joint offsets, rotations are 0."""
    skeleton = skeleton or demo_skeleton()
    values = np.zeros((frames, skeleton.num_channels))
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        values[:, columns] = skeleton.offsets[joint, axes]
    return Motion(skeleton=skeleton, frame_time=1 / 30, values=values)
