"""Folders of motion files -> joint-position arrays for the metrics (`load_positions_folder`).

A folder holds BVH files (`NAME.bvh`: `gesture.motion.joint_positions` on the evaluation joints, in
the `fk` or `genea_official` convention; the latter drops each file's last frame with
`drop_last_frame`, as the organisers' PyMO pipeline does) or position files (`NAME.npy`,
`(frames, 3 * joints)` or `(frames, joints, 3)` cm, already the evaluation joints; in `npy_convention`
unless an export record, `EXPORT_RECORD`, says otherwise). Every array comes back `(frames, joints,
3)` float64, keyed by NAME (the file stem) so that folders pair by name.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.errors import InputError
from gesture.motion import CONVENTIONS, joint_positions, read_bvh
from gesture.motion.resample import file_fps, resample_motion, same_rate

log = logging.getLogger(__name__)

MOTION_SUFFIXES = (".bvh", ".npy")
OFFICIAL = "genea_official"
# Written by export_positions beside the exported folders: {"positions": convention, "folders": [...],
# "last_frame_kept": {folder: true, false or null}} (`PositionSet.last_frame_kept`; older records lack
# the field).
EXPORT_RECORD = "positions.json"
MIN_FRAMES = 4  # the 3rd finite difference (jerk) needs at least 4 frames


def is_bvh(path: Path) -> bool:
    """Whether `path` is a BVH motion file (else a `.npy` position file, `motion_files`)."""
    return path.suffix.lower() == ".bvh"


def motion_files(folder: Path) -> list[Path]:
    """The `.bvh` or `.npy` files of `folder`, sorted by name.

    ValueError when the folder is missing, holds no motion file, or mixes the two kinds.
    """
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder of motion files")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES)
    if not files:
        raise InputError(f"{folder}: no .bvh or .npy motion files in this folder")
    kinds = {p.suffix.lower() for p in files}
    if len(kinds) > 1:
        raise InputError(f"{folder}: mixes .bvh and .npy files; keep one kind per folder")
    return files


def drops_last_frame(convention: str, drop_last_frame: bool) -> bool:
    """Whether BVH positions in `convention` lose each file's last frame (`genea_official` with
    `drop_last_frame`, as the organisers' pipeline does; module docstring)."""
    return convention == OFFICIAL and drop_last_frame


def bvh_positions(
    path: Path, joints: list[str], convention: str, fps: float, drop_last_frame: bool
) -> np.ndarray:
    """Positions `(frames, len(joints), 3)` float64 (file units, cm for GENEA) of a BVH file;
    `(frames - 1, ...)` in the `genea_official` convention with `drop_last_frame`.

    A file at another frame rate is resampled to `fps` first (`gesture.motion.resample`, logged).
    ValueError naming the file when a joint is missing.
    """
    motion = read_bvh(path)
    if not same_rate(file_fps(motion.frame_time), fps):
        log.info("%s: motion resampled from %.4g to the metrics' %g fps", path, motion.fps, fps)
        motion = resample_motion(motion, fps)
    missing = [name for name in joints if name not in motion.joint_names]
    if missing:
        raise InputError(
            f"{path}: evaluation joint(s) {', '.join(missing[:5])} not in this skeleton "
            f"(pick the joint list with evaluation=...)"
        )
    positions = np.asarray(joint_positions(motion, convention=convention, joints=joints), dtype=np.float64)
    if drops_last_frame(convention, drop_last_frame):
        return positions[:-1]
    return positions


def npy_positions(path: Path) -> np.ndarray:
    """Positions `(frames, joints, 3)` float64 of an `.npy` file.

    The file holds `(frames, 3 * joints)` (the official tools' layout) or `(frames, joints, 3)`.
    """
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise InputError(f"{path}: not a readable .npy array ({error})") from error
    if array.ndim == 3 and array.shape[2] == 3:
        return array.astype(np.float64)
    if array.ndim == 2 and array.shape[1] % 3 == 0 and array.shape[1] > 0:
        return array.reshape(array.shape[0], -1, 3).astype(np.float64)
    raise InputError(f"{path}: shape {array.shape}, expected (frames, 3 x joints) or (frames, joints, 3)")


def check_positions(path: Path, positions: np.ndarray) -> None:
    """ValueError naming `path` when `(frames, joints, 3)` positions are too short or not finite."""
    if positions.shape[0] < MIN_FRAMES:
        raise InputError(f"{path}: {positions.shape[0]} frames, the metrics need at least {MIN_FRAMES}")
    bad = ~np.isfinite(positions)
    if bad.any():
        frame = int(np.argwhere(bad)[0][0])
        raise InputError(f"{path}: non-finite position (NaN or inf) at frame {frame}")


