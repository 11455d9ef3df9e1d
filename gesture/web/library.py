"""The motions a viewer page shows: BVH files found from the command line's `input`, each with its
speech (a WAV beside it or in a sibling `wav/` folder), and their joint positions by our forward
kinematics, in the form the page draws (docs/viewer.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.errors import InputError
from gesture.motion import joint_positions, read_bvh

AUDIO_SUFFIXES = (".wav",)
"""The speech files looked for beside a BVH (same stem) or in a sibling `wav/` folder."""


@dataclass(frozen=True)
class Figure:
    """One motion on the page: its label (file name) and folder, its BVH and speech file (None:
    silent), frames per second, each joint's parent index (-1 for a root) and name, and
    `positions`, `(frames, joints, 3)` float32 world positions in file units."""

    label: str
    folder: str
    bvh: Path
    audio: Path | None
    fps: float
    parents: tuple[int, ...]
    names: tuple[str, ...]
    positions: np.ndarray

    def summary(self) -> dict:
        """The page's description of this figure (JSON-ready; `positions` travel apart, as bytes)."""
        return {
            "label": self.label, "folder": self.folder, "fps": self.fps, "frames": int(self.positions.shape[0]),
            "parents": list(self.parents), "names": list(self.names), "audio": self.audio is not None,
        }  # fmt: skip


def bvh_files(inputs: Sequence[str], max_figures: int) -> list[Path]:
    """The BVH files of `inputs` (each a `.bvh` file or a folder whose `.bvh` files count, sorted by
    name), in order. InputError for a missing path, a file that is not `.bvh`, a folder without
    BVH files, none at all, or more than `max_figures` (the page shows at most that many)."""
    found: list[Path] = []
    for given in inputs:
        path = Path(given)
        if path.is_dir():
            inside = sorted(p for p in path.iterdir() if p.suffix.lower() == ".bvh" and p.is_file())
            if not inside:
                raise InputError(f"{path}: no .bvh files in this folder")
            found.extend(inside)
        elif path.is_file():
            if path.suffix.lower() != ".bvh":
                raise InputError(f"{path}: not a .bvh file")
            found.append(path)
        else:
            raise InputError(f"{path}: no such file or folder")
    if not found:
        raise InputError("input: no BVH files given (input=FILE_OR_FOLDER or input=[a,b])")
    if len(found) > max_figures:
        raise InputError(
            f"input: {len(found)} BVH files, the page shows at most {max_figures} (max_figures); "
            f"first {found[0]}"
        )
    return found


def speech_beside(bvh: Path) -> Path | None:
    """The speech of `bvh`: `NAME.wav` beside it, else in a `wav/` folder beside its folder; None
    when neither exists (the figure plays silent)."""
    for folder in (bvh.parent, bvh.parent.parent / "wav"):
        for suffix in AUDIO_SUFFIXES:
            candidate = folder / (bvh.stem + suffix)
            if candidate.is_file():
                return candidate
    return None


def load_figure(bvh: Path) -> Figure:
    """`bvh` read and put through forward kinematics (`gesture.motion.joint_positions`, convention
    "fk"); InputError (BVHError) naming the file when it cannot be read or holds no frames."""
    motion = read_bvh(bvh)
    if motion.num_frames == 0:
        raise InputError(f"{bvh}: the BVH holds no frames")
    return Figure(
        label=bvh.name,
        folder=bvh.parent.name,
        bvh=bvh,
        audio=speech_beside(bvh),
        fps=motion.fps,
        parents=tuple(motion.skeleton.parents),
        names=tuple(motion.skeleton.names),
        positions=joint_positions(motion).astype(np.float32),
    )


def load_figures(inputs: Sequence[str], max_figures: int) -> list[Figure]:
    """Every BVH of `inputs` (`bvh_files`) as a `Figure`."""
    return [load_figure(path) for path in bvh_files(inputs, max_figures)]
