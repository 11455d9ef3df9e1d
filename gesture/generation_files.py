"""The files of a generation run: which audio files go in, which BVH files come out, and writing them.

`generate_files` turns a list of audio files into `output_dir/<stem>.bvh` with a `Generator`, a
batch of files at a time. A file that cannot be read is skipped: the others are still written, and
a `GenerationFailures` error names the skipped ones at the end.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

from tqdm import tqdm

from gesture.errors import InputError
from gesture.files import ensure_dir
from gesture.generator import Generator
from gesture.motion import Motion, write_bvh


class GenerationFailures(InputError):
    """Some input files could not be turned into motion; `written` lists the BVH files that were."""

    def __init__(self, message: str, written: list[Path]) -> None:
        super().__init__(message)
        self.written = written


def generate_files(
    generator: Generator,
    audio_paths: Sequence[Path | str],
    output_dir: Path | str,
    batch_size: int,
    progress: bool = True,
    write: Callable[[Motion, Path], Path] | None = None,
) -> list[Path]:
    """Write `output_dir/<stem>.bvh` for every audio file, `batch_size` files per decoding batch;
    returns the written paths in input order. `write(motion, path)`, when given, writes each motion
    instead of `write_motion` (on the user's skeleton, as glTF: `gesture.character.outputs`).

    Files are grouped by size (similar durations pad less). A file that cannot be read is
    skipped and the others are written; then `GenerationFailures` names every skipped file.
    """
    if batch_size < 1:
        raise InputError(f"batch_size must be at least 1, got {batch_size}")
    paths = [Path(p) for p in audio_paths]
    targets = bvh_targets(paths, ensure_dir(output_dir))
    failures: list[str] = []
    written: dict[Path, Path] = {}
    ordered = sorted(paths, key=lambda p: p.stat().st_size if p.is_file() else 0)
    with tqdm(total=len(paths), unit="file", desc="generating", disable=not progress) as bar:
        for start in range(0, len(ordered), batch_size):
            batch = ordered[start : start + batch_size]
            readable = []
            for path in batch:
                try:
                    readable.append((path, generator.audio_features(path)))
                except InputError as error:
                    failures.append(str(error))
            if readable:
                poses = generator.generate_features([features for _, features in readable])
                for (path, _), pose_features in zip(readable, poses, strict=True):
                    motion = generator.to_motion(pose_features)
                    written[path] = (write or write_motion)(motion, targets[path])
            bar.update(len(batch))
    result = [written[p] for p in paths if p in written]
    if failures:
        raise GenerationFailures(
            f"{len(failures)} of {len(paths)} audio files skipped, {len(result)} written to "
            f"{output_dir}: " + "; ".join(failures),
            result,
        )
    return result


def audio_inputs(path: Path | str, extensions: Iterable[str]) -> list[Path]:
    """The audio files to generate for: `path` itself if it is a file, else the files directly in
    the folder whose extension (case-insensitive, without the dot) is one of `extensions`, sorted."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise InputError(f"{path}: no such audio file or folder")
    wanted = {e.lower().lstrip(".") for e in extensions}
    found = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower().lstrip(".") in wanted)
    if not found:
        raise InputError(f"{path}: no audio files ({', '.join(sorted(wanted))}) in this folder")
    return found


def bvh_targets(audio_paths: Sequence[Path], output_dir: Path) -> dict[Path, Path]:
    """`output_dir/<stem>.bvh` for each audio file; InputError when two inputs share a stem."""
    targets: dict[Path, Path] = {}
    owners: dict[str, Path] = {}
    for path in audio_paths:
        if path.stem in owners:
            raise InputError(f"{path} and {owners[path.stem]} would both be written to {path.stem}.bvh")
        owners[path.stem] = path
        targets[path] = output_dir / f"{path.stem}.bvh"
    return targets


def write_motion(motion: Motion, target: Path) -> Path:
    """`write_bvh` (atomic) with OS failures reported as InputError naming the file; returns `target`."""
    try:
        write_bvh(motion, target)
    except OSError as error:
        raise InputError(f"{target}: cannot write the BVH file ({error.strerror or error})") from None
    return target
