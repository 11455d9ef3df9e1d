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
"""The speech files looked for beside a BVH (same stem, the suffix in any case) or in a sibling
`wav/` folder."""


@dataclass(frozen=True)
class Figure:
    """One motion on the page: its label (the shortest tail of its path that tells it from the
    page's other figures, `labels_of`) and folder, its BVH and speech file (None:
    silent), frames per second, each joint's parent index (-1 for a root) and name, and
    `positions`, `(frames, joints, 3)` float32 world positions in file units; `unboned`, the joints
    from which no bone is drawn (`unboned_joints`)."""

    label: str
    folder: str
    bvh: Path
    audio: Path | None
    fps: float
    parents: tuple[int, ...]
    names: tuple[str, ...]
    positions: np.ndarray
    unboned: tuple[int, ...] = ()

    def summary(self) -> dict:
        """The page's description of this figure (JSON-ready; `positions` travel apart, as bytes)."""
        return {
            "label": self.label, "folder": self.folder, "fps": self.fps, "frames": int(self.positions.shape[0]),
            "parents": list(self.parents), "names": list(self.names), "audio": self.audio is not None,
            "unboned": list(self.unboned),
        }  # fmt: skip


@dataclass(frozen=True)
class Selection:
    """The BVH files a page shows, in order, and `notes`: lines for the log and the page (which
    take of several was picked, and how many others there are)."""

    paths: list[Path]
    notes: list[str]


def _given_files(inputs: Sequence[str]) -> list[tuple[Path, list[Path]]]:
    """Each input with its BVH files (a folder's, sorted by name); InputError for a missing path,
    a file that is not `.bvh` or a folder without BVH files."""
    given_files = []
    for given in inputs:
        path = Path(given)
        if path.is_dir():
            inside = sorted(p for p in path.iterdir() if p.suffix.lower() == ".bvh" and p.is_file())
            if not inside:
                raise InputError(f"{path}: no .bvh files in this folder")
            given_files.append((path, inside))
        elif path.is_file():
            if path.suffix.lower() != ".bvh":
                raise InputError(f"{path}: not a .bvh file")
            given_files.append((path, [path]))
        else:
            raise InputError(f"{path}: no such file or folder")
    return given_files


def select_files(inputs: Sequence[str], max_figures: int, take: str | None = None) -> Selection:
    """The BVH files of `inputs` (each a `.bvh` file or a folder whose `.bvh` files count, sorted by
    name), in order. When they number more than `max_figures`, or `take` is given, each folder
    gives one take instead: the file whose stem is `take` (default: the first stem every folder
    holds), a note saying how many other stems they share. InputError for a bad input
    (`_given_files`), none at all, a `take` that some folder lacks, folders with no stem in common,
    or still more than `max_figures` (the page shows at most that many)."""
    given_files = _given_files(inputs)
    found = [path for _, paths in given_files for path in paths]
    if not found:
        raise InputError("input: no BVH files given (input=FILE_OR_FOLDER or input=[a,b])")
    notes: list[str] = []
    folders = [paths for given, paths in given_files if given.is_dir()]
    if folders and (take is not None or len(found) > max_figures):
        common = sorted(set.intersection(*({p.stem for p in paths} for paths in folders)))
        if take is not None and take not in common:
            raise InputError(f"take={take}: not a BVH stem of every folder of input ({len(common)} are)")
        if not common:
            raise InputError(f"input: {len(found)} BVH files, and the folders share no file name to pair by")
        chosen = take if take is not None else common[0]
        found = [next(p for p in paths if p.stem == chosen) if given.is_dir() else paths[0]
                 for given, paths in given_files]  # fmt: skip
        notes.append(
            f"take {chosen} of each folder: {len(common) - 1} other takes in common (take=NAME picks one)"
        )
    if len(found) > max_figures:
        raise InputError(
            f"input: {len(found)} BVH files, the page shows at most {max_figures} (max_figures); "
            f"first {found[0]}"
        )
    return Selection(found, notes)


def bvh_files(inputs: Sequence[str], max_figures: int, take: str | None = None) -> list[Path]:
    """The paths of `select_files`."""
    return select_files(inputs, max_figures, take).paths


