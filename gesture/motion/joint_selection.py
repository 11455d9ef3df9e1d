"""What `data.pose_joints` names -> the joint list of the pose features.

The setting is one of: null (the GENEA 2022 baseline's `GENEA_56`), a list of joint names, the
name of a joint set of `gesture.motion.joint_sets.JOINT_SETS` (e.g. `zeggs_upper_body`), or `all`:
every joint of the data's skeleton that has all three rotation channels (the pose features hold a
rotation matrix per joint), in BVH order.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from gesture.errors import InputError
from gesture.motion.joint_sets import GENEA_56, JOINT_SETS
from gesture.motion.skeleton import Skeleton

ALL_JOINTS = "all"
"""The setting that selects every joint with rotation channels of the data's own skeleton."""


def joint_set(name: str) -> tuple[str, ...]:
    """The joint set called `name`; InputError naming the known ones when there is none."""
    if name not in JOINT_SETS:
        raise InputError(
            f"data.pose_joints={name}: no such joint set (known: {', '.join(JOINT_SETS)}; or {ALL_JOINTS}, "
            "every joint of the data's skeleton, or a list of joint names)"
        )
    return JOINT_SETS[name]


def rotating_joints(skeleton: Skeleton) -> tuple[str, ...]:
    """Every joint of `skeleton` with all three rotation channels, in BVH order."""
    return tuple(
        name for joint, name in enumerate(skeleton.names) if len(skeleton.rotation_columns(joint)[1]) == 3
    )


def needs_skeleton(setting: str | Sequence[str] | None) -> bool:
    """Whether the joint list of `setting` depends on the data's skeleton (`all`)."""
    return setting == ALL_JOINTS


def check_pose_joints(setting: str | Sequence[str] | None) -> None:
    """InputError for a `data.pose_joints` setting that names no joint set (the check that needs
    no skeleton, so that a bad name stops a run before anything is read)."""
    if not needs_skeleton(setting):
        pose_joint_names(setting)


def pose_joint_names(
    setting: str | Sequence[str] | None, skeleton: Callable[[], Skeleton] | None = None
) -> tuple[str, ...]:
    """The joint list that `setting` (see the module docstring) selects; `skeleton()` gives the
    data's skeleton, called only for `all` (ValueError when it is then None). InputError for an
    unknown joint-set name."""
    if setting is None:
        return GENEA_56
    if isinstance(setting, str):
        if setting != ALL_JOINTS:
            return joint_set(setting)
        if skeleton is None:
            raise ValueError(f"pose_joints={ALL_JOINTS} needs the data's skeleton")
        return rotating_joints(skeleton())
    return tuple(setting)
