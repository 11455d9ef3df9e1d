"""Retargeting the demo's motion onto the real ZEGGS skeleton and variants of it, measured by forward
kinematics of the written files: bone directions, palm normals, root translation, a round trip; and
the bad input of `python -m gesture.retarget`."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf
from scipy.spatial.transform import Rotation

from gesture.character.maps import MAPS_DIR
from gesture.config import CONF_DIR
from gesture.motion import Motion, joint_positions, read_bvh, write_bvh
from gesture.motion.kinematics import world_transforms
from gesture.motion.retarget import Retargeter, RetargetSettings, rest_points, rest_positions
from gesture.motion.rotations import TAIT_BRYAN_ORDERS
from gesture.motion.skeleton import Skeleton
from gesture.retarget import main
from tests.retarget_checks import ZEGGS_SAMPLE, angle_between, bone_angles, demo_motion, palm_normal

MEAN_BOUND_DEG = 2.0
"""Mean angle between a mapped bone's world direction in the source and in the result (issue 30)."""
WORST_BOUND_DEG = 10.0
"""Largest such angle, any bone, any frame."""
RIGID_BOUND_DEG = 1.0
"""A palm's normal in the result keeps, within this at every frame, the angle it makes with the
source's when the source's rest pose is retargeted (the hands differ: ZEGGS's fingers spread wider),
so the hand is not turned about its own axis (the "flipped hands" of retargeting); so does each bone
out of a joint with several (hips to legs are 29 degrees apart in the two rest poses, which no
rotation of the hips can change)."""
BRANCHING_BONES = (
    *(f"Hips->{j}" for j in ("LeftUpLeg", "RightUpLeg", "Spine")),
    *(f"{{chest}}->{j}" for j in ("LeftShoulder", "Neck", "RightShoulder")),
    *(
        f"{s}Hand->{s}Hand{f}1"
        for s in ("Left", "Right")
        for f in ("Index", "Middle", "Pinky", "Ring", "Thumb")
    ),
)
"""The bones out of a joint with several mapped bones (ZEGGS names; `{chest}`: Spine3, Mixamo's
Spine2). Issue 30's bound (2 degrees mean,
10 worst) holds for the chain bones only: these keep, within RIGID_BOUND_DEG, the angle they make
with the source's in the retargeted rest pose, and that angle is how the two rest poses differ there
(Hips->UpLeg 29 degrees, the fingers' bases 1 to 6): one rotation of the hips cannot point the spine
and both legs where GENEA's point when their angles differ. Counting these bones too, the mean is
2.08 degrees (docs/character.md, known limits)."""
PALM_BOUND_DEG = 15.0
"""The palm's normal in the retargeted rest pose against the source's: the two hands differ (ZEGGS's
fingers spread wider, its hand tilts), about 11 degrees here; a flipped or quarter-turned hand is
far beyond."""
TWIST_BOUND_DEG = 15.0
"""An upper arm's and a forearm's turn about their own length against the source's (its twist
joints), referred to each skeleton's rest palm normal, whose difference (about 11 degrees) it holds."""
A_POSE_DEG = 45.0
PALM_TURN_DEG = 90.0
"""The A-pose variant's hands turn this far about the forearm at rest: a retargeting that took the
hands' twist from the arms above, not from the fingers, would turn them by as much."""
SECONDS = 8.0


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    """A BVH of the demo's motion (every joint turning, see `demo_motion`) on the GENEA skeleton."""
    folder = tmp_path_factory.mktemp("generated")
    path = folder / "generated.bvh"
    write_bvh(demo_motion(folder / "demo", SECONDS), path)
    return path


@pytest.fixture(scope="module")
def zeggs(shared_data) -> Skeleton:
    return read_bvh(shared_data / ZEGGS_SAMPLE).skeleton


def skeleton_file(skeleton: Skeleton, path: Path) -> Path:
    """`skeleton` as a BVH file with no frames (what a user exports from their character)."""
    write_bvh(Motion(skeleton, 1 / 30, np.zeros((0, skeleton.num_channels))), path)
    return path