def labels_of(paths: Sequence[Path]) -> list[str]:
    """Each path's label: the shortest tail of its absolute path, folder and file at least, that no
    other path of `paths` ends in (the whole path for the same file given twice)."""
    parts = [Path(path).absolute().parts[1:] for path in paths]
    labels = []
    for mine in parts:
        others = [theirs for theirs in parts if theirs is not mine]
        length = min(2, len(mine))
        while length < len(mine) and any(theirs[-length:] == mine[-length:] for theirs in others):
            length += 1
        labels.append("/".join(mine[-length:]))
    return labels


def speech_beside(bvh: Path) -> Path | None:
    """The speech of `bvh`: `NAME.wav` (any case of the suffix: `.WAV` too) beside it, else in a
    `wav/` folder beside its folder; None when neither exists (the figure plays silent)."""
    for folder in (bvh.parent, bvh.parent.parent / "wav"):
        if not folder.is_dir():
            continue
        for candidate in sorted(folder.iterdir()):
            if (
                candidate.stem == bvh.stem
                and candidate.suffix.lower() in AUDIO_SUFFIXES
                and candidate.is_file()
            ):
                return candidate
    return None


@dataclass(frozen=True)
class Bones:
    """Which joints the page draws no bones from: those called one of `names`, and a root whose
    height stays within `floor_share` of the figure's height of the floor over the whole motion (a
    floor anchor such as GENEA 2022's body_world, whose bone up to the hips would be a third leg;
    0: none)."""

    names: tuple[str, ...] = ()
    floor_share: float = 0.0


def unboned_joints(
    names: Sequence[str], parents: Sequence[int], positions: np.ndarray, bones: Bones
) -> tuple[int, ...]:
    """The joints of a figure (`names`, `parents`, `positions` `(frames, joints, 3)`) that `bones`
    says draw no bones to their children."""
    height = float(np.ptp(positions[..., 1]))
    return tuple(
        j for j, (name, parent) in enumerate(zip(names, parents, strict=True))
        if name in bones.names
        or (parent < 0 and np.abs(positions[:, j, 1]).max() <= bones.floor_share * height and bones.floor_share > 0)
    )  # fmt: skip


def load_figure(bvh: Path, label: str | None = None, bones: Bones = Bones()) -> Figure:
    """`bvh` read and put through forward kinematics (`gesture.motion.joint_positions`, convention
    "fk"), labelled `label` (default: its folder and name), its bones as `bones` says; InputError (BVHError) naming the file
    when it cannot be read or holds no frames."""
    motion = read_bvh(bvh)
    if motion.num_frames == 0:
        raise InputError(f"{bvh}: the BVH holds no frames")
    positions = joint_positions(motion).astype(np.float32)
    parents, names = tuple(motion.skeleton.parents), tuple(motion.skeleton.names)
    return Figure(
        label=label if label is not None else labels_of([bvh])[0],
        folder=bvh.parent.name,
        bvh=bvh,
        audio=speech_beside(bvh),
        fps=motion.fps,
        parents=parents,
        names=names,
        positions=positions,
        unboned=unboned_joints(names, parents, positions, bones),
    )


def load_paths(paths: Sequence[Path], bones: Bones = Bones()) -> list[Figure]:
    """Every BVH of `paths` as a `Figure`, labelled apart (`labels_of`), its bones as `bones` says."""
    return [load_figure(path, label, bones) for path, label in zip(paths, labels_of(paths), strict=True)]


def units_note(figures: Sequence[Figure], ratio: float) -> str | None:
    """A line for the page when the tallest figure's height (its joints' vertical extent over the
    motion) is more than `ratio` times the shortest's: a metres file beside a centimetres one,
    which the page draws in file units as they are; None otherwise."""
    heights = [float(np.ptp(figure.positions[..., 1])) for figure in figures]
    if len(heights) < 2 or max(heights) <= ratio * max(min(heights), np.finfo(np.float32).tiny):
        return None
    listed = ", ".join(
        f"{figure.label} {height:.3g}" for figure, height in zip(figures, heights, strict=True)
    )
    return (
        f"the figures' heights differ more than {ratio:g} times ({listed}, in file units): files in "
        "different units (metres beside centimetres) are drawn as they are, so the small ones look like dots"
    )


def load_figures(inputs: Sequence[str], max_figures: int, take: str | None = None) -> list[Figure]:
    """Every BVH of `inputs` (`select_files`) as a `Figure`, labelled apart (`labels_of`)."""
    return load_paths(bvh_files(inputs, max_figures, take))
