"""The two containers every other module passes around: a BVH skeleton and a motion on it."""

from __future__ import annotations

import functools
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from gesture.errors import InputError

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
MISSING_SHOWN = 5
"""How many absent joints an error message names (the count says how many there are)."""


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

    @functools.cached_property
    def channel_starts(self) -> np.ndarray:
        """(joints,) int: column of each joint's first channel in `Motion.values` (computed once)."""
        counts = np.array([len(c) for c in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)

    def position_columns(self, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """Where joint `joint`'s position channels sit: `(columns, axes)`, two `(k,)` int arrays of
        the same length k <= 3, `columns` into `Motion.values` in file order, `axes` 0/1/2 for x/y/z."""
        start = int(self.channel_starts[joint])
        found = [
            (start + i, POSITION_CHANNELS.index(c))
            for i, c in enumerate(self.channels[joint])
            if c in POSITION_CHANNELS
        ]
        columns = np.array([col for col, _ in found], dtype=np.int64)
        axes = np.array([axis for _, axis in found], dtype=np.int64)
        return columns, axes

    def rotation_columns(self, joint: int) -> tuple[np.ndarray, str]:
        """Where joint `joint`'s rotation channels sit: `(columns, order)`, `columns` a `(k,)` int array
        into `Motion.values` in file order and `order` their axes in the same order, e.g. "ZXY"
        (intrinsic Euler angles in degrees, applied in that order); k <= 3."""
        start = int(self.channel_starts[joint])
        found = [(start + i, c[0]) for i, c in enumerate(self.channels[joint]) if c in ROTATION_CHANNELS]
        return np.array([col for col, _ in found], dtype=np.int64), "".join(axis for _, axis in found)

    def indices(self, names: Sequence[str]) -> list[int]:
        """Indices of the joints called `names`, in that order; an InputError (a ValueError) naming
        the absent joints (the first `MISSING_SHOWN` of them and how many in all) or every repeated one."""
        missing = [name for name in names if name not in self.names]
        if missing:
            shown = ", ".join(missing[:MISSING_SHOWN]) + (", ..." if len(missing) > MISSING_SHOWN else "")
            raise InputError(
                f"{len(missing)} of {len(names)} joints are not in this skeleton ({shown}; root "
                f"{self.names[0]!r}, {self.num_joints} joints); the motion and the joint list must belong "
                "to the same skeleton"
            )
        repeated = sorted(name for name, count in Counter(names).items() if count > 1)
        if repeated:
            raise InputError(f"joints {repeated} are listed more than once")
        return [self.names.index(name) for name in names]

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
