"""How the demo builder writes its motion (`DemoMotion`): on which skeleton and at what frame rate.

The demo motion is made at `FPS` on the demo skeleton (GENEA hierarchy, cm); `DemoMotion` can put
it on the 75-joint ZEGGS/BEAT-named skeleton (`gesture.synthetic.zeggs`) and resample it
(`gesture.motion.resample`), so that data like BEAT's (120 fps) and ZEGGS's (60 fps) can be tried
without the real files.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path

from gesture.errors import InputError
from gesture.motion import Motion, write_bvh
from gesture.motion.resample import resample_motion
from gesture.synthetic.zeggs import on_zeggs_skeleton

FPS = 30
"""The frame rate the demo motion is made at."""
FRAME_TIME = 0.0333333
"""Seconds per frame as the GENEA BVH files write it."""
MOTION_SKELETONS = ("genea", "zeggs")
"""The skeletons the demo motion can be written on: the demo's GENEA-named one, or the 75-joint
ZEGGS-named one (`gesture.synthetic.zeggs`)."""


@dataclass(frozen=True)
class DemoMotion:
    """How the demo motion is written: on which skeleton (`MOTION_SKELETONS`) and at what frame
    rate (resampled from the demo's `FPS`). The defaults are the demo's, whose datasets' manifests
    do not name them."""

    skeleton: str = "genea"
    fps: float = FPS

    def __post_init__(self) -> None:
        if self.skeleton not in MOTION_SKELETONS:
            raise InputError(
                f"demo dataset: motion_skeleton={self.skeleton!r} is not one of {', '.join(MOTION_SKELETONS)}"
            )
        if isinstance(self.fps, bool) or not isinstance(self.fps, numbers.Real) or not self.fps > 0:
            raise InputError(f"demo dataset: motion_fps must be a positive number, got {self.fps!r}")

    def write(self, motion: Motion, path: Path) -> None:
        """Write the demo `motion` (demo skeleton, `FPS`) as a BVH on this skeleton at this rate."""
        if self.skeleton == "zeggs":
            motion = on_zeggs_skeleton(motion)
        if self.fps != FPS:
            motion = resample_motion(motion, self.fps)
        write_bvh(motion, path)


DEMO_MOTION = DemoMotion()
"""The demo's own: its skeleton at `FPS`."""
