"""Forward kinematics: against bvhio on real files, by hand on a tiny chain, and the GENEA doubled bones."""

from __future__ import annotations

from pathlib import Path

import bvhio
import numpy as np
import pytest

from gesture.motion import Motion, joint_positions, parse_bvh, read_bvh

REAL_FILES = ["zeggs_unifiedgesture/067_Speech_2_x_1_0.bvh", "pymo_demo/AV_8Walk_Meredith_HVHA_Rep1.bvh"]


def _bvhio_positions(path: Path) -> tuple[list[str], np.ndarray]:
    """bvhio's joint names and world positions (frames, joints, 3), every frame."""
    root = bvhio.readAsHierarchy(str(path))
    joints = [joint for joint, _, _ in root.layout()]
    positions = np.empty((root.getKeyframeRange()[1] + 1, len(joints), 3))
    for frame in range(positions.shape[0]):
        root.loadPose(frame, recursive=True)
        positions[frame] = [tuple(joint.PositionWorld) for joint in joints]
    return [joint.Name for joint in joints], positions


@pytest.fixture(scope="module")
def bvhio_reference(shared_data: Path) -> dict[str, tuple[list[str], np.ndarray]]:
    """bvhio's positions for each real file, computed once (bvhio takes seconds per file)."""
    return {name: _bvhio_positions(shared_data / name) for name in REAL_FILES}


@pytest.mark.parametrize("name", REAL_FILES)
def test_fk_matches_bvhio_on_every_frame_and_joint(shared_data: Path, bvhio_reference, name: str) -> None:
    motion = read_bvh(shared_data / name)
    names, expected = bvhio_reference[name]
    assert list(motion.joint_names) == names
    positions = joint_positions(motion)
    assert positions.shape == expected.shape == (motion.num_frames, motion.skeleton.num_joints, 3)
    np.testing.assert_allclose(positions, expected, rtol=0, atol=1e-3)


CHAIN = """HIERARCHY
ROOT hips
{
\tOFFSET 100 100 100
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT arm
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\t\tJOINT hand
\t\t{
\t\t\tOFFSET 0 0 5
\t\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 1 0 0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.1
1 2 3 0 0 0 0 10 0 0 0 0 0 0 0
1 2 3 90 0 0 0 10 0 0 90 0 0 0 0
"""


def test_fk_by_hand_on_a_small_chain() -> None:
    motion = parse_bvh(CHAIN)
    positions = joint_positions(motion)
    # Frame 0, rest: the root's channels replace its OFFSET; the arm sits 10 up, the hand 5 forward.
    np.testing.assert_allclose(positions[0], [[1, 2, 3], [1, 12, 3], [1, 12, 8]], atol=1e-12)
    # Frame 1: the root turns 90 degrees about Z (y -> -x), then the arm 90 degrees about X (z -> -y).
    np.testing.assert_allclose(positions[1], [[1, 2, 3], [-9, 2, 3], [-4, 2, 3]], atol=1e-12)
    official = joint_positions(motion, convention="genea_official")
    # Organisers' convention: the arm's translation is OFFSET + channels = (0, 20, 0); the hand has no
    # position channels, so it keeps its OFFSET.
    np.testing.assert_allclose(official[1], [[1, 2, 3], [-19, 2, 3], [-14, 2, 3]], atol=1e-12)


def test_a_named_subset_comes_back_in_the_given_order() -> None:
    motion = parse_bvh(CHAIN)
    every = joint_positions(motion)
    np.testing.assert_array_equal(joint_positions(motion, joints=["hand", "hips"]), every[:, [2, 0]])
    assert joint_positions(motion, joints=[]).shape == (2, 0, 3)


def test_bad_convention_or_joint_is_a_value_error() -> None:
    motion = parse_bvh(CHAIN)
    with pytest.raises(ValueError, match="unknown convention 'pymo'.*fk, genea_official"):
        joint_positions(motion, convention="pymo")
    with pytest.raises(ValueError, match=r"1 of 2 joints are not in this skeleton \(head; root"):
        joint_positions(motion, joints=["hips", "head"])
    many = [f"joint_{k}" for k in range(40)]
    with pytest.raises(
        ValueError, match=r"40 of 40 joints .*\(joint_0, joint_1, joint_2, joint_3, joint_4, \.\.\.; root"
    ) as error:
        joint_positions(motion, joints=many)
    assert "joint_5" not in str(error.value)


def _genea_style_motion(shared_data: Path, frames: int = 20) -> Motion:
    """Random rotations on the real GENEA hierarchy, non-root position channels equal to the OFFSETs."""
    hierarchy = read_bvh(shared_data / "genea2022_skeleton/genea2022_hierarchy_reconstructed.bvh.txt")
    skeleton = hierarchy.skeleton
    rng = np.random.default_rng(7)
    values = np.empty((frames, skeleton.num_channels))
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        values[:, columns] = (
            skeleton.offsets[joint, axes] if skeleton.parents[joint] >= 0 else rng.normal(0, 50, (frames, 3))
        )
        values[:, skeleton.rotation_columns(joint)[0]] = rng.uniform(-60, 60, (frames, 3))
    return Motion(skeleton, hierarchy.frame_time, values)


def test_genea_official_doubles_every_bone(shared_data: Path) -> None:
    motion = _genea_style_motion(shared_data)
    parents = np.array(motion.skeleton.parents)
    child = np.flatnonzero(parents >= 0)
    true_positions = joint_positions(motion, convention="fk")
    official = joint_positions(motion, convention="genea_official")
    true_bones = true_positions[:, child] - true_positions[:, parents[child]]
    np.testing.assert_allclose(official[:, child] - official[:, parents[child]], 2 * true_bones, atol=1e-9)
    np.testing.assert_allclose(official[:, 0], true_positions[:, 0])
    # The true bones have the OFFSET lengths.
    lengths = np.linalg.norm(true_bones, axis=-1)
    np.testing.assert_allclose(
        lengths, np.broadcast_to(np.linalg.norm(motion.skeleton.offsets[child], axis=-1), lengths.shape)
    )
