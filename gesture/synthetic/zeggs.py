"""The demo motion on a 75-joint skeleton with the ZEGGS (and BEAT) joint names, so that data in
those layouts can be tried without the real files.

The hierarchy has the joint names, parents and channel layout of the ZEGGS BVH files (root Hips with
6 channels, ZYX rotations; every other joint 3 rotation channels); the proportions are the demo
skeleton's own, not the real files' data. Each ZEGGS joint sits where a demo joint (its anchor)
sits, or at its parent when it has none (Neck1 and the "...End" leaves, zero-length bones), and is
turned as its anchor is: its world rotation is its anchor's, so its local rotation is the product
of the demo joints' local rotations between its parent's anchor and its own.
"""

from __future__ import annotations

import numpy as np

from gesture.motion.kinematics import joint_positions, local_rotations
from gesture.motion.rotations import continuous_euler, matrix_to_euler
from gesture.motion.skeleton import EndSite, Motion, Skeleton

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")
ORDER = "ZYX"
TIP = "tip"
"""The anchor of a joint at the demo End Site of its parent's anchor (a finger or toe tip)."""
_FINGERS = ("Thumb", "Index", "Middle", "Ring", "Pinky")
_DEMO_FINGERS = {"Thumb": "thumb", "Index": "index", "Middle": "middle", "Ring": "ring", "Pinky": "pinky"}


def _side(side: str, letter: str) -> list[tuple[str, str, str | None]]:
    """One arm's (joint, parent, demo anchor) rows in ZEGGS file order; `letter` is "r" or "l"."""
    rows = [
        (f"{side}Shoulder", "Spine3", f"b_{letter}_shoulder"),
        (f"{side}Arm", f"{side}Shoulder", f"b_{letter}_arm"),
        (f"{side}ForeArm", f"{side}Arm", f"b_{letter}_forearm"),
        (f"{side}Hand", f"{side}ForeArm", f"b_{letter}_wrist"),
    ]
    for finger in _FINGERS:
        parent = f"{side}Hand"
        for segment in (1, 2, 3, 4):
            name = f"{side}Hand{finger}{segment}"
            anchor = f"b_{letter}_{_DEMO_FINGERS[finger]}{segment}" if segment < 4 else TIP
            rows.append((name, parent, anchor))
            parent = name
    return [*rows, (f"{side}ForeArmEnd", f"{side}Hand", None), (f"{side}ArmEnd", f"{side}ForeArm", None)]


def _leg(side: str, letter: str) -> list[tuple[str, str, str | None]]:
    """One leg's (joint, parent, demo anchor) rows in ZEGGS file order."""
    return [
        (f"{side}UpLeg", "Hips", f"b_{letter}_upleg"),
        (f"{side}Leg", f"{side}UpLeg", f"b_{letter}_leg"),
        (f"{side}Foot", f"{side}Leg", f"b_{letter}_foot"),
        (f"{side}ToeBase", f"{side}Foot", TIP),
        (f"{side}ToeBaseEnd", f"{side}ToeBase", None),
        (f"{side}LegEnd", f"{side}Foot", None),
        (f"{side}UpLegEnd", f"{side}Leg", None),
    ]


ZEGGS_HIERARCHY: tuple[tuple[str, str | None, str | None], ...] = (
    ("Hips", None, "b_root"),
    ("Spine", "Hips", "b_spine0"),
    ("Spine1", "Spine", "b_spine1"),
    ("Spine2", "Spine1", "b_spine2"),
    ("Spine3", "Spine2", "b_spine3"),
    ("Neck", "Spine3", "b_neck0"),
    ("Neck1", "Neck", None),
    ("Head", "Neck1", "b_head"),
    ("HeadEnd", "Head", "b_head_null"),
    *_side("Right", "r"),
    *_side("Left", "l"),
    *_leg("Right", "r"),
    *_leg("Left", "l"),
)
"""(joint, parent, anchor) in BVH file order: the anchor is a demo joint, `TIP`, or None (the joint
sits at its parent)."""
_END_SITE = np.array([0.0, 1.0, 0.0])
"""The offset (cm) of the End Site below each leaf joint."""


def _anchor_positions(demo: Skeleton) -> tuple[list[np.ndarray], list[int]]:
    """Per ZEGGS joint: its T-pose position on the demo skeleton (cm) and the demo joint whose world
    rotation it takes (its own anchor's, else its parent's)."""
    rest = np.zeros((1, demo.num_channels))
    for joint in range(demo.num_joints):
        columns, axes = demo.position_columns(joint)
        rest[0, columns] = demo.offsets[joint][axes]
    world = joint_positions(Motion(skeleton=demo, frame_time=1.0, values=rest))[0]
    tips = {demo.names[site.parent]: site.offset for site in demo.end_sites}
    names = [row[0] for row in ZEGGS_HIERARCHY]
    positions: list[np.ndarray] = []
    turned_by: list[int] = []
    for _, parent, anchor in ZEGGS_HIERARCHY:
        up = names.index(parent) if parent else -1
        if anchor is None:
            positions.append(positions[up])
            turned_by.append(turned_by[up])
        elif anchor == TIP:
            source = turned_by[up]
            positions.append(world[source] + tips[demo.names[source]])
            turned_by.append(source)
        else:
            positions.append(world[demo.index(anchor)])
            turned_by.append(demo.index(anchor))
    return positions, turned_by


def zeggs_skeleton(demo: Skeleton) -> Skeleton:
    """The 75-joint ZEGGS-named skeleton with the proportions of the demo skeleton `demo`."""
    positions, _ = _anchor_positions(demo)
    names = [row[0] for row in ZEGGS_HIERARCHY]
    parents = tuple(names.index(parent) if parent else -1 for _, parent, _ in ZEGGS_HIERARCHY)
    offsets = np.array([positions[j] - (positions[p] if p >= 0 else 0.0) for j, p in enumerate(parents)])
    leaves = [j for j in range(len(names)) if j not in parents]
    return Skeleton(
        names=tuple(names),
        parents=parents,
        offsets=offsets,
        channels=(ROOT_CHANNELS, *[JOINT_CHANNELS] * (len(names) - 1)),
        end_sites=tuple(EndSite(parent=j, offset=_END_SITE.copy()) for j in leaves),
    )


def on_zeggs_skeleton(motion: Motion) -> Motion:
    """`motion` (on the demo skeleton) on `zeggs_skeleton(motion.skeleton)`: every joint turned as
    its anchor is (module docstring), Hips at the demo root's world position; same frame time."""
    demo = motion.skeleton
    target = zeggs_skeleton(demo)
    _, turned_by = _anchor_positions(demo)
    local = local_rotations(motion)
    world = np.empty_like(local)
    for joint, parent in enumerate(demo.parents):
        world[:, joint] = local[:, joint] if parent < 0 else world[:, parent] @ local[:, joint]
    values = np.zeros((motion.num_frames, target.num_channels))
    values[:, :3] = joint_positions(motion, joints=[demo.names[turned_by[0]]])[:, 0]
    for joint, parent in enumerate(target.parents):
        own = world[:, turned_by[joint]]
        relative = own if parent < 0 else np.swapaxes(world[:, turned_by[parent]], -1, -2) @ own
        columns, _ = target.rotation_columns(joint)
        values[:, columns] = continuous_euler(matrix_to_euler(relative, ORDER))
    return Motion(skeleton=target, frame_time=motion.frame_time, values=values)
