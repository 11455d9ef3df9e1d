"""Motion data: BVH files, forward kinematics, rotations and the paper's 672-d pose features."""

from gesture.motion.bvh import format_bvh, read_bvh, write_bvh
from gesture.motion.bvh_parse import BVHError, parse_bvh
from gesture.motion.joint_sets import GENEA_56
from gesture.motion.kinematics import CONVENTIONS, joint_positions
from gesture.motion.representation import PoseChannels, from_pose_features, to_pose_features
from gesture.motion.skeleton import EndSite, Motion, Skeleton

__all__ = [
    "CONVENTIONS",
    "GENEA_56",
    "BVHError",
    "EndSite",
    "Motion",
    "PoseChannels",
    "Skeleton",
    "format_bvh",
    "from_pose_features",
    "joint_positions",
    "parse_bvh",
    "read_bvh",
    "to_pose_features",
    "write_bvh",
]