@dataclass(frozen=True)
class PositionSet:
    """The motion files of one folder as positions.

    files: NAME -> source path; positions: NAME -> `(frames, joints, 3)` float64 cm (same keys).
    convention: the position convention (`fk`, `genea_official`): of the BVH positions computed, or
    the one a folder of position files is taken to be in.
    last_frame_kept: whether the positions keep the last frame of each BVH file they come from (the
    organisers' PyMO pipeline drops it): for BVH files, unless `genea_official` with
    `drop_last_frame`; for position files, as their export record says, False without a record
    (taken as the organisers' own, like their convention), None when the record predates the field.
    """

    folder: Path
    convention: str
    files: dict[str, Path]
    positions: dict[str, np.ndarray]
    last_frame_kept: bool | None = None

    @property
    def num_joints(self) -> int:
        return next(iter(self.positions.values())).shape[1]


def check_convention(convention: str, setting: str) -> None:
    """InputError naming `setting` when `convention` is not one of `CONVENTIONS`."""
    if convention not in CONVENTIONS:
        raise InputError(
            f"{setting}={convention}: the position convention is one of {', '.join(CONVENTIONS)}"
        )


def exported_folder(folder: Path) -> tuple[str, bool | None] | None:
    """The convention and `last_frame_kept` (`PositionSet`) that `export_positions` recorded for
    `folder` (in `folder/../positions.json`); the latter None when the record predates that field.
    None when no record names this folder. InputError naming the record when it is malformed."""
    record_path = folder.parent / EXPORT_RECORD
    if not record_path.is_file():
        return None
    try:
        record = json.loads(record_path.read_text())
        convention, folders = record["positions"], list(record["folders"])
        last_frame_kept = dict(record.get("last_frame_kept", {})).get(folder.name)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise InputError(f"{record_path}: not a position export record ({error})") from error
    if folder.name not in folders:
        return None
    check_convention(convention, f"{record_path}: positions")
    if last_frame_kept is not None and not isinstance(last_frame_kept, bool):
        raise InputError(
            f"{record_path}: last_frame_kept of {folder.name} is {last_frame_kept!r}, not true, false or null"
        )
    return convention, last_frame_kept


def npy_folder_record(folder: Path, npy_convention: str) -> tuple[str, bool | None]:
    """The convention and `last_frame_kept` (`PositionSet`) of a folder of position files: its
    export record's, else `npy_convention` and False (the organisers' files, PyMO's frames)."""
    check_convention(npy_convention, "npy_positions")
    recorded = exported_folder(folder)
    if recorded is None:
        return npy_convention, False
    convention, last_frame_kept = recorded
    record_path = folder.parent / EXPORT_RECORD
    if convention != npy_convention:
        log.info(
            "%s: positions exported as %s (%s), not npy_positions=%s: read as %s",
            folder, convention, record_path, npy_convention, convention,
        )  # fmt: skip
    if last_frame_kept is None:
        log.warning(
            "%s: %s does not say whether these positions kept their BVH files' last frame (a record "
            "older than that field): beside_paper cannot tell, and does not say no for it; "
            "export them again to know",
            folder, record_path,
        )  # fmt: skip
    return convention, last_frame_kept


def load_positions_folder(
    folder: Path,
    joints: list[str],
    convention: str,
    fps: float,
    drop_last_frame: bool,
    npy_convention: str = OFFICIAL,
) -> PositionSet:
    """Positions of every motion file of `folder`.

    joints, convention, fps and drop_last_frame apply to BVH files; `.npy` files carry their own
    joints and are in `npy_convention` unless an export record says otherwise (module docstring),
    which also says whether they kept their BVH files' last frame (`PositionSet.last_frame_kept`).
    All files of a folder must have the same joint count (InputError naming the first that differs);
    InputError for a `convention` that is not one of `CONVENTIONS` (the setting `positions`).
    """
    check_convention(convention, "positions")
    files: dict[str, Path] = {}
    positions: dict[str, np.ndarray] = {}
    paths = motion_files(folder)
    for path in paths:
        if is_bvh(path):
            array = bvh_positions(path, joints, convention, fps, drop_last_frame)
        else:
            array = npy_positions(path)
        check_positions(path, array)
        if positions:
            expected = next(iter(positions.values())).shape[1]
            if array.shape[1] != expected:
                raise InputError(
                    f"{path}: {array.shape[1]} joints, the other files of this folder have {expected}"
                )
        files[path.stem] = path
        positions[path.stem] = array
    if is_bvh(paths[0]):
        kind, last_frame_kept = convention, not drops_last_frame(convention, drop_last_frame)
    else:
        kind, last_frame_kept = npy_folder_record(folder, npy_convention)
    return PositionSet(
        folder=folder, convention=kind, files=files, positions=positions, last_frame_kept=last_frame_kept
    )


def check_same_joints(reference: PositionSet, other: PositionSet) -> None:
    """ValueError naming a file of `other` when its joint count differs from `reference`'s."""
    if other.num_joints != reference.num_joints:
        example = next(iter(other.files.values()))
        raise InputError(
            f"{example}: {other.num_joints} joints, but the files of {reference.folder} have "
            f"{reference.num_joints}; evaluate motion on the same joints"
        )


def joint_labels(natural: PositionSet, joints: list[str]) -> list[str]:
    """The evaluation joint names when they describe the files' columns, else `joint_0`, ... ."""
    if natural.num_joints == len(joints):
        return list(joints)
    return [f"joint_{k}" for k in range(natural.num_joints)]
