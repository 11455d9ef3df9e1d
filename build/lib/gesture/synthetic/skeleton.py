"""The demo dataset's own GENEA-compatible skeleton: a 175 cm person in a T-pose.

Joint names, hierarchy (each joint's parent, children in file order) and End Sites are those of the
GENEA 2022 BVH files, so that the demo motion goes through exactly the same code as the real data
(83 joints, 6 channels each, root ``body_world``). The proportions are our own: Y up, facing +Z,
the person's left on +X, arms straight along X with palms down, feet on the ground (y = 0), top of
the head at y = 175 cm. Right-side offsets mirror the left side (x negated).
"""

from __future__ import annotations

import numpy as np

from gesture.motion.skeleton import EndSite, Skeleton

DEMO_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
"""Every joint's channels, as in the GENEA files (rotations are intrinsic ZXY Euler degrees)."""

# (joint, parent) in BVH file order (depth first, children in the GENEA files' order).
_HIERARCHY: tuple[tuple[str, str | None], ...] = (
    ("body_world", None),
    ("b_root", "body_world"),
    ("b_spine0", "b_root"),
    ("b_spine1", "b_spine0"),
    ("b_spine2", "b_spine1"),
    ("b_spine3", "b_spine2"),
    ("b_neck0", "b_spine3"),
    ("b_head", "b_neck0"),
    ("b_head_null", "b_head"),
    ("b_l_eye", "b_head"),
    ("b_r_eye", "b_head"),
    ("b_jaw", "b_head"),
    ("b_jaw_null", "b_jaw"),
    ("b_teeth", "b_jaw"),
    ("b_tongue0", "b_jaw"),
    ("b_tongue1", "b_tongue0"),
    ("b_tongue2", "b_tongue1"),
    ("b_tongue3", "b_tongue2"),
    ("b_tongue4", "b_tongue3"),
    ("b_l_tongue4_1", "b_tongue4"),
    ("b_r_tongue4_1", "b_tongue4"),
    ("b_l_tongue3_1", "b_tongue3"),
    ("b_r_tongue3_1", "b_tongue3"),
    ("b_l_tongue2_1", "b_tongue2"),
    ("b_r_tongue2_1", "b_tongue2"),
    ("b_r_tongue1_1", "b_tongue1"),
    ("b_l_tongue1_1", "b_tongue1"),
    ("b_r_shoulder", "b_spine3"),
    ("p_r_scap", "b_r_shoulder"),
    ("b_r_arm", "p_r_scap"),
    ("b_r_arm_twist", "b_r_arm"),
    ("b_r_forearm", "b_r_arm_twist"),
    ("b_r_wrist_twist", "b_r_forearm"),
    ("b_r_wrist", "b_r_wrist_twist"),
    ("b_r_index1", "b_r_wrist"),
    ("b_r_index2", "b_r_index1"),
    ("b_r_index3", "b_r_index2"),
    ("b_r_ring1", "b_r_wrist"),
    ("b_r_ring2", "b_r_ring1"),
    ("b_r_ring3", "b_r_ring2"),
    ("b_r_middle1", "b_r_wrist"),
    ("b_r_middle2", "b_r_middle1"),
    ("b_r_middle3", "b_r_middle2"),
    ("b_r_pinky1", "b_r_wrist"),
    ("b_r_pinky2", "b_r_pinky1"),
    ("b_r_pinky3", "b_r_pinky2"),
    ("b_r_thumb0", "b_r_wrist"),
    ("b_r_thumb1", "b_r_thumb0"),
    ("b_r_thumb2", "b_r_thumb1"),
    ("b_r_thumb3", "b_r_thumb2"),
    ("b_l_shoulder", "b_spine3"),
    ("p_l_delt", "b_l_shoulder"),
    ("p_l_scap", "b_l_shoulder"),
    ("b_l_arm", "p_l_scap"),
    ("b_l_arm_twist", "b_l_arm"),
    ("b_l_forearm", "b_l_arm_twist"),
    ("b_l_wrist_twist", "b_l_forearm"),
    ("b_l_wrist", "b_l_wrist_twist"),
    ("b_l_thumb0", "b_l_wrist"),
    ("b_l_thumb1", "b_l_thumb0"),
    ("b_l_thumb2", "b_l_thumb1"),
    ("b_l_thumb3", "b_l_thumb2"),
    ("b_l_index1", "b_l_wrist"),
    ("b_l_index2", "b_l_index1"),
    ("b_l_index3", "b_l_index2"),
    ("b_l_middle1", "b_l_wrist"),
    ("b_l_middle2", "b_l_middle1"),
    ("b_l_middle3", "b_l_middle2"),
    ("b_l_ring1", "b_l_wrist"),
    ("b_l_ring2", "b_l_ring1"),
    ("b_l_ring3", "b_l_ring2"),
    ("b_l_pinky1", "b_l_wrist"),
    ("b_l_pinky2", "b_l_pinky1"),
    ("b_l_pinky3", "b_l_pinky2"),
    ("p_navel", "b_spine2"),
    ("b_r_upleg", "b_root"),
    ("b_r_leg", "b_r_upleg"),
    ("b_r_foot_twist", "b_r_leg"),
    ("b_r_foot", "b_r_foot_twist"),
    ("b_l_upleg", "b_root"),
    ("b_l_leg", "b_l_upleg"),
    ("b_l_foot_twist", "b_l_leg"),
    ("b_l_foot", "b_l_foot_twist"),
)

