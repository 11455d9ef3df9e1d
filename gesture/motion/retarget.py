"""Retargeting: a motion on one BVH skeleton (the source) moved onto another (the target).

A joint map names, for target joints, the source joint each follows. Every mapped target joint
takes its source joint's world rotation, corrected by a constant rest-pose alignment worked out once
from the two skeletons' rest poses (their OFFSETs, every rotation zero), so that

- each bone of the target (a mapped joint to its next mapped joint down the chain) points in the
  world where the matching source bone points, whatever the two rest poses (T or A pose, arms along
  other axes) and channel orders;
- the turn of a bone about its own length (twist) follows the source's: a chain of single bones
  (upper arm, forearm) takes it from the first joint below whose bones fix its whole rotation (the
  wrist, by its fingers) where both skeletons have one, else from the nearest mapped joint above;
- a joint with several mapped children (hips, chest, wrist) takes the rotation that best matches all
  its child bones (they can only all match when the two rest poses agree on their angles).

Unmapped target joints keep their rest rotation (zero channels). The target's root translation
follows its hips only: the mapped target root, else the one shallowest mapped joint on the root's
trunk (every joint above it unmapped, with a single child); it moves by its source joint's
displacement from rest, scaled by the ratio of the two skeletons' hip heights (which also converts
cm to m). A map without the hips (arms only) leaves the root at rest. A skeleton's floor is y = 0,
or its lowest rest point where that lies below 0 (a ROOT OFFSET of 0 0 0, the CMU convention, keeps
the hip height in the channels): the target's root is placed so that its floor lands on the
source's. Both skeletons share the world's axes (Y up, as BVH files are). Non-root position channels
of the target hold its OFFSETs.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gesture.errors import InputError, require_positive
from gesture.motion.alignment import best_rotation, shortest_rotation
from gesture.motion.kinematics import world_transforms
from gesture.motion.rotations import continuous_euler, matrix_to_euler
from gesture.motion.skeleton import POSITION_CHANNELS, Motion, Skeleton

log = logging.getLogger(__name__)

SHOWN = 5
"""How many joints an error message names."""


@dataclass(frozen=True)
class RetargetSettings:
    """`scale`: root translation factor, None for the ratio of hip heights; `min_bone_fraction`:
    bones shorter than this fraction of the figure's height (zero-length helper joints) are ignored
    in the alignment. InputError (at construction) for a scale that is
    not a positive number (a negative one would mirror the root, 0 freeze it) or a fraction below 0."""

    scale: float | None
    min_bone_fraction: float

    def __post_init__(self) -> None:
        require_positive("retarget.scale", self.scale, optional=True)
        require_positive("retarget.min_bone_fraction", self.min_bone_fraction, zero=True)


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """`(joints, 3)` float64 world positions of the rest pose (OFFSETs, no rotation), file units."""
    positions = np.zeros((skeleton.num_joints, 3))
    for joint, parent in enumerate(skeleton.parents):
        positions[joint] = skeleton.offsets[joint] + (positions[parent] if parent >= 0 else 0.0)
    return positions


def rest_points(skeleton: Skeleton) -> np.ndarray:
    """`(joints + end sites, 3)`: every rest joint position, then every End Site's."""
    joints = rest_positions(skeleton)
    sites = [joints[site.parent] + site.offset for site in skeleton.end_sites]
    return np.concatenate([joints, np.reshape(sites, (-1, 3))])


@dataclass(frozen=True)
class _Bone:
    """How mapped target joint `joint` is driven: world rotation of source joint `driver`, then
    `alignment`; with `swing`, the bone to target joint `child` (source `source_child`) is turned
    onto the source bone each frame."""

    joint: int
    source: int
    driver: int
    alignment: np.ndarray
    swing: bool
    child: int
    source_child: int


