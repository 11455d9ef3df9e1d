"""The two containers every other module passes around: a BVH skeleton and a motion on it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True)
class EndSite:
    """A BVH `End Site`: a named-less leaf that only carries an offset from its parent joint."""

    parent: int
    offset: np.ndarray  # (3,) float64, file units


@dataclass(frozen=True)
class Skeleton:
    """A BVH hierarchy.

    Joints are in file order (depth first, as written); End Sites are kept apart so that
    `names`, `parents`, `offsets` and `channels` index the named joints only.
    `parents[j]` is the index of joint j's parent, -1 for a root; parents always precede children.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (joints, 3) float64, file units
    channels: tuple[tuple[str, ...], ...]  # per joint, channel names in file order
    end_sites: tuple[EndSite, ...] = field(default=())

    @property
    def num_joints(self) -> int:
        return len(self.names)

    @property
    def num_channels(self) -> int:
        return sum(len(c) for c in self.channels)

    @property
    def channel_starts(self) -> np.ndarray:
        """(joints,) int: column of each joint's first channel in `Motion.values`."""
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)

    def index(self, name: str) -> int:
        """Index of the joint called `name`; KeyError naming the joint when absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"joint {name!r} is not in this skeleton ({self.num_joints} joints)") from None


@dataclass
class Motion:
    """A motion on a skeleton: `values` is `(frames, channels)` float64 in BVH channel order
    (positions in file units, rotations in degrees); `frame_time` is seconds per frame."""

    skeleton: Skeleton
    frame_time: float
    values: np.ndarray

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.skeleton.names

    @property
    def num_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time
