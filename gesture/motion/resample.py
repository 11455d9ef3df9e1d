"""Motion at any frame rate -> motion at the pipeline's rate, rotation-correctly.

`resample_motion(motion, fps, source_fps)` samples the motion at times `k / fps` (k = 0, 1, ...,
up to the last source frame): each output frame lies between two source frames at fraction w, and

- position channels are interpolated linearly;
- a joint with three rotation channels is interpolated on the sphere: slerp between the two
  frames' rotations (R0 exp(w log(R0^T R1)), the shortest arc), written back as Euler angles in the
  joint's own channel order, the triple of that rotation nearest the channels' linear interpolation
  (so the file's own branch of angles is kept);
- a joint with one or two rotation channels (no full rotation to slerp) has each angle interpolated
  along its shorter arc (the difference wrapped into [-180, 180) first).

Downsampling does not low-pass filter first. Gesture motion has almost no energy above a few Hz,
far below the 15 Hz Nyquist rate of 30 fps, so there is little to alias; a filter would smooth the
sharp beats that gesture metrics (jerk, acceleration) measure and would make a 120 -> 30 fps
resample differ from taking every 4th frame, which is what the data's own publishers (GENEA, the
BEAT/ZEGGS loaders) do.

A BVH Frame Time is often written with 4 to 7 decimals (0.008333 for 120 fps): `file_fps` reads
it as the nearest whole rate when within `FRAME_TIME_TOLERANCE`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from gesture.motion.skeleton import Motion

FRAME_TIME_TOLERANCE = 1e-3
"""Relative difference of a Frame Time from 1 / (a whole fps) that counts as that fps (rounding of
the written value: 0.033333 and 0.0333 both mean 30 fps); 29.97 fps (1.001e-3 from 30) stays 29.97."""

_FRAME_TOLERANCE = 1e-9
"""Float rounding of a position in source frames (3 * 4.0 may give 11.999999999999998): within this
many frames of a source frame, an output frame is that source frame."""


def file_fps(frame_time: float) -> float:
    """The frame rate a BVH Frame Time (seconds) means: the nearest whole number of frames per
    second when `1 / frame_time` is within `FRAME_TIME_TOLERANCE` of it, else `1 / frame_time`."""
    fps = 1.0 / frame_time
    whole = round(fps)
    return float(whole) if whole > 0 and abs(fps / whole - 1.0) <= FRAME_TIME_TOLERANCE else fps


def same_rate(fps: float, other: float) -> bool:
    """Whether two frame rates are equal within `FRAME_TIME_TOLERANCE` (no resampling needed)."""
    return abs(fps / other - 1.0) <= FRAME_TIME_TOLERANCE


def resample_motion(motion: Motion, fps: float, source_fps: float | None = None) -> Motion:
    """`motion` resampled to `fps` (frame time `1 / fps`), read as `source_fps` frames per second
    (None: `file_fps(motion.frame_time)`); see the module docstring for how each channel is
    interpolated. Output frame k is at time k / fps; the last one is at or before the last source
    frame. ValueError for non-positive rates or a motion without frames."""
    source_fps = file_fps(motion.frame_time) if source_fps is None else float(source_fps)
    if fps <= 0 or source_fps <= 0:
        raise ValueError(f"frame rates must be positive, got fps={fps}, source_fps={source_fps}")
    if motion.num_frames == 0:
        raise ValueError("cannot resample a motion without frames")
    values = np.asarray(motion.values, dtype=np.float64)
    frames = int(np.floor((motion.num_frames - 1) * fps / source_fps + _FRAME_TOLERANCE)) + 1
    where = np.arange(frames) * (source_fps / fps)  # in source frames: 0, 4, 8, ... for 120 -> 30
    lower = np.minimum(np.floor(where + _FRAME_TOLERANCE).astype(np.int64), motion.num_frames - 1)
    upper = np.minimum(lower + 1, motion.num_frames - 1)
    weight = np.clip(where - lower, 0.0, 1.0)
    weight[weight < _FRAME_TOLERANCE] = 0.0
    result = values[lower] + weight[:, None] * (values[upper] - values[lower])
    skeleton = motion.skeleton
    for joint in range(skeleton.num_joints):
        columns, order = skeleton.rotation_columns(joint)
        if len(order) == 3:
            near = result[:, columns]
            result[:, columns] = _slerp_euler(values[:, columns], order, lower, upper, weight, near)
        elif len(order):
            step = (values[upper][:, columns] - values[lower][:, columns] + 180.0) % 360.0 - 180.0
            result[:, columns] = values[lower][:, columns] + weight[:, None] * step
    return Motion(skeleton=skeleton, frame_time=1.0 / fps, values=result)


def _slerp_euler(
    angles: np.ndarray, order: str, lower: np.ndarray, upper: np.ndarray, weight: np.ndarray, near: np.ndarray
) -> np.ndarray:
    """`(frames_out, 3)` degrees in `order`: the slerp at `weight` between the rotations of the
    `(frames_in, 3)` Euler `angles` at frames `lower` and `upper`, each frame written as the Euler
    triple of that rotation nearest to `near` (the channels' linear interpolation, which keeps the
    file's own branch of angles: a BVH may say 190 for -170). Frames with weight 0 are the source
    frame's angles exactly."""
    start = Rotation.from_euler(order, angles[lower], degrees=True)
    end = Rotation.from_euler(order, angles[upper], degrees=True)
    step = (start.inv() * end).as_rotvec()
    between = (start * Rotation.from_rotvec(weight[:, None] * step)).as_euler(order, degrees=True)
    twin = between + np.array([180.0, 0.0, 180.0])
    twin[:, 1] = 180.0 - between[:, 1]
    candidates = [c + 360.0 * np.round((near - c) / 360.0) for c in (between, twin)]
    distances = [np.sum((c - near) ** 2, axis=1) for c in candidates]
    result = np.where((distances[1] < distances[0])[:, None], candidates[1], candidates[0])
    exact = weight == 0.0
    result[exact] = angles[lower[exact]]
    return result
