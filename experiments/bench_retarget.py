"""Benchmark: retarget 10 minutes of motion onto the ZEGGS skeleton and export it as glTF, in seconds
per minute of motion, against a plain BVH write of the same motion measured in the same run.

Run as `python -m experiments.bench_retarget`. The motion is smooth random turns of every joint of
the demo (GENEA) skeleton at 30 fps; the target skeleton is the ZEGGS sample's in ../shared/data
beside the checkout (without it the benchmark is skipped and says so).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf
from scipy.ndimage import gaussian_filter1d

from experiments.targets import BenchReport, Target
from gesture.character.gltf import GltfSettings, motion_to_glb
from gesture.config import CONF_DIR
from gesture.motion import Motion, read_bvh, write_bvh
from gesture.motion.retarget import Retargeter, RetargetSettings
from gesture.synthetic.skeleton import demo_skeleton

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SAMPLE = SHARED_DATA / "zeggs_unifiedgesture" / "067_Speech_2_x_1_0.bvh"
MAP = CONF_DIR / "retarget" / "map" / "genea_to_zeggs.yaml"
MINUTES = 10.0
REPEATS = 3
QUICK = {"minutes": 1.0, "repeats": 1}
"""`main`'s sizes in `make bench-quick`."""
FPS = 30
TURN_DEG = 30.0
SMOOTHING_FRAMES = 8.0
SECONDS_PER_MINUTE_GOAL = 2.0
"""Retarget + GLB export should take at most this many seconds per minute of motion on one core:
a 10-minute take in 20 s, and a stream (30 frames a second) on a small fraction of a core."""


def random_motion(minutes: float, seed: int = 0) -> Motion:
    """`minutes` of smooth random turns (up to TURN_DEG) of every joint of the demo skeleton, 30 fps."""
    skeleton = demo_skeleton()
    frames = round(minutes * 60 * FPS)
    values = np.zeros((frames, skeleton.num_channels))
    rng = np.random.default_rng(seed)
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        values[:, columns] = skeleton.offsets[joint][axes]
        rotations, _ = skeleton.rotation_columns(joint)
        noise = gaussian_filter1d(rng.standard_normal((frames, len(rotations))), SMOOTHING_FRAMES, axis=0)
        values[:, rotations] = TURN_DEG * noise / np.abs(noise).max()
    return Motion(skeleton=skeleton, frame_time=1.0 / FPS, values=values)


def best_time(job, repeats: int) -> float:
    """The best wall time of `repeats` calls of `job()`, seconds."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        job()
        times.append(time.perf_counter() - start)
    return min(times)


def main(minutes: float = MINUTES, repeats: int = REPEATS) -> BenchReport:
    """Time each step (best of `repeats`) on `minutes` of motion; a Markdown table of seconds per
    minute of motion and the ratio to a plain BVH write."""
    if not SAMPLE.is_file():
        return BenchReport(f"bench_retarget: SKIPPED, sample file not found at {SAMPLE} (../shared/data)")
    motion = random_motion(minutes)
    target = read_bvh(SAMPLE).skeleton
    settings = RetargetSettings(**OmegaConf.load(CONF_DIR / "common" / "retarget.yaml"))
    joint_map = OmegaConf.to_container(OmegaConf.load(MAP).joints)
    gltf = GltfSettings(**OmegaConf.load(CONF_DIR / "common" / "gltf.yaml"))
    retargeter = Retargeter(motion.skeleton, target, joint_map, settings)
    moved = retargeter.retarget(motion)
    with tempfile.TemporaryDirectory() as folder:
        bvh_s = best_time(lambda: write_bvh(motion, Path(folder) / "plain.bvh"), repeats)
    retarget_s = best_time(lambda: retargeter.retarget(motion), repeats)
    glb_s = best_time(lambda: motion_to_glb(moved, gltf), repeats)
    per_minute = {name: seconds / minutes for name, seconds in
                  (("retarget", retarget_s), ("GLB export", glb_s), ("retarget + GLB", retarget_s + glb_s),
                   ("plain BVH write (baseline)", bvh_s))}  # fmt: skip
    lines = [
        f"{minutes:g} min of motion ({motion.num_frames} frames, {motion.skeleton.num_joints} joints) onto "
        f"ZEGGS ({target.num_joints} joints, {len(joint_map)} mapped); best of {repeats}; GLB "
        f"{len(motion_to_glb(moved, gltf)) / 1e6:.1f} MB",
        "",
        "| step | s per minute of motion | x plain BVH write |",
        "|---|---|---|",
    ]
    baseline = per_minute["plain BVH write (baseline)"]
    lines += [f"| {name} | {value:.3f} | {value / baseline:.2f} |" for name, value in per_minute.items()]
    target_row = Target(
        "retarget + GLB export, s per minute of motion",
        per_minute["retarget + GLB"],
        SECONDS_PER_MINUTE_GOAL,
        "{:.3f}",
        limit="Euler decomposition (scipy) and the per-joint FK loops, both vectorised over frames",
    )
    return BenchReport("\n".join(lines), [target_row])


if __name__ == "__main__":
    print(main())