def retarget(run_main, motion: Path, target: Path, output: Path, *settings: str) -> Motion:
    run_main(main, f"motion={motion}", f"target={target}", f"output={output}", *settings)
    return read_bvh(output)


def preset(name: str) -> dict[str, str]:
    return yaml.safe_load((MAPS_DIR / f"{name}.yaml").read_text())["joints"]


def at_rest(motion: Motion) -> Motion:
    """One frame of `motion`'s skeleton in its rest pose (no rotation, position channels at the OFFSETs)."""
    skeleton = motion.skeleton
    values = np.zeros((1, skeleton.num_channels))
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        values[0, columns] = skeleton.offsets[joint][axes]
    return Motion(skeleton, 1.0, values)


def retargeted_rest(source: Motion, result: Motion, joint_map: dict[str, str]) -> Motion:
    """The source's rest pose retargeted as `result` was."""
    settings = RetargetSettings(**OmegaConf.load(CONF_DIR / "common" / "retarget.yaml"))
    return Retargeter(source.skeleton, result.skeleton, joint_map, settings).retarget(at_rest(source))


def assert_follows(
    source: Motion, result: Motion, joint_map: dict[str, str], left: str, right: str, chest: str = "Spine3"
) -> None:
    """The bounds on chain bones (MEAN_BOUND_DEG, WORST_BOUND_DEG), the BRANCHING_BONES (their rest
    offset kept within RIGID_BOUND_DEG), and palms (`left`/`right` + Hand, HandIndex1, HandPinky1)."""
    angles = bone_angles(source, result, joint_map)
    prefix = left.removesuffix("Left")
    bones = (bone.format(chest=chest) for bone in BRANCHING_BONES)
    branching = {"->".join(prefix + j for j in bone.split("->")) for bone in bones}
    assert {name for name, (_, chain) in angles.items() if not chain} == branching
    result_at_rest = retargeted_rest(source, result, joint_map)
    rest = bone_angles(at_rest(source), result_at_rest, joint_map)
    chains = {name: found for name, (found, chain) in angles.items() if chain}
    assert len(chains) > 30  # spine, neck, arms, every finger joint, legs
    every = np.concatenate(list(chains.values()))
    assert every.mean() < MEAN_BOUND_DEG, sorted((v.mean(), k) for k, v in chains.items())[-3:]
    assert every.max() < WORST_BOUND_DEG, sorted((v.max(), k) for k, v in chains.items())[-3:]
    for name, (found, chain) in angles.items():
        if not chain:
            assert np.abs(found - rest[name][0]).max() < RIGID_BOUND_DEG, (name, rest[name][0], found.max())
    for side, ours in (("l", left), ("r", right)):
        theirs = (f"b_{side}_wrist", f"b_{side}_index1", f"b_{side}_pinky1")
        joints = (f"{ours}Hand", f"{ours}HandIndex1", f"{ours}HandPinky1")
        resting = angle_between(palm_normal(at_rest(source), *theirs), palm_normal(result_at_rest, *joints))
        assert resting < PALM_BOUND_DEG, (side, resting)
        moving = angle_between(palm_normal(source, *theirs), palm_normal(result, *joints))
        assert np.abs(moving - resting).max() < RIGID_BOUND_DEG, (side, resting, moving.min(), moving.max())
        for bone, twist in ((("Arm", "ForeArm"), "arm_twist"), (("ForeArm", "Hand"), "wrist_twist")):
            found = twist_angles(
                source, result, [f"{ours}{j}" for j in bone], f"b_{side}_{twist}", theirs, joints
            )
            assert found.max() < TWIST_BOUND_DEG, (side, bone, found.mean(), found.max())


