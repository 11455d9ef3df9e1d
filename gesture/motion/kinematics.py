"""Forward kinematics: joint positions from a `Motion`, vectorised over frames.

Two conventions for a joint's local translation (its position relative to the parent, in the
parent's frame), differing only for joints that have position channels:
- "fk": each position channel replaces that component of the OFFSET (as bvhio and most tools read
  BVH). GENEA files, whose non-root position channels equal the OFFSET, get their true bones.
- "genea_official": the GENEA 2022 organisers' positions (PyMO): a non-root joint's translation is
  OFFSET + its position channels and a root's is its position channels alone. On GENEA files every
  bone comes out doubled; use it only to reproduce published numbers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gesture.motion.rotations import euler_to_matrix
from gesture.motion.skeleton import Motion

CONVENTIONS = ("fk", "genea_official")


def joint_positions(
    motion: Motion, convention: str = "fk", joints: Sequence[str] | None = None
) -> np.ndarray:
    """`(frames, joints, 3)` float64 world positions in file units: every named joint in file order
    (End Sites left out), or the joints called `joints` in that order."""
    _check_convention(convention)
    skeleton = motion.skeleton
    wanted = list(range(skeleton.num_joints)) if joints is None else skeleton.indices(joints)
    world_rotation: dict[int, np.ndarray] = {}
    world_position: dict[int, np.ndarray] = {}
    for joint in _with_ancestors(wanted, skeleton.parents):
        parent = skeleton.parents[joint]
        translation = _local_translation(motion, joint, convention)
        rotation = _local_rotation(motion, joint)
        if parent < 0:
            world_rotation[joint] = rotation
            world_position[joint] = translation
        else:
            parent_rotation = world_rotation[parent]
            world_position[joint] = (
                world_position[parent] + np.matmul(parent_rotation, translation[..., None])[..., 0]
            )
            world_rotation[joint] = np.matmul(parent_rotation, rotation)
    if not wanted:
        return np.empty((motion.num_frames, 0, 3))
    return np.stack([world_position[j] for j in wanted], axis=1)


def local_translations(
    motion: Motion, convention: str = "fk", joints: Sequence[int] | None = None
) -> np.ndarray:
    """`(frames, joints, 3)` float64, file units: each joint's translation from its parent, in the
    parent's frame, under `convention` (see the module docstring); all joints or the indices `joints`."""
    _check_convention(convention)
    joints = range(motion.skeleton.num_joints) if joints is None else joints
    result = np.empty((motion.num_frames, len(joints), 3))
    for k, joint in enumerate(joints):
        result[:, k] = _local_translation(motion, joint, convention)
    return result


def local_rotations(motion: Motion, joints: Sequence[int] | None = None) -> np.ndarray:
    """`(frames, joints, 3, 3)` float64: each joint's rotation relative to its parent, from its rotation
    channels in its own channel order (identity for a joint without rotation channels)."""
    joints = range(motion.skeleton.num_joints) if joints is None else joints
    result = np.empty((motion.num_frames, len(joints), 3, 3))
    for k, joint in enumerate(joints):
        result[:, k] = _local_rotation(motion, joint)
    return result


def _local_translation(motion: Motion, joint: int, convention: str) -> np.ndarray:
    """`(frames, 3)` float64 translation of one joint from its parent."""
    skeleton = motion.skeleton
    columns, axes = skeleton.position_columns(joint)
    translation = np.repeat(skeleton.offsets[joint][None], motion.num_frames, axis=0)
    channels = np.asarray(motion.values[:, columns], dtype=np.float64)
    if convention == "fk":
        translation[:, axes] = channels
    elif skeleton.parents[joint] < 0:
        translation[:] = 0.0
        translation[:, axes] = channels
    else:
        translation[:, axes] += channels
    return translation


def _local_rotation(motion: Motion, joint: int) -> np.ndarray:
    """`(frames, 3, 3)` float64 rotation of one joint relative to its parent."""
    columns, order = motion.skeleton.rotation_columns(joint)
    return euler_to_matrix(motion.values[:, columns], order)


def _check_convention(convention: str) -> None:
    if convention not in CONVENTIONS:
        raise ValueError(f"unknown convention {convention!r}; choose one of {', '.join(CONVENTIONS)}")


def _with_ancestors(joints: list[int], parents: Sequence[int]) -> list[int]:
    """`joints` and all their ancestors, sorted (file order puts parents first)."""
    needed: set[int] = set()
    for joint in joints:
        while joint >= 0 and joint not in needed:
            needed.add(joint)
            joint = parents[joint]
    return sorted(needed)
