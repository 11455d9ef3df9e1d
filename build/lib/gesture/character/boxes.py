"""A figure to skin: one box per bone of a skeleton's rest pose, each bound wholly to its bone's joint."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gesture.motion.alignment import HELPER_SWITCH
from gesture.motion.retarget import rest_positions
from gesture.motion.skeleton import Skeleton

if TYPE_CHECKING:
    from gesture.character.gltf import GltfSettings

# A box's 6 faces, each as 4 of its 8 corners (bit 0: far end, bit 1: +side, bit 2: +up) in
# counter-clockwise order seen from outside, and the face's outward normal in (length, side, up).
_FACES = (
    ((0, 4, 6, 2), (-1, 0, 0)),
    ((1, 3, 7, 5), (1, 0, 0)),
    ((0, 1, 5, 4), (0, -1, 0)),
    ((2, 6, 7, 3), (0, 1, 0)),
    ((0, 2, 3, 1), (0, 0, -1)),
    ((4, 5, 7, 6), (0, 0, 1)),
)
_TRIANGLES = np.array([0, 1, 2, 0, 2, 3])


@dataclass(frozen=True)
class Boxes:
    """The mesh: `positions` and `normals` `(vertices, 3)` float (metres), `joints` `(vertices, 4)`
    uint16 (the joint each vertex follows first), `weights` `(vertices, 4)` float (1, 0, 0, 0) and
    `indices` `(triangles * 3,)` uint16 or uint32."""

    positions: np.ndarray
    normals: np.ndarray
    joints: np.ndarray
    weights: np.ndarray
    indices: np.ndarray


def bone_segments(skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`(starts (bones, 3), ends (bones, 3), joints (bones,))` in file units: every joint's bone
    from its parent (bound to the parent) and every End Site's from its joint, leaving out the bone
    below a root that has a single child (a world reference node, not part of the body)."""
    rest = rest_positions(skeleton)
    parents = skeleton.parents
    child_counts = np.bincount([p for p in parents if p >= 0], minlength=skeleton.num_joints)
    bones = [
        (rest[p], rest[j], p)
        for j, p in enumerate(parents)
        if p >= 0 and not (parents[p] < 0 and child_counts[p] == 1)
    ]
    bones += [(rest[s.parent], rest[s.parent] + s.offset, s.parent) for s in skeleton.end_sites]
    starts, ends, joints = zip(*bones, strict=True) if bones else ((), (), ())
    return np.reshape(starts, (-1, 3)), np.reshape(ends, (-1, 3)), np.array(joints, dtype=np.int64)


def bone_boxes(skeleton: Skeleton, metres_per_unit: float, settings: GltfSettings) -> Boxes:
    """A box around every bone of `bone_segments` longer than the narrowest box, in metres."""
    starts, ends, joints = bone_segments(skeleton)
    starts, ends = starts * metres_per_unit, ends * metres_per_unit
    lengths = np.linalg.norm(ends - starts, axis=1)
    keep = lengths > settings.box_min_width_m
    starts, ends, joints, lengths = starts[keep], ends[keep], joints[keep], lengths[keep]
    along = (ends - starts) / lengths[:, None]
    helper = np.where(np.abs(along[:, 1:2]) < HELPER_SWITCH, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    side = np.cross(helper, along)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    up = np.cross(along, side)
    half = (
        np.clip(settings.box_width_fraction * lengths, settings.box_min_width_m, settings.box_max_width_m) / 2
    )
    bits = np.arange(8)
    corners = (
        np.where((bits & 1)[None, :, None] > 0, ends[:, None], starts[:, None])
        + np.where((bits & 2)[None, :, None] > 0, 1.0, -1.0) * (half[:, None, None] * side[:, None])
        + np.where((bits & 4)[None, :, None] > 0, 1.0, -1.0) * (half[:, None, None] * up[:, None])
    )  # (bones, 8, 3)
    frames = np.stack([along, side, up], axis=1)  # (bones, 3 axes, 3)
    face_corners = np.array([corners_of for corners_of, _ in _FACES])  # (6, 4)
    face_normals = np.array([normal for _, normal in _FACES], dtype=np.float64)  # (6, 3)
    positions = corners[:, face_corners].reshape(-1, 3)  # (bones * 24, 3)
    normals = np.repeat(np.einsum("fa,bax->bfx", face_normals, frames), 4, axis=1).reshape(-1, 3)
    vertices = len(positions)
    index_type = np.uint16 if vertices < np.iinfo(np.uint16).max else np.uint32
    quads = np.arange(len(joints) * 6)[:, None] * 4
    indices = (quads + _TRIANGLES[None]).reshape(-1).astype(index_type)
    bound = np.zeros((vertices, 4), dtype=np.uint16)
    bound[:, 0] = np.repeat(joints, 24)
    weights = np.zeros((vertices, 4))
    weights[:, 0] = 1.0
    return Boxes(positions=positions, normals=normals, joints=bound, weights=weights, indices=indices)