def twist_angles(
    source: Motion, result: Motion, bone: list[str], carrier: str, source_palm: tuple, palm: tuple
) -> np.ndarray:
    """`(frames,)` degrees between the turns about their own length of the target `bone` (its joint
    and the next) and of the source segment whose last joint is `carrier` (a GENEA twist joint): each
    skeleton's rest palm normal (`source_palm`, `palm`: wrist, index base, pinky base), carried by
    that joint's world rotation and seen across the source bone. The rest correction is the test's
    own (the palm), not the retargeting's (the fingers' spread)."""
    source_rotations = world_transforms(source)[1][:, source.skeleton.index(carrier)]
    result_rotations = world_transforms(result)[1][:, result.skeleton.index(bone[0])]
    source_normal = palm_normal(at_rest(source), *source_palm)[0]
    result_normal = palm_normal(at_rest(result), *palm)[0]
    ends = joint_positions(result, joints=bone)
    along = ends[:, 1] - ends[:, 0]
    along /= np.linalg.norm(along, axis=-1, keepdims=True)

    def across(vectors: np.ndarray) -> np.ndarray:
        return vectors - np.sum(vectors * along, axis=-1, keepdims=True) * along

    return angle_between(across(source_rotations @ source_normal), across(result_rotations @ result_normal))


def test_onto_the_zeggs_skeleton(run_main, generated, zeggs, shared_data, tmp_path) -> None:
    source = read_bvh(generated)
    result = retarget(run_main, generated, shared_data / ZEGGS_SAMPLE, tmp_path / "on_zeggs.bvh")
    assert result.skeleton.names == zeggs.names and result.num_frames == source.num_frames
    joint_map = preset("genea_to_zeggs")
    assert_follows(source, result, joint_map, "Left", "Right")
    unmapped = [j for j, name in enumerate(zeggs.names) if name not in joint_map]
    assert unmapped and not np.any(
        result.values[:, [c for j in unmapped for c in zeggs.rotation_columns(j)[0]]]
    )
    # The demo's hips do not move (test_onto_mixamo_names_in_metres moves them): the root stays at rest.
    assert np.allclose(result.values[:, :3], zeggs.offsets[0], atol=1e-5)


def a_pose(skeleton: Skeleton, degrees: float, palm_degrees: float) -> Skeleton:
    """`skeleton` with each arm (everything below LeftArm / RightArm) turned down by `degrees` about
    the shoulder, each hand (its fingers) turned by `palm_degrees` about the forearm (palms forward
    instead of down), and every joint's rotation channels in another order (cycling through the six)."""
    offsets = skeleton.offsets.copy()
    for side, sign in (("Left", -1.0), ("Right", 1.0)):
        arm, hand = skeleton.index(f"{side}Arm"), skeleton.index(f"{side}Hand")
        below = [j for j in range(skeleton.num_joints) if arm in _ancestors(skeleton, j)]
        offsets[below] = Rotation.from_rotvec([0, 0, np.radians(sign * degrees)]).apply(offsets[below])
        fingers = [j for j in range(skeleton.num_joints) if hand in _ancestors(skeleton, j)]
        forearm = offsets[hand] / np.linalg.norm(offsets[hand])
        offsets[fingers] = Rotation.from_rotvec(forearm * np.radians(palm_degrees)).apply(offsets[fingers])
    channels = tuple(
        tuple(c for c in joint if c.endswith("position")) + tuple(f"{a}rotation" for a in order)
        for joint, order in zip(
            skeleton.channels, np.resize(TAIT_BRYAN_ORDERS, skeleton.num_joints), strict=True
        )
    )
    return replace(skeleton, offsets=offsets, channels=channels)


def _ancestors(skeleton: Skeleton, joint: int) -> list[int]:
    found = []
    while (joint := skeleton.parents[joint]) >= 0:
        found.append(joint)
    return found