# Offsets from the parent joint in cm, for the centre line and the left side; a right joint takes
# its left twin's offset with x negated (`_mirror_name`).
_OFFSETS: dict[str, tuple[float, float, float]] = {
    "body_world": (0.0, 0.0, 0.0),
    "b_root": (0.0, 93.0, 0.0),  # hips
    "b_spine0": (0.0, 3.0, -1.0),
    "b_spine1": (0.0, 10.0, 1.0),
    "b_spine2": (0.0, 10.0, -0.5),
    "b_spine3": (0.0, 16.0, -1.5),  # upper chest, y = 132
    "b_neck0": (0.0, 12.0, 1.5),
    "b_head": (0.0, 7.0, 2.0),  # skull base, y = 151
    "b_head_null": (0.0, 17.0, 1.0),
    "b_l_eye": (3.2, 9.0, 9.0),
    "b_jaw": (0.0, 1.0, 3.0),
    "b_jaw_null": (0.0, -6.0, 7.0),
    "b_teeth": (0.0, -2.0, 7.0),
    "b_tongue0": (0.0, -2.0, 3.0),
    "b_tongue1": (0.0, 0.0, 1.5),
    "b_tongue2": (0.0, 0.3, 1.3),
    "b_tongue3": (0.0, 0.2, 1.1),
    "b_tongue4": (0.0, 0.0, 1.0),
    "b_l_tongue1_1": (0.8, 0.0, 0.0),
    "b_l_tongue2_1": (0.8, 0.0, 0.0),
    "b_l_tongue3_1": (0.7, 0.0, 0.0),
    "b_l_tongue4_1": (0.6, 0.0, 0.0),
    "b_l_shoulder": (2.5, 9.0, 2.0),  # sternoclavicular joint
    "p_l_delt": (13.0, -1.0, 1.0),
    "p_l_scap": (14.0, 2.0, -3.0),
    "b_l_arm": (2.0, -1.0, 1.0),  # shoulder joint, x = 18.5, y = 142
    "b_l_arm_twist": (13.5, 0.0, 0.0),
    "b_l_forearm": (13.5, 0.0, 0.0),  # elbow, upper arm 27 cm
    "b_l_wrist_twist": (12.0, 0.0, 0.0),
    "b_l_wrist": (12.0, 0.0, 0.0),  # forearm 24 cm
    "b_l_thumb0": (1.5, -1.0, 2.0),
    "b_l_thumb1": (3.0, -0.5, 2.0),
    "b_l_thumb2": (3.0, -0.3, 1.0),
    "b_l_thumb3": (2.5, 0.0, 0.5),
    "b_l_index1": (9.5, 0.0, 2.5),
    "b_l_index2": (4.0, 0.0, 0.2),
    "b_l_index3": (2.5, 0.0, 0.0),
    "b_l_middle1": (9.8, 0.0, 0.7),
    "b_l_middle2": (4.5, 0.0, 0.0),
    "b_l_middle3": (2.8, 0.0, 0.0),
    "b_l_ring1": (9.3, 0.0, -1.1),
    "b_l_ring2": (4.2, 0.0, 0.0),
    "b_l_ring3": (2.6, 0.0, 0.0),
    "b_l_pinky1": (8.5, 0.0, -2.8),
    "b_l_pinky2": (3.3, 0.0, 0.0),
    "b_l_pinky3": (2.0, 0.0, 0.0),
    "p_navel": (0.0, -10.0, 12.0),
    "b_l_upleg": (9.0, -5.0, 0.0),  # hip joint, y = 88
    "b_l_leg": (0.0, -43.0, 0.5),  # knee, y = 45
    "b_l_foot_twist": (0.0, -39.0, -1.0),  # ankle, y = 6
    "b_l_foot": (0.0, -2.0, 3.0),
}

