"""The paper's pose representation: per selected joint 12 numbers, 56 joints -> 672 features.

Per joint, in the order of the joint list: its local translation x, y, z (its position channels, in
file units; the OFFSET where it has none), then the 9 entries, row-major, of the rotation matrix of
its Euler angles in its own channel order (column-vector convention: R = Rz @ Rx @ Ry for ZXY).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gesture.errors import InputError
from gesture.motion.joint_sets import GENEA_56
from gesture.motion.kinematics import local_rotations, local_translations
from gesture.motion.rotations import continuous_euler, matrix_to_euler, nearest_rotation
from gesture.motion.skeleton import Motion, Skeleton

FEATURES_PER_JOINT = 12


def pose_width(joints: Sequence[str] | None) -> int:
    """The width of the pose features of `joints` (None: `GENEA_56`): 12 per joint."""
    return FEATURES_PER_JOINT * len(GENEA_56 if joints is None else joints)


def to_pose_features(motion: Motion, joints: Sequence[str] = GENEA_56) -> np.ndarray:
    """`(frames, 12 * len(joints))` float32: translations in file units, then rotation-matrix entries."""
    indices = _rotating_joints(motion.skeleton, joints)
    translations = local_translations(motion, "fk", indices)
    rotations = local_rotations(motion, indices).reshape(motion.num_frames, len(indices), 9)
    features = np.concatenate([translations, rotations], axis=2)
    return features.reshape(motion.num_frames, -1).astype(np.float32)


def from_pose_features(features: np.ndarray, template: Motion, joints: Sequence[str] = GENEA_56) -> Motion:
    """A full-skeleton `Motion` from `(frames, 12 * len(joints))` features on `template`'s skeleton.

    Every channel starts from the template's first frame (so unselected joints keep it on every
    frame); each selected joint gets its position channels from the features and its rotation
    channels from the nearest rotation (SVD) to its 3x3 block, as Euler angles in its channel order
    that are continuous across frames. Frame time is the template's.
    """
    layout = PoseChannels(template, joints)
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or features.shape[1] != layout.width:
        raise InputError(
            f"pose features of shape {features.shape} do not fit {layout.joints} joints: expected (frames, "
            f"{layout.width}) = {FEATURES_PER_JOINT} per joint; the features and the joint list must match"
        )
    if not np.all(np.isfinite(features)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(features), axis=1))[0])
        raise InputError(f"pose features are not finite (first at frame {frame})")
    return Motion(skeleton=template.skeleton, frame_time=template.frame_time, values=layout.values(features))


class PoseChannels:
    """Where the pose features of `joints` go among `template`'s BVH channels, worked out once.

    `values(features (frames, .., width))` -> `(frames, .., channels)` float64: the rows
    `from_pose_features` gives, with any batch axes after the frame axis (the Euler angles are
    continuous along axis 0 only). Features are not checked (see `from_pose_features`).
    """

    def __init__(self, template: Motion, joints: Sequence[str] = GENEA_56) -> None:
        skeleton = template.skeleton
        indices = _rotating_joints(skeleton, joints)
        if template.num_frames == 0:
            raise InputError("the template motion has no frames; it needs one to fill the unselected joints")
        self.joints = len(indices)
        self.width = FEATURES_PER_JOINT * self.joints
        self.rest = np.asarray(template.values, dtype=np.float64)[0]
        positions = [skeleton.position_columns(joint) for joint in indices]
        self.position_columns = np.concatenate([columns for columns, _ in positions])
        # Into the features' translations `(.., joints * 3)`: joint k's axis a is column 3k + a.
        self.position_sources = np.concatenate([3 * k + axes for k, (_, axes) in enumerate(positions)])
        rotations = [skeleton.rotation_columns(joint) for joint in indices]
        self.rotation_columns = np.stack([columns for columns, _ in rotations])  # (joints, 3)
        orders = [order for _, order in rotations]
        self.order_groups = [
            (order, np.array([k for k, joint_order in enumerate(orders) if joint_order == order]))
            for order in sorted(set(orders))
        ]  # one decomposition per rotation order

    def values(self, features: np.ndarray) -> np.ndarray:
        lead = features.shape[:-1]
        per_joint = np.asarray(features, dtype=np.float64).reshape(*lead, self.joints, FEATURES_PER_JOINT)
        rotations = nearest_rotation(per_joint[..., 3:].reshape(*lead, self.joints, 3, 3))
        angles = np.empty((*lead, self.joints, 3))
        for order, group in self.order_groups:
            angles[..., group, :] = matrix_to_euler(rotations[..., group, :, :], order)
        values = np.repeat(self.rest[None], int(np.prod(lead)), axis=0).reshape(*lead, -1)
        translations = per_joint[..., :3].reshape(*lead, 3 * self.joints)
        values[..., self.position_columns] = translations[..., self.position_sources]
        values[..., self.rotation_columns] = continuous_euler(angles)
        return values


def _rotating_joints(skeleton: Skeleton, joints: Sequence[str]) -> list[int]:
    """Indices of `joints`; each must have all three rotation channels (a matrix has three degrees of freedom)."""
    indices = skeleton.indices(joints)
    for joint in indices:
        order = skeleton.rotation_columns(joint)[1]
        if len(order) != 3:
            raise InputError(
                f"joint {skeleton.names[joint]!r} has rotation channels {order or 'none'}; "
                "the pose features need all three (X, Y and Z rotation) for every selected joint"
            )
    return indices
