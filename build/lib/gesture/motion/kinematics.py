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
    if not wanted:
        return np.empty((motion.num_frames, 0, 3))
    world_position, _ = _world(motion, convention, _with_ancestors(wanted, skeleton.parents))
    return np.stack([world_position[j] for j in wanted], axis=1)


def world_transforms(motion: Motion, convention: str = "fk") -> tuple[np.ndarray, np.ndarray]:
    """Every joint's world placement, in file order: `(positions (frames, joints, 3) float64 in file
    units, rotations (frames, joints, 3, 3) float64)`, a joint's rotation taking its local frame to
    the world's."""
    _check_convention(convention)
    joints = list(range(motion.skeleton.num_joints))
    world_position, world_rotation = _world(motion, convention, joints)
    return np.stack([world_position[j] for j in joints], axis=1), np.stack(
        [world_rotation[j] for j in joints], axis=1
    )


def _world(
    motion: Motion, convention: str, needed: list[int]
) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """World positions `(frames, 3)` and rotations `(frames, 3, 3)` of the joints `needed` (sorted,
    each with its ancestors), keyed by joint index."""
    parents = motion.skeleton.parents
    translations = local_translations(motion, convention, needed)
    rotations = local_rotations(motion, needed)
    world_rotation: dict[int, np.ndarray] = {}
    world_position: dict[int, np.ndarray] = {}
    for k, joint in enumerate(needed):
        parent = parents[joint]
        if parent < 0:
            world_rotation[joint] = rotations[:, k]
            world_position[joint] = translations[:, k]
        else:
            parent_rotation = world_rotation[parent]
            world_position[joint] = (
                world_position[parent] + np.matmul(parent_rotation, translations[:, k, :, None])[..., 0]
            )
            world_rotation[joint] = np.matmul(parent_rotation, rotations[:, k])
    return world_position, world_rotation


def local_translations(
    motion: Motion, convention: str = "fk", joints: Sequence[int] | None = None
) -> np.ndarray:
    """`(frames, joints, 3)` float64, file units: each joint's translation from its parent, in the
    parent's frame, under `convention` (see the module docstring); all joints or the indices `joints`."""
    _check_convention(convention)
    skeleton = motion.skeleton
    joints = list(range(skeleton.num_joints) if joints is None else joints)
    result = np.repeat(skeleton.offsets[joints][None], motion.num_frames, axis=0)
    slots, axes, columns = [], [], []  # each position channel: its column -> (joint slot, axis)
    for k, joint in enumerate(joints):
        joint_columns, joint_axes = skeleton.position_columns(joint)
        slots += [k] * len(joint_columns)
        axes += joint_axes.tolist()
        columns += joint_columns.tolist()
    slots, axes = np.array(slots, dtype=np.int64), np.array(axes, dtype=np.int64)
    channels = np.asarray(motion.values[:, np.array(columns, dtype=np.int64)], dtype=np.float64)
    if convention == "genea_official":
        roots = [k for k, joint in enumerate(joints) if skeleton.parents[joint] < 0]
        result[:, roots] = 0.0  # a root's translation is its channels alone, another's OFFSET + channels
        on_offset = ~np.isin(slots, roots)
        channels[:, on_offset] += result[:, slots[on_offset], axes[on_offset]]
    result[:, slots, axes] = channels
    return result


def local_rotations(motion: Motion, joints: Sequence[int] | None = None) -> np.ndarray:
    """`(frames, joints, 3, 3)` float64: each joint's rotation relative to its parent, from its rotation
    channels in its own channel order (identity for a joint without rotation channels); one
    `euler_to_matrix` pass per rotation order."""
    skeleton = motion.skeleton
    joints = list(range(skeleton.num_joints) if joints is None else joints)
    by_order: dict[str, list[tuple[int, np.ndarray]]] = {}
    for k, joint in enumerate(joints):
        columns, order = skeleton.rotation_columns(joint)
        by_order.setdefault(order, []).append((k, columns))
    result = np.empty((motion.num_frames, len(joints), 3, 3))
    for order, group in by_order.items():
        slots = [k for k, _ in group]
        columns = np.array([joint_columns for _, joint_columns in group], dtype=np.int64)
        result[:, slots] = euler_to_matrix(motion.values[:, columns], order)
    return result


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