# End Site offsets (cm) keyed by the leaf joint that carries them; right ones mirror the left.
_END_SITE_OFFSETS: dict[str, tuple[float, float, float]] = {
    "b_head_null": (0.0, 7.0, 0.0),  # top of the head, y = 175
    "b_l_eye": (0.0, 0.0, 1.5),
    "b_jaw_null": (0.0, -1.0, 1.0),
    "b_teeth": (0.0, 0.0, 1.0),
    "b_l_tongue1_1": (0.5, 0.0, 0.0),
    "b_l_tongue2_1": (0.5, 0.0, 0.0),
    "b_l_tongue3_1": (0.4, 0.0, 0.0),
    "b_l_tongue4_1": (0.4, 0.0, 0.0),
    "p_l_delt": (3.0, 0.0, 0.0),
    "b_l_thumb3": (2.0, 0.0, 0.3),
    "b_l_index3": (2.0, 0.0, 0.0),
    "b_l_middle3": (2.2, 0.0, 0.0),
    "b_l_ring3": (2.0, 0.0, 0.0),
    "b_l_pinky3": (1.8, 0.0, 0.0),
    "p_navel": (0.0, 0.0, 1.0),
    "b_l_foot": (0.0, -4.0, 13.0),  # toe on the ground
}


def demo_skeleton() -> Skeleton:
    """The demo skeleton: 83 joints in GENEA 2022 file order, 27 End Sites, offsets in cm.

    Every joint has the 6 channels of `DEMO_CHANNELS`; a fresh Skeleton (own arrays) per call.
    """
    names = tuple(name for name, _ in _HIERARCHY)
    index = {name: position for position, name in enumerate(names)}
    parents = tuple(-1 if parent is None else index[parent] for _, parent in _HIERARCHY)
    offsets = np.array([_offset(_OFFSETS, name) for name in names], dtype=np.float64)
    end_sites = tuple(
        EndSite(parent=joint, offset=np.array(_offset(_END_SITE_OFFSETS, name), dtype=np.float64))
        for joint, name in enumerate(names)
        if joint not in parents
    )
    return Skeleton(
        names=names,
        parents=parents,
        offsets=offsets,
        channels=tuple(DEMO_CHANNELS for _ in names),
        end_sites=end_sites,
    )


def _mirror_name(name: str) -> str:
    """The left twin of a right-side joint (`b_r_arm` -> `b_l_arm`); other names unchanged."""
    return name.replace("_r_", "_l_", 1)


def _offset(table: dict[str, tuple[float, float, float]], name: str) -> tuple[float, float, float]:
    """Offset of `name` from `table`, mirrored (x negated) when only its left twin is listed."""
    if name in table:
        return table[name]
    x, y, z = table[_mirror_name(name)]
    return (-x, y, z)