def test_onto_an_a_pose_with_palms_forward_and_other_channel_orders(
    run_main, generated, zeggs, tmp_path
) -> None:
    skeleton = a_pose(zeggs, A_POSE_DEG, PALM_TURN_DEG)
    rest = rest_positions(skeleton)
    arm = rest[skeleton.index("LeftForeArm")] - rest[skeleton.index("LeftArm")]
    assert np.isclose(np.degrees(np.arctan2(-arm[1], arm[0])), A_POSE_DEG)
    target = skeleton_file(skeleton, tmp_path / "a_pose.bvh")
    result = retarget(run_main, generated, target, tmp_path / "on_a_pose.bvh")
    assert len({result.skeleton.rotation_columns(j)[1] for j in range(result.skeleton.num_joints)}) == 6
    assert_follows(read_bvh(generated), result, preset("genea_to_zeggs"), "Left", "Right")


def test_onto_a_skeleton_facing_another_way(run_main, generated, zeggs, tmp_path) -> None:
    """Every OFFSET turned 90 degrees about Y (the figure faces +X, its arms lie along Z): the result
    follows the source's world directions, so it turns to face where the source faces."""
    turned = replace(zeggs, offsets=Rotation.from_rotvec([0, np.pi / 2, 0]).apply(zeggs.offsets))
    target = skeleton_file(turned, tmp_path / "turned.bvh")
    result = retarget(run_main, generated, target, tmp_path / "on_turned.bvh")
    assert_follows(read_bvh(generated), result, preset("genea_to_zeggs"), "Left", "Right")


def test_onto_mixamo_names_in_metres(run_main, generated, zeggs, tmp_path) -> None:
    """A Mixamo-named rig (`mixamorig:` names) in metres: `map=auto` picks the Mixamo preset, and
    the root translation is scaled by the hip heights, which turns cm into m."""
    skeleton = replace(zeggs, names=tuple(f"mixamorig:{n}" for n in zeggs.names), offsets=zeggs.offsets / 100)
    target = skeleton_file(skeleton, tmp_path / "mixamo.bvh")
    source = read_bvh(generated)
    source.values[:, :3] += np.linspace(0, 50, source.num_frames)[:, None]  # walks 50 cm along each axis
    moving = tmp_path / "moving.bvh"
    write_bvh(source, moving)
    result = retarget(run_main, moving, target, tmp_path / "on_mixamo.bvh")
    joint_map = preset("genea_to_mixamo")
    assert_follows(source, result, joint_map, "mixamorig:Left", "mixamorig:Right", chest="Spine2")
    source_hips = rest_positions(source.skeleton)[source.skeleton.index("b_root"), 1]  # demo feet at y = 0
    ratio = (zeggs.offsets[0, 1] / 100 - rest_positions(skeleton)[:, 1].min()) / source_hips
    walked = result.values[-1, :3] - result.values[0, :3]
    assert np.allclose(walked, 50 * ratio, rtol=1e-4), (walked, ratio)


def test_round_trip_onto_its_own_skeleton(run_main, generated, tmp_path) -> None:
    source = read_bvh(generated)
    target = skeleton_file(source.skeleton, tmp_path / "own.bvh")
    result = retarget(run_main, generated, target, tmp_path / "own_again.bvh")
    assert result.skeleton.names == source.skeleton.names
    assert np.abs(result.values - source.values).max() < 1e-5  # the BVH's 6 decimals


