"""The 672-d pose features: layout, BVH -> features -> BVH round trips on real skeletons, and errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesture.motion import (
    GENEA_56,
    Motion,
    Skeleton,
    from_pose_features,
    joint_positions,
    parse_bvh,
    read_bvh,
    to_pose_features,
    write_bvh,
)

GENEA_HIERARCHY = "genea2022_skeleton/genea2022_hierarchy_reconstructed.bvh.txt"
ZEGGS = "zeggs_unifiedgesture/067_Speech_2_x_1_0.bvh"


def _smooth(rng: np.random.Generator, t: np.ndarray, amplitude: float) -> np.ndarray:
    """(frames, 3) sums of two random sinusoids per column."""
    frequency = rng.uniform(0.1, 1.2, (2, 3))
    phase = rng.uniform(0, 2 * np.pi, (2, 3))
    weight = rng.uniform(0.3, 1.0, (2, 3)) * amplitude / 2
    return np.sum(weight * np.sin(2 * np.pi * frequency * t[:, None, None] + phase), axis=1)


def _column(skeleton: Skeleton, joint: str, channel: str) -> int:
    index = skeleton.index(joint)
    return int(skeleton.channel_starts[index]) + skeleton.channels[index].index(channel)


def _genea_motion(shared_data: Path, frames: int = 240) -> Motion:
    """Smooth random ZXY motion on the real GENEA skeleton.

    The 56 selected joints move (some through X = +-90 and Z or Y across +-180), the others hold a
    random pose, non-root position channels equal the OFFSETs, the root translation moves.
    """
    skeleton = read_bvh(shared_data / GENEA_HIERARCHY).skeleton
    rng = np.random.default_rng(11)
    t = np.arange(frames) / 30.0
    selected = set(skeleton.indices(GENEA_56))
    values = np.empty((frames, skeleton.num_channels))
    for joint in range(skeleton.num_joints):
        position, axes = skeleton.position_columns(joint)
        rotation = skeleton.rotation_columns(joint)[0]
        values[:, position] = skeleton.offsets[joint, axes]
        values[:, rotation] = _smooth(rng, t, 70.0) if joint in selected else rng.uniform(-60, 60, 3)
    values[:, _column(skeleton, "b_l_arm", "Xrotation")] = 89.9 * np.sin(2 * np.pi * 0.4 * t)
    values[:, _column(skeleton, "b_r_forearm", "Xrotation")] = 120.0 * np.sin(2 * np.pi * 0.3 * t)
    values[:, _column(skeleton, "b_spine1", "Zrotation")] = 175.0 + 20.0 * np.sin(2 * np.pi * 0.5 * t)
    values[:, _column(skeleton, "b_spine1", "Yrotation")] = -178.0 - 15.0 * np.sin(2 * np.pi * 0.7 * t)
    values[:, skeleton.position_columns(0)[0]] = _smooth(rng, t, 80.0) + [0.0, 0.0, 30.0]
    return Motion(skeleton, 1 / 30, values)


def test_genea_bvh_to_672_and_back_keeps_every_joint_position(shared_data: Path, tmp_path: Path) -> None:
    original = _genea_motion(shared_data)
    write_bvh(original, tmp_path / "original.bvh")
    motion = read_bvh(tmp_path / "original.bvh")
    features = to_pose_features(motion)
    assert features.shape == (240, 672) and features.dtype == np.float32
    rebuilt = from_pose_features(features, template=motion)
    assert rebuilt.skeleton is motion.skeleton and rebuilt.frame_time == motion.frame_time
    assert rebuilt.values.shape == motion.values.shape == (240, 83 * 6)
    expected = joint_positions(motion)
    assert expected.shape[1] == 83
    np.testing.assert_allclose(joint_positions(rebuilt), expected, rtol=0, atol=1e-3)
    write_bvh(rebuilt, tmp_path / "rebuilt.bvh", precision=6)
    assert np.abs(read_bvh(tmp_path / "rebuilt.bvh").values - rebuilt.values).max() <= 5e-7


def test_rebuilt_angles_are_continuous_and_equal_the_originals_up_to_whole_turns(shared_data: Path) -> None:
    motion = _genea_motion(shared_data)
    rebuilt = from_pose_features(to_pose_features(motion), template=motion)
    skeleton = motion.skeleton
    columns = np.concatenate([skeleton.rotation_columns(j)[0] for j in skeleton.indices(GENEA_56)])
    steps = np.abs(np.diff(rebuilt.values[:, columns], axis=0)).max(axis=0)
    assert np.all(steps <= np.abs(np.diff(motion.values[:, columns], axis=0)).max(axis=0) + 0.05)
    turns = (rebuilt.values[:, columns] - motion.values[:, columns]) / 360.0
    np.testing.assert_allclose(turns, np.round(turns[:1]).repeat(len(turns), axis=0), atol=0.05 / 360.0)


def test_unselected_joints_take_the_template_first_frame(shared_data: Path) -> None:
    motion = _genea_motion(shared_data, frames=30)
    template = Motion(
        motion.skeleton,
        motion.frame_time,
        motion.values + np.random.default_rng(0).normal(0, 5, motion.values.shape),
    )
    rebuilt = from_pose_features(to_pose_features(motion), template=template)
    skeleton = motion.skeleton
    others = [j for j in range(skeleton.num_joints) if skeleton.names[j] not in GENEA_56]
    assert len(others) == 83 - 56
    columns = np.concatenate([skeleton.channel_starts[j] + np.arange(6) for j in others])
    np.testing.assert_array_equal(
        rebuilt.values[:, columns], np.repeat(template.values[:1, columns], 30, axis=0)
    )


def test_zeggs_round_trip_with_three_channel_joints_uses_their_offsets(shared_data: Path) -> None:
    motion = read_bvh(shared_data / ZEGGS)
    names = motion.joint_names
    features = to_pose_features(motion, joints=names)
    assert features.shape == (2065, 12 * 75)
    per_joint = features.reshape(2065, 75, 12)
    np.testing.assert_allclose(per_joint[:, 0, :3], motion.values[:, :3], atol=1e-4)
    spine = motion.skeleton.index("Spine")
    np.testing.assert_allclose(
        per_joint[:, spine, :3], np.broadcast_to(motion.skeleton.offsets[spine], (2065, 3)), atol=1e-6
    )
    rebuilt = from_pose_features(features, template=motion, joints=names)
    np.testing.assert_allclose(joint_positions(rebuilt), joint_positions(motion), rtol=0, atol=1e-3)


TWO_JOINTS = """HIERARCHY
ROOT root
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT tip
\t{
\t\tOFFSET 0 4 0
\t\tCHANNELS 2 Zrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 1 0
\t\t}
\t}
}
MOTION
Frames: 1
Frame Time: 0.1
7 8 9 90 0 0 0 0
"""


def test_feature_layout_is_position_then_row_major_matrix() -> None:
    motion = parse_bvh(TWO_JOINTS)
    features = to_pose_features(motion, joints=["root"])
    # Z = 90 degrees maps x to y and y to -x: rows (0 -1 0), (1 0 0), (0 0 1).
    np.testing.assert_allclose(features[0], [7, 8, 9, 0, -1, 0, 1, 0, 0, 0, 0, 1], atol=1e-7)


def test_bad_features_or_joints_are_value_errors(shared_data: Path) -> None:
    motion = parse_bvh(TWO_JOINTS)
    features = to_pose_features(motion, joints=["root"])
    with pytest.raises(ValueError, match=r"shape \(1, 11\) do not fit 1 joints: expected \(frames, 12\)"):
        from_pose_features(features[:, :11], motion, joints=["root"])
    with pytest.raises(ValueError, match=r"shape \(12,\)"):
        from_pose_features(features[0], motion, joints=["root"])
    with pytest.raises(ValueError, match="not finite"):
        from_pose_features(np.full_like(features, np.nan), motion, joints=["root"])
    with pytest.raises(ValueError, match="'tip' has rotation channels ZX"):
        to_pose_features(motion, joints=["root", "tip"])
    with pytest.raises(ValueError, match="no frames"):
        from_pose_features(features, Motion(motion.skeleton, 0.1, motion.values[:0]), joints=["root"])
    zeggs = read_bvh(shared_data / ZEGGS)
    with pytest.raises(ValueError, match=r"joints are not in this skeleton \(body_world, "):
        to_pose_features(zeggs)
    with pytest.raises(ValueError, match="listed more than once"):
        to_pose_features(zeggs, joints=["Hips", "Hips"])