class Retargeter:
    """`values(source_values (frames, source channels))` -> `(frames, target channels)` float64: the
    motion on `target`, channels in its BVH order (degrees, file units); `retarget(motion)` the same
    as a Motion. `joint_map`: target joint name -> source joint name. `target_name` and `map_name`
    name the target file and the map in messages. InputError (at construction) for a map naming a
    joint either skeleton lacks, none of whose joints the target has, a mapped target joint without
    three rotation channels, or a target root without three position and three rotation channels."""

    def __init__(
        self,
        source: Skeleton,
        target: Skeleton,
        joint_map: Mapping[str, str],
        settings: RetargetSettings,
        target_name: str = "the target",
        map_name: str = "the joint map",
    ) -> None:
        _check_map(source, target, joint_map, target_name, map_name)
        _check_channels(target, joint_map, target_name)
        self.source, self.target, self.settings = source, target, settings
        self.sources = {target.index(t): source.index(s) for t, s in joint_map.items()}
        self.rest_source, self.rest_target = rest_positions(source), rest_positions(target)
        self.bones = self._bones()
        self.anchor = min(self.sources, key=lambda j: (_depth(target, j), j))
        self.root = _root_of(target, self.anchor)
        self.hips = _hips(target, self.sources)
        self.scale = settings.scale if settings.scale is not None else self._hip_height_ratio(target_name)
        self.base = self.rest_target[self.root].copy()
        self.base[1] += self.scale * _floor(rest_points(source)) - _floor(rest_points(target))

    def retarget(self, motion: Motion) -> Motion:
        """`motion` (on the source skeleton) on the target skeleton, at the same frame time."""
        return Motion(skeleton=self.target, frame_time=motion.frame_time, values=self.values(motion.values))

    def values(self, source_values: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
        """See the class; `previous` `(target channels,)`: the output row just before these frames
        (streaming), whose angles the new ones continue without jumps."""
        motion = Motion(self.source, 1.0, np.asarray(source_values, dtype=np.float64))
        positions, rotations = world_transforms(motion)
        world = self._target_world(positions, rotations)
        target = self.target
        parents = np.array(target.parents)
        local = world.copy()
        children = parents >= 0
        local[:, children] = np.swapaxes(world[:, parents[children]], -1, -2) @ world[:, children]
        values = np.zeros((motion.num_frames, target.num_channels))
        by_order: dict[str, list[tuple[int, np.ndarray]]] = {}
        for joint in range(target.num_joints):
            columns, order = target.rotation_columns(joint)
            if len(order) == 3:
                by_order.setdefault(order, []).append((joint, columns))
            columns, axes = target.position_columns(joint)
            values[:, columns] = target.offsets[joint][axes]
        self._fill_rotations(values, local, by_order, previous)
        columns, axes = target.position_columns(self.root)
        root = np.broadcast_to(self.base, (motion.num_frames, 3))
        if self.hips is not None:
            hips = self.sources[self.hips]
            root = root + self.scale * (positions[:, hips] - self.rest_source[hips])
        values[:, columns] = root[:, axes]
        return values

    def _fill_rotations(
        self,
        values: np.ndarray,
        local: np.ndarray,
        by_order: dict[str, list[tuple[int, np.ndarray]]],
        previous: np.ndarray | None,
    ) -> None:
        """Write the Euler angles of the `local` rotations `(frames, joints, 3, 3)` into `values`,
        continuous along the frames (and after `previous`, a row of earlier output, when given)."""
        for order, group in by_order.items():
            joints = [joint for joint, _ in group]
            columns = np.stack([c for _, c in group])
            angles = matrix_to_euler(local[:, joints], order)
            if previous is not None:
                angles = continuous_euler(np.concatenate([previous[columns][None], angles]))[1:]
            else:
                angles = continuous_euler(angles)
            values[:, columns] = angles

    def _target_world(self, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        """`(frames, target joints, 3, 3)`: each target joint's world rotation."""
        frames = positions.shape[0]
        world = np.empty((frames, self.target.num_joints, 3, 3))
        bones = {bone.joint: bone for bone in self.bones}
        for joint, parent in enumerate(self.target.parents):
            bone = bones.get(joint)
            if bone is None:
                world[:, joint] = np.eye(3) if parent < 0 else world[:, parent]
                continue
            world[:, joint] = rotations[:, bone.driver] @ bone.alignment
            if bone.swing:
                rest = self.rest_target[bone.child] - self.rest_target[joint]
                now = world[:, joint] @ rest
                wanted = positions[:, bone.source_child] - positions[:, bone.source]
                world[:, joint] = shortest_rotation(now, wanted) @ world[:, joint]
        return world

    def _bones(self) -> list[_Bone]:
        """The `_Bone` of every mapped target joint, parents first."""
        pairs = {joint: self._bone_vectors(joint) for joint in self.sources}
        full = {}  # the joints whose bones fix their whole rotation
        for joint, found in pairs.items():
            if len(found) > 1:
                rotation = best_rotation(
                    np.array([a for _, a, _ in found]), np.array([b for _, _, b in found])
                )
                if rotation is not None:
                    full[joint] = rotation
        alignments: dict[int, np.ndarray] = {}
        bones = []
        for joint in sorted(self.sources):
            source = self.sources[joint]
            above = alignments.get(_mapped_ancestor(self.target, joint, self.sources), np.eye(3))
            if joint in full or not pairs[joint]:
                bones.append(_Bone(joint, source, source, full.get(joint, above), False, -1, -1))
            else:
                child, a, b = pairs[joint][0]
                reference = self._full_below(child, pairs, full)
                reference = above if reference is None else reference
                alignment = shortest_rotation(reference @ a, b) @ reference
                driver = self.source.parents[self.sources[child]]
                bones.append(_Bone(joint, source, driver, alignment, True, child, self.sources[child]))
            alignments[joint] = bones[-1].alignment
        return bones

    def _bone_vectors(self, joint: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """`(child, target rest vector, source rest vector)` of each bone from mapped target `joint`
        to the next mapped joint down a branch, both long enough (`min_bone_fraction`)."""
        fraction = self.settings.min_bone_fraction
        shortest = fraction * _height(rest_points(self.target))
        shortest_source = fraction * _height(rest_points(self.source))
        found = []
        for child in _mapped_below(self.target, joint, self.sources):
            a, b = self.rest_target[child] - self.rest_target[joint], self._source_vector(joint, child)
            if b is not None and np.linalg.norm(a) > shortest and np.linalg.norm(b) > shortest_source:
                found.append((child, a, b))
        return found

    def _full_below(
        self,
        joint: int,
        pairs: dict[int, list[tuple[int, np.ndarray, np.ndarray]]],
        full: dict[int, np.ndarray],
    ) -> np.ndarray | None:
        """The alignment of the first joint down the chain from `joint` (itself included) whose bones
        fix its whole rotation (a wrist below an elbow), None when the chain ends or branches first:
        the twist of a chain of single bones is taken from there."""
        while joint not in full:
            if len(pairs[joint]) != 1:
                return None
            joint = pairs[joint][0][0]
        return full[joint]

    def _source_vector(self, joint: int, below: int) -> np.ndarray | None:
        """The source's rest vector from the source of target `joint` to that of target joint `below`,
        or None when that source joint does not lie below the other in the source's hierarchy."""
        top, bottom = self.sources[joint], self.sources[below]
        if top not in _ancestors(self.source, bottom):
            return None
        return self.rest_source[bottom] - self.rest_source[top]

    def _hip_height_ratio(self, target_name: str) -> float:
        """The target's hip height over the source's, each above its skeleton's lowest rest point: of
        the hips (`_hips`; else, a map without them, logged, the anchor: the shallowest mapped joint),
        or of the first mapped joint below them above that point in both skeletons (a root on the
        floor: GENEA's body_world); for a target without legs (its hips its lowest point), the ratio
        of the heights above the hips (logged). InputError naming the skeleton where none is found."""
        top = self.hips
        if top is None:
            top = self.anchor
            log.info(
                "%s: the joint map leaves the hips out; the root stays at rest, its scale is the ratio "
                "of %s's heights",
                target_name,
                self.target.names[top],
            )
        target_y, source_y = rest_points(self.target)[:, 1], rest_points(self.source)[:, 1]
        hips_y, source_hips_y = self.rest_target[top][1], self.rest_source[self.sources[top]][1]
        above = (target_y.max() - hips_y, source_y.max() - source_hips_y)
        if hips_y <= target_y.min() and source_hips_y > source_y.min() and min(above) > 0:
            name = self.target.names[top]
            log.info(
                "%s: no legs below %s; the scale is the ratio of the heights above it", target_name, name
            )
            return float(above[0] / above[1])
        candidates = [top, *(j for j in _mapped_descendants(self.target, top, self.sources))]
        for joint in sorted(candidates, key=lambda j: (_depth(self.target, j), j)):
            target_height = self.rest_target[joint][1] - target_y.min()
            source_height = self.rest_source[self.sources[joint]][1] - source_y.min()
            if target_height > 0 and source_height > 0:
                return float(target_height / source_height)
        failing = [f"{target_name} (joint {self.target.names[top]!r})"] if hips_y <= target_y.min() else []
        if source_hips_y <= source_y.min():
            failing.append(f"the motion's skeleton (joint {self.source.names[self.sources[top]]!r})")
        raise InputError(
            f"{' and '.join(failing)}: cannot compare hip heights (no mapped joint from there down is above "
            "the lowest joint of its skeleton); map one or set retarget.scale=FACTOR"
        )


def _check_map(
    source: Skeleton, target: Skeleton, joint_map: Mapping[str, str], target_name: str, map_name: str
) -> None:
    """InputError for a map that names joints the skeletons lack, or shares no joint with the target."""
    absent_target = [t for t in joint_map if t not in target.names]
    if len(absent_target) == len(joint_map):
        raise InputError(
            f"{target_name}: none of the {len(joint_map)} target joints of {map_name} is in this skeleton "
            f"(the map's: {_shown(list(joint_map))}; the skeleton's: {_shown(list(target.names))}); "
            "pass map=NAME or map=FILE.yaml for this skeleton"
        )
    if absent_target:
        raise InputError(
            f"{map_name}: {len(absent_target)} target joints are not in {target_name} "
            f"({_shown(absent_target)}); remove them from the map"
        )
    absent_source = sorted({s for s in joint_map.values() if s not in source.names})
    if absent_source:
        raise InputError(
            f"{map_name}: {len(absent_source)} source joints are not in the motion's skeleton "
            f"({_shown(absent_source)}; its root {source.names[0]!r}, {source.num_joints} joints)"
        )


def _check_channels(target: Skeleton, joint_map: Mapping[str, str], target_name: str) -> None:
    """InputError for a mapped joint without 3 rotation channels or a root without 3 positions too."""
    root = target.names[0]
    channels = target.channels[0]
    if not set(POSITION_CHANNELS) <= set(channels) or len(target.rotation_columns(0)[1]) != 3:
        raise InputError(
            f"{target_name}: root {root!r} has channels {' '.join(channels) or 'none'}; a target root needs "
            "Xposition Yposition Zposition and three rotation channels to carry the motion"
        )
    lacking = [t for t in joint_map if len(target.rotation_columns(target.index(t))[1]) != 3]
    if lacking:
        raise InputError(
            f"{target_name}: mapped joints without three rotation channels ({_shown(lacking)}); remove them "
            "from the map"
        )


def _shown(names: list[str]) -> str:
    return ", ".join(names[:SHOWN]) + (", ..." if len(names) > SHOWN else "")


def _height(points: np.ndarray) -> float:
    return float(np.ptp(points[:, 1])) or float(np.ptp(points))


def _floor(points: np.ndarray) -> float:
    """A skeleton's floor height: 0, or its lowest rest point where that lies below 0."""
    return min(0.0, float(points[:, 1].min()))


def _hips(skeleton: Skeleton, mapped: Mapping[int, int]) -> int | None:
    """The mapped joint that carries the root translation: the root if mapped, else the one
    shallowest mapped joint whose joints above are all unmapped with a single child; None if none."""
    children = [0] * skeleton.num_joints
    for parent in skeleton.parents:
        if parent >= 0:
            children[parent] += 1
    for joint in sorted(mapped, key=lambda j: (_depth(skeleton, j), j)):
        above = _ancestors(skeleton, joint)
        if all(a not in mapped and children[a] == 1 for a in above):
            return joint
    return None


def _depth(skeleton: Skeleton, joint: int) -> int:
    return len(_ancestors(skeleton, joint))


def _ancestors(skeleton: Skeleton, joint: int) -> list[int]:
    """The joints above `joint`, nearest first."""
    found = []
    while (joint := skeleton.parents[joint]) >= 0:
        found.append(joint)
    return found


def _root_of(skeleton: Skeleton, joint: int) -> int:
    return ([joint] + _ancestors(skeleton, joint))[-1]


def _mapped_ancestor(skeleton: Skeleton, joint: int, mapped: Mapping[int, int]) -> int:
    """The nearest mapped joint above `joint`, -1 if none."""
    return next((a for a in _ancestors(skeleton, joint) if a in mapped), -1)


def _mapped_descendants(skeleton: Skeleton, joint: int, mapped: Mapping[int, int]) -> list[int]:
    """Every mapped joint below `joint`, in file order."""
    return [
        j for j in range(joint + 1, skeleton.num_joints) if joint in _ancestors(skeleton, j) and j in mapped
    ]


def _mapped_below(skeleton: Skeleton, joint: int, mapped: Mapping[int, int]) -> list[int]:
    """The first mapped joint down each branch below `joint`, in file order."""
    return [
        d
        for d in _mapped_descendants(skeleton, joint, mapped)
        if _mapped_ancestor(skeleton, d, mapped) == joint
    ]
