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
    skeleton = template.skeleton
    indices = _rotating_joints(skeleton, joints)
    features = np.asarray(features, dtype=np.float64)
    width = FEATURES_PER_JOINT * len(indices)
    if features.ndim != 2 or features.shape[1] != width:
        raise InputError(
            f"pose features of shape {features.shape} do not fit {len(indices)} joints: expected (frames, {width}) "
            f"= {FEATURES_PER_JOINT} per joint; the features and the joint list must match"
        )
    if not np.all(np.isfinite(features)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(features), axis=1))[0])
        raise InputError(f"pose features are not finite (first at frame {frame})")
    if template.num_frames == 0:
        raise InputError("the template motion has no frames; it needs one to fill the unselected joints")
    frames = features.shape[0]
    per_joint = features.reshape(frames, len(indices), FEATURES_PER_JOINT)
    rotations = nearest_rotation(per_joint[:, :, 3:].reshape(frames, len(indices), 3, 3))
    values = np.repeat(np.asarray(template.values, dtype=np.float64)[:1], frames, axis=0)
    rotation_columns = [skeleton.rotation_columns(joint) for joint in indices]
    angles = np.empty((frames, len(indices), 3))
    for order in {order for _, order in rotation_columns}:  # one decomposition per rotation order
        group = [k for k, (_, joint_order) in enumerate(rotation_columns) if joint_order == order]
        angles[:, group] = matrix_to_euler(rotations[:, group], order)
    angles = continuous_euler(angles)
    for k, joint in enumerate(indices):
        columns, axes = skeleton.position_columns(joint)
        values[:, columns] = per_joint[:, k, axes]
        values[:, rotation_columns[k][0]] = angles[:, k]
    return Motion(skeleton=skeleton, frame_time=template.frame_time, values=values)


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