def test_bad_input_is_one_line(run_main, generated, zeggs, tmp_path, capsys) -> None:
    """Each case of docs/bad_input.md's retargeting table: one `error:` line naming the file, exit 2."""
    zeggs_file = skeleton_file(zeggs, tmp_path / "zeggs.bvh")  # its skeleton: quicker to read than the take
    unrelated = skeleton_file(
        replace(zeggs, names=tuple(f"bone{j}" for j in range(zeggs.num_joints))), tmp_path / "u.bvh"
    )
    wrong_map = tmp_path / "wrong.yaml"
    wrong_map.write_text("joints:\n  Hips: b_root\n  Elbow: b_l_forearm\n")
    root_layout = replace(zeggs, channels=(("Zrotation", "Yrotation", "Xrotation"), *zeggs.channels[1:]))
    no_positions = skeleton_file(root_layout, tmp_path / "root.bvh")
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    not_yaml = tmp_path / "not_yaml.yaml"
    not_yaml.write_text("joints: [Hips: b_root\n")
    cases = [
        ([f"target={zeggs_file}", f"map={not_yaml}"], not_yaml, "not YAML"),
        ([f"target={zeggs_file}", f"motion={zeggs_file}"], zeggs_file, "the motion has no frames"),
        ([f"target={unrelated}", "map=genea_to_zeggs"], unrelated, "none of the .* target joints"),
        ([f"target={unrelated}"], unrelated, "no joint map fits"),
        ([f"target={zeggs_file}", f"map={wrong_map}"], "Elbow", "not in"),
        ([f"target={zeggs_file}", "map=no_such_preset"], "no_such_preset", "no such preset"),
        ([f"target={no_positions}"], no_positions, "a target root needs Xposition"),
        ([f"target={zeggs_file}", "format=fbx"], "format=fbx", "choose bvh, glb"),
        ([f"target={zeggs_file}", f"output={a_file}/out.bvh"], a_file, "a file is in the way"),
    ]
    for settings, named, problem in cases:
        output = [] if settings[-1].startswith("output=") else [f"output={tmp_path}/x.bvh"]
        with pytest.raises(SystemExit) as stopped:
            run_main(main, f"motion={generated}", *settings, *output)  # a later motion= wins
        assert stopped.value.code == 2, settings
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), lines
        assert str(named) in lines[0] and re.search(problem, lines[0]), lines[0]


def test_a_map_without_the_hips_leaves_the_root_at_rest(run_main, generated, zeggs, tmp_path) -> None:
    """An arms-only map: the root does not follow the shoulder (which moves with the spine)."""
    arms = tmp_path / "arms.yaml"
    sides = {"Left": "l", "Right": "r"}
    joints = {f"{s}{j}": f"b_{c}_{g}" for s, c in sides.items() for j, g in ARM_JOINTS.items()}
    arms.write_text(yaml.safe_dump({"joints": joints}))
    target = skeleton_file(zeggs, tmp_path / "zeggs.bvh")
    source = read_bvh(generated)
    source.values[:, :3] += np.linspace(0, 50, source.num_frames)[:, None]
    moving = tmp_path / "moving.bvh"
    write_bvh(source, moving)
    result = retarget(run_main, moving, target, tmp_path / "arms_on.bvh", f"map={arms}")
    assert np.allclose(result.values[:, :3], zeggs.offsets[0], atol=1e-5)


ARM_JOINTS = {"Arm": "arm", "ForeArm": "forearm", "Hand": "wrist"}


def test_a_root_offset_of_zero_stands_on_the_floor(run_main, generated, zeggs, tmp_path) -> None:
    """A CMU-style target (ROOT OFFSET 0 0 0, its feet below the origin at rest): the result's lowest
    rest point lands on the source's floor (y = 0), not 87 cm below it."""
    flat = zeggs.offsets.copy()
    flat[0] = 0.0
    target = skeleton_file(replace(zeggs, offsets=flat), tmp_path / "zero_root.bvh")
    result = retarget(run_main, generated, target, tmp_path / "on_zero_root.bvh")
    hips_height = zeggs.offsets[0, 1] - rest_positions(zeggs)[:, 1].min()
    assert np.allclose(result.values[:, 1], hips_height, atol=1e-5)
    assert np.allclose(result.values[:, [0, 2]], 0.0, atol=1e-5)


def without(skeleton: Skeleton, names: tuple[str, ...]) -> Skeleton:
    """`skeleton` without the joints `names` and everything below them (an upper-body rig)."""
    gone = {skeleton.index(n) for n in names}
    gone |= {j for j in range(skeleton.num_joints) if gone & set(_ancestors(skeleton, j))}
    kept = [j for j in range(skeleton.num_joints) if j not in gone]
    new = {old: i for i, old in enumerate(kept)}
    return Skeleton(
        names=tuple(skeleton.names[j] for j in kept),
        parents=tuple(new.get(skeleton.parents[j], -1) for j in kept),
        offsets=skeleton.offsets[kept],
        channels=tuple(skeleton.channels[j] for j in kept),
        end_sites=tuple(replace(s, parent=new[s.parent]) for s in skeleton.end_sites if s.parent in new),
    )


