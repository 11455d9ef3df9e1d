"""What the retargeting tests measure: the demo's motion to retarget, and how far a result's bones
and palms are from the source's, by forward kinematics."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from gesture.motion import Motion, joint_positions
from gesture.motion.retarget import rest_positions
from gesture.motion.skeleton import Skeleton
from gesture.synthetic.dataset import write_demo_recording
from gesture.synthetic.layouts import LAYOUTS
from gesture.synthetic.skeleton import demo_skeleton

ZEGGS_SAMPLE = Path("zeggs_unifiedgesture") / "067_Speech_2_x_1_0.bvh"
EXTRA_TURN_DEG = 25.0
"""Peak of the smooth extra rotation added to every rotation channel of the demo motion, so that
every joint (fingers, legs, twists too) moves about every axis."""


def demo_motion(folder: Path, seconds: float, seed: int = 0) -> Motion:
    """The demo's natural motion for `seconds` of its speech (written under `folder`, read back),
    with a smooth random turn of up to EXTRA_TURN_DEG added to every rotation channel."""
    from gesture.motion import read_bvh

    paths = {
        "audio": Path("wav/take.wav"),
        "motion": Path("bvh/take.bvh"),
        "transcript": Path("tsv/take.tsv"),
    }
    for path in paths.values():
        (folder / path).parent.mkdir(parents=True, exist_ok=True)
    write_demo_recording(
        folder, paths, seconds, np.random.default_rng(seed), demo_skeleton(), LAYOUTS["genea2022"]
    )
    motion = read_bvh(folder / paths["motion"])
    rng = np.random.default_rng(seed + 1)
    skeleton = motion.skeleton
    for joint in range(1, skeleton.num_joints):
        columns, _ = skeleton.rotation_columns(joint)
        noise = gaussian_filter1d(rng.standard_normal((motion.num_frames, len(columns))), 8.0, axis=0)
        motion.values[:, columns] += EXTRA_TURN_DEG * noise / np.abs(noise).max()
    return motion


def bone_pairs(target: Skeleton, joint_map: Mapping[str, str]) -> list[tuple[str, str, bool]]:
    """(target joint, a mapped joint next below it, whether it is the only one) for every bone
    between mapped target joints of non-zero rest length: a chain bone (arm, finger, spine), or one
    of the bones out of a joint with several (hips to legs, chest to shoulders, wrist to fingers)."""
    rest = rest_positions(target)
    parents = target.parents

    def mapped_parent(joint: int) -> int:
        while (joint := parents[joint]) >= 0 and target.names[joint] not in joint_map:
            pass
        return joint

    below: dict[int, list[int]] = {}
    for joint, name in enumerate(target.names):
        if name in joint_map and (top := mapped_parent(joint)) >= 0:
            below.setdefault(top, []).append(joint)
    return [
        (target.names[top], target.names[kid], len(kids) == 1)
        for top, kids in below.items()
        for kid in kids
        if np.linalg.norm(rest[kid] - rest[top]) > 0
    ]


def bone_angles(
    source: Motion, result: Motion, joint_map: Mapping[str, str]
) -> dict[str, tuple[np.ndarray, bool]]:
    """Per bone of `bone_pairs`: `(frames,)` degrees between its world direction in `result` and the
    matching source bone's in `source`, and whether it is a chain bone."""
    found = {}
    for top, child, chain in bone_pairs(result.skeleton, joint_map):
        ours = joint_positions(result, joints=[top, child])
        theirs = joint_positions(source, joints=[joint_map[top], joint_map[child]])
        found[f"{top}->{child}"] = angle_between(ours[:, 1] - ours[:, 0], theirs[:, 1] - theirs[:, 0]), chain
    return found


def palm_normal(motion: Motion, wrist: str, index: str, pinky: str) -> np.ndarray:
    """`(frames, 3)` unit normals of the palm: wrist->index base cross wrist->pinky base."""
    positions = joint_positions(motion, joints=[wrist, index, pinky])
    normal = np.cross(positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0])
    return normal / np.linalg.norm(normal, axis=-1, keepdims=True)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`(...)` degrees between the `(..., 3)` vectors `a` and `b`."""
    cosine = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
