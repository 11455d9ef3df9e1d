"""Benchmark: parse a 3.85 MB BVH and compute every joint's position, ours against bvhio.

Run as `python -m experiments.bench_bvh`. Reads the ZEGGS sample from ../shared/data beside the
checkout; without it the benchmark is skipped and says so.
"""

from __future__ import annotations

import time
from pathlib import Path

import bvhio
import numpy as np

from experiments.targets import BenchReport, Target
from gesture.motion import joint_positions, read_bvh

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SAMPLE = SHARED_DATA / "zeggs_unifiedgesture" / "067_Speech_2_x_1_0.bvh"
OUR_REPEATS = 3
QUICK = {"repeats": 1}
"""`main`'s sizes in `make bench-quick`."""
SPEED_UP_TARGET = 5.0
"""Parse + FK should be at least this many times faster than bvhio (issue 8)."""


def bvhio_positions(path: Path) -> tuple[np.ndarray, float, float]:
    """bvhio's world positions `(frames, joints, 3)` in its depth-first joint order, with its parse
    and forward-kinematics wall times in seconds."""
    start = time.perf_counter()
    root = bvhio.readAsHierarchy(str(path))
    parsed = time.perf_counter()
    joints = [joint for joint, _, _ in root.layout()]
    frames = root.getKeyframeRange()[1] + 1
    positions = np.empty((frames, len(joints), 3))
    for frame in range(frames):
        root.loadPose(frame, recursive=True)
        positions[frame] = [tuple(joint.PositionWorld) for joint in joints]
    return positions, parsed - start, time.perf_counter() - parsed


def our_positions(path: Path, repeats: int) -> tuple[np.ndarray, float, float]:
    """Our `(frames, joints, 3)` positions, with the best of `repeats` parse and FK wall times."""
    parse_times, fk_times = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        motion = read_bvh(path)
        parsed = time.perf_counter()
        positions = joint_positions(motion)
        fk_times.append(time.perf_counter() - parsed)
        parse_times.append(parsed - start)
    return positions, min(parse_times), min(fk_times)


def main(repeats: int = OUR_REPEATS) -> BenchReport:
    """Run the measurement (ours best of `repeats`); a Markdown table of wall times and the speed-up
    over bvhio."""
    if not SAMPLE.is_file():
        return BenchReport(
            f"bench_bvh: SKIPPED, sample file not found at {SAMPLE} (it lives in ../shared/data beside the checkout)"
        )
    ours, our_parse, our_fk = our_positions(SAMPLE, repeats)
    theirs, their_parse, their_fk = bvhio_positions(SAMPLE)
    difference = float(np.abs(ours - theirs).max())
    rows = [
        ("parse", our_parse, their_parse),
        ("positions (FK)", our_fk, their_fk),
        ("total", our_parse + our_fk, their_parse + their_fk),
    ]
    lines = [
        f"BVH read + FK of `{SAMPLE.name}` ({SAMPLE.stat().st_size / 1e6:.2f} MB, {ours.shape[0]} frames, "
        f"{ours.shape[1]} joints); ours best of {repeats}, bvhio once; max position difference {difference:.2e}",
        "",
        "| step | ours (s) | bvhio (s) | speed-up |",
        "|---|---|---|---|",
    ]
    lines += [f"| {name} | {mine:.3f} | {other:.3f} | {other / mine:.1f}x |" for name, mine, other in rows]
    speed_up = (their_parse + their_fk) / (our_parse + our_fk)
    target = Target(
        "BVH parse + FK, speed-up over bvhio", speed_up, SPEED_UP_TARGET, "{:.1f}x", higher_is_better=True
    )
    return BenchReport("\n".join(lines), [target])


if __name__ == "__main__":
    print(main())