def test_auto_takes_the_preset_that_overlaps_most(run_main, generated, zeggs, tmp_path, capsys) -> None:
    """An upper-body ZEGGS rig (no legs) without pinkies: `map=auto` takes genea_to_zeggs without the
    joints the rig lacks (logged); with no legs below the hips the root's scale is the ratio of the
    heights above them (1 here: the same skeleton), not that of a joint above the hips."""
    rig = without(zeggs, ("LeftUpLeg", "RightUpLeg", "LeftHandPinky1", "RightHandPinky1"))
    target = skeleton_file(rig, tmp_path / "upper.bvh")
    source = read_bvh(generated)
    source.values[:, :3] += np.linspace(0, 50, source.num_frames)[:, None]
    moving = tmp_path / "moving.bvh"
    write_bvh(source, moving)
    result = retarget(run_main, moving, target, tmp_path / "on_upper.bvh")
    logged = "".join(capsys.readouterr())
    assert "map genea_to_zeggs without" in logged and "no legs below Hips" in logged, logged
    joint_map = {t: s for t, s in preset("genea_to_zeggs").items() if t in rig.names}
    angles = bone_angles(source, result, joint_map)
    chains = np.concatenate([found for found, chain in angles.values() if chain])
    assert chains.mean() < MEAN_BOUND_DEG
    rest = rest_points(source.skeleton)
    ratio = (rest_points(rig)[:, 1].max() - rig.offsets[0, 1]) / (
        rest[:, 1].max() - rest_positions(source.skeleton)[source.skeleton.index("b_root"), 1]
    )
    walked = result.values[-1, :3] - result.values[0, :3]
    assert np.allclose(walked, 50 * ratio, rtol=1e-4), (walked, ratio)


def map_file_error(run_main, generated: Path, zeggs: Skeleton, tmp_path: Path, capsys, text: str) -> str:
    """The one error line of retargeting onto ZEGGS with the map file holding `text` (exit 2)."""
    path = tmp_path / "map.yaml"
    path.write_text(text)
    target = skeleton_file(zeggs, tmp_path / "zeggs.bvh")
    with pytest.raises(SystemExit) as stopped:
        run_main(main, f"motion={generated}", f"target={target}", f"map={path}", f"output={tmp_path}/x.bvh")
    assert stopped.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    return line


def test_a_map_naming_a_joint_twice_is_refused(run_main, generated, zeggs, tmp_path, capsys) -> None:
    text = "joints:\n  Hips: b_root\n  LeftArm: b_l_arm\n  LeftArm: b_r_arm\n"
    line = map_file_error(run_main, generated, zeggs, tmp_path, capsys, text)
    assert str(tmp_path / "map.yaml") in line and "'LeftArm' is given twice (line 4)" in line, line


def test_a_format_given_twice_writes_one_file(run_main, generated, zeggs, tmp_path, capsys) -> None:
    target = skeleton_file(zeggs, tmp_path / "zeggs.bvh")
    retarget(run_main, generated, target, tmp_path / "twice.bvh", "format=[bvh,bvh]")
    assert capsys.readouterr().out.startswith(f"wrote {tmp_path / 'twice.bvh'}: ")


def test_hip_heights_that_fail_on_the_source_name_only_the_source(
    run_main, generated, zeggs, tmp_path, capsys
) -> None:
    """`Hips: body_world`: GENEA's world node lies on its floor, the ZEGGS hips do not."""
    line = map_file_error(run_main, generated, zeggs, tmp_path, capsys, "joints:\n  Hips: body_world\n")
    assert line.startswith("error: the motion's skeleton (joint 'body_world'): cannot compare hip heights"), (
        line
    )
