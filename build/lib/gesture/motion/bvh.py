"""Read and write BVH files (`parse_bvh`, in `gesture.motion.bvh_parse`, reads the text).

Written files keep offsets and the frame time exact, so a skeleton never drifts over repeated
write/read cycles.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gesture.files import atomic_write_bytes
from gesture.motion.bvh_parse import BVHError, parse_bvh
from gesture.motion.skeleton import EndSite, Motion, Skeleton


def read_bvh(path: str | os.PathLike[str]) -> Motion:
    """Read a BVH file into a `Motion` (`values` `(frames, channels)` float64, file units and degrees)."""
    path = Path(path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise BVHError(f"{path}: not UTF-8 text ({error.reason} at byte {error.start})") from None
    return parse_bvh(text, source=str(path))


def format_bvh(motion: Motion, precision: int = 6) -> str:
    """BVH text of `motion`: motion values with `precision` decimals; offsets and frame time exactly
    (shortest round-trip form), so that the skeleton never drifts over repeated write/read cycles."""
    if not isinstance(precision, int) or precision < 0:
        raise ValueError(f"precision must be a non-negative int of decimals, got {precision!r}")
    skeleton = motion.skeleton
    values = np.asarray(motion.values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skeleton.num_channels:
        raise ValueError(f"motion values of shape {values.shape} do not fit {skeleton.num_channels} channels")
    if not np.all(np.isfinite(values)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
        raise ValueError(
            f"motion values are not finite (first at frame {frame}); a BVH cannot hold NaN or inf"
        )
    if not (np.isfinite(motion.frame_time) and motion.frame_time > 0):
        raise ValueError(f"frame time must be a positive number of seconds, got {motion.frame_time!r}")
    lines = ["HIERARCHY", *_hierarchy_lines(skeleton), "MOTION", f"Frames: {values.shape[0]}"]
    lines.append(f"Frame Time: {_exact(motion.frame_time)}")
    row_format = " ".join([f"%.{precision}f"] * values.shape[1])
    lines.extend(row_format % tuple(row) for row in values.tolist())
    return "\n".join(lines) + "\n"


def write_bvh(motion: Motion, path: str | os.PathLike[str], precision: int = 6) -> None:
    """Write `motion` to `path` atomically (temp file in the same folder, then rename); see `format_bvh`."""
    path = Path(path)
    atomic_write_bytes(path, format_bvh(motion, precision).encode("utf-8"))


def _hierarchy_lines(skeleton: Skeleton) -> list[str]:
    """The HIERARCHY body: joints depth first in file order, each joint's End Sites after its children."""
    children: list[list[int]] = [[] for _ in skeleton.names]
    for joint, parent in enumerate(skeleton.parents):
        if parent >= 0:
            children[parent].append(joint)
    end_sites: list[list[EndSite]] = [[] for _ in skeleton.names]
    for site in skeleton.end_sites:
        end_sites[site.parent].append(site)
    lines: list[str] = []

    def emit(joint: int, depth: int) -> None:
        pad = "\t" * depth
        keyword = "ROOT" if skeleton.parents[joint] < 0 else "JOINT"
        channels = skeleton.channels[joint]
        lines.extend([f"{pad}{keyword} {skeleton.names[joint]}", f"{pad}{{"])
        lines.append(f"{pad}\tOFFSET {_exact_vector(skeleton.offsets[joint])}")
        lines.append(f"{pad}\tCHANNELS {len(channels)}" + "".join(f" {c}" for c in channels))
        for child in children[joint]:
            emit(child, depth + 1)
        for site in end_sites[joint]:
            lines.extend(
                [
                    f"{pad}\tEnd Site",
                    f"{pad}\t{{",
                    f"{pad}\t\tOFFSET {_exact_vector(site.offset)}",
                    f"{pad}\t}}",
                ]
            )
        lines.append(f"{pad}}}")

    for root in (j for j, p in enumerate(skeleton.parents) if p < 0):
        emit(root, 0)
    return lines


def _exact(value: float) -> str:
    """Shortest decimal that reads back as exactly `value`, never in exponent form."""
    return np.format_float_positional(float(value), unique=True, trim="-")


def _exact_vector(vector: np.ndarray) -> str:
    return " ".join(_exact(v) for v in vector)
