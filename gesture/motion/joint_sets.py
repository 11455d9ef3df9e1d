"""Named joint selections, the one home of every joint list. Their order matters: it defines the
columns of the pose features and of the evaluation positions. The configs name them through
`${gesture.joints:NAME}` (`JOINT_SETS`)."""

from __future__ import annotations

# The GENEA 2022 baseline's 56 joints (DESIGN.md section 2); 56 x 12 = the paper's 672 features.
GENEA_56: tuple[str, ...] = (
    "body_world", "b_root", "b_l_upleg", "b_l_leg", "b_r_upleg", "b_r_leg",
    "b_spine0", "b_spine1", "b_spine2", "b_spine3",
    "b_l_shoulder", "b_l_arm", "b_l_arm_twist", "b_l_forearm", "b_l_wrist_twist", "b_l_wrist",
    "b_l_pinky1", "b_l_pinky2", "b_l_pinky3", "b_l_ring1", "b_l_ring2", "b_l_ring3",
    "b_l_middle1", "b_l_middle2", "b_l_middle3", "b_l_index1", "b_l_index2", "b_l_index3",
    "b_l_thumb0", "b_l_thumb1", "b_l_thumb2", "b_l_thumb3",
    "b_r_shoulder", "b_r_arm", "b_r_arm_twist", "b_r_forearm", "b_r_wrist_twist", "b_r_wrist",
    "b_r_thumb0", "b_r_thumb1", "b_r_thumb2", "b_r_thumb3",
    "b_r_pinky1", "b_r_pinky2", "b_r_pinky3", "b_r_middle1", "b_r_middle2", "b_r_middle3",
    "b_r_ring1", "b_r_ring2", "b_r_ring3", "b_r_index1", "b_r_index2", "b_r_index3",
    "b_neck0", "b_head",
)  # fmt: skip

# The legs, last in the full-body evaluation list.
_GENEA22_LEGS: tuple[str, ...] = ("b_r_upleg", "b_r_leg", "b_l_upleg", "b_l_leg")

# GENEA 2022 evaluation joints, full-body tier: 58 joints in BVH order, the list of the organisers'
# genea_numerical_evaluations bvh2npy.py (x y z of each make the 174 columns of their .npy files).
GENEA22_FULL_BODY: tuple[str, ...] = (
    "body_world", "b_root", "b_spine0", "b_spine1", "b_spine2", "b_spine3", "b_neck0", "b_head",
    "b_r_shoulder", "p_r_scap", "b_r_arm", "b_r_arm_twist", "b_r_forearm", "b_r_wrist_twist", "b_r_wrist",
    "b_r_index1", "b_r_index2", "b_r_index3", "b_r_ring1", "b_r_ring2", "b_r_ring3",
    "b_r_middle1", "b_r_middle2", "b_r_middle3", "b_r_pinky1", "b_r_pinky2", "b_r_pinky3",
    "b_r_thumb0", "b_r_thumb1", "b_r_thumb2", "b_r_thumb3",
    "b_l_shoulder", "p_l_scap", "b_l_arm", "b_l_arm_twist", "b_l_forearm", "b_l_wrist_twist", "b_l_wrist",
    "b_l_thumb0", "b_l_thumb1", "b_l_thumb2", "b_l_thumb3", "b_l_index1", "b_l_index2", "b_l_index3",
    "b_l_middle1", "b_l_middle2", "b_l_middle3", "b_l_ring1", "b_l_ring2", "b_l_ring3",
    "b_l_pinky1", "b_l_pinky2", "b_l_pinky3",
    *_GENEA22_LEGS,
)  # fmt: skip

# Upper-body tier: the full-body list without the legs (54 joints, 162 columns).
GENEA22_UPPER_BODY: tuple[str, ...] = tuple(j for j in GENEA22_FULL_BODY if j not in _GENEA22_LEGS)

# The ZEGGS skeleton (BEAT v0.2 uses the same 75 joint names): every joint but the 11 leaf "...End"
# joints, which only carry a bone's end (64 joints, BVH order). Its root Hips has 6 channels (ZYX
# rotation), every other joint 3.
_ZEGGS_HAND: tuple[str, ...] = tuple(
    f"Hand{finger}{k}" for finger in ("Thumb", "Index", "Middle", "Ring", "Pinky") for k in (1, 2, 3, 4)
)
_ZEGGS_LEGS: tuple[str, ...] = tuple(
    f"{side}{part}" for side in ("Right", "Left") for part in ("UpLeg", "Leg", "Foot", "ToeBase")
)
ZEGGS_FULL_BODY: tuple[str, ...] = (
    "Hips", "Spine", "Spine1", "Spine2", "Spine3", "Neck", "Neck1", "Head",
    *(f"{side}{part}" for side in ("Right", "Left") for part in (
        "Shoulder", "Arm", "ForeArm", "Hand", *_ZEGGS_HAND)),
    *_ZEGGS_LEGS,
)  # fmt: skip

# Upper-body tier: the full-body list without the legs (56 joints).
ZEGGS_UPPER_BODY: tuple[str, ...] = tuple(j for j in ZEGGS_FULL_BODY if j not in _ZEGGS_LEGS)

JOINT_SETS: dict[str, tuple[str, ...]] = {
    "genea_56": GENEA_56,
    "genea22_full_body": GENEA22_FULL_BODY,
    "genea22_upper_body": GENEA22_UPPER_BODY,
    "zeggs_full_body": ZEGGS_FULL_BODY,
    "zeggs_upper_body": ZEGGS_UPPER_BODY,
}
