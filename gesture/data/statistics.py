"""The training split's normalisation statistics and skeleton template, cached by content.

`column_statistics` computes the per-column mean and (floored) std of the training samples in
one streaming pass (`ColumnMoments`: each block, one sentence's frames, summed in float64 on its
own and merged by the pairwise update of Chan, Golub and LeVeque (1979), as accurate as a two-pass
computation over the concatenated frames); `save_statistics` keeps them in the feature cache folder
with the one-frame skeleton template BVH that generated motion is written on.
"""

from __future__ import annotations

import io
import itertools
import logging
from pathlib import Path

import numpy as np

from gesture.data.batching import Normalisation, SentenceSample
from gesture.data.cache import CachedRecording, release_pages, settings_digest
from gesture.errors import InputError
from gesture.files import atomic_write_bytes
from gesture.motion import format_bvh, read_bvh
from gesture.motion.resample import file_fps, same_rate

log = logging.getLogger(__name__)


class ColumnMoments:
    """Running frame count, per-column mean and sum of squared deviations (float64).

    `add(block)` takes a (frames, columns) array of any float dtype; `mean` and `std` (the
    population std, numpy's default `ddof=0`) are (columns,) float64 arrays of every frame added.
    """

    def __init__(self) -> None:
        self.count = 0
        self._mean: np.ndarray | None = None
        self._squares: np.ndarray | None = None

    def add(self, block: np.ndarray) -> None:
        """Fold the frames of `block` (frames, columns) into the totals."""
        frames = len(block)
        if frames == 0:
            return
        values = np.asarray(block, dtype=np.float64)
        mean = values.mean(0)
        squares = ((values - mean) ** 2).sum(0)
        if self._mean is None:
            self.count, self._mean, self._squares = frames, mean, squares
            return
        total = self.count + frames
        delta = mean - self._mean
        self._mean = self._mean + delta * (frames / total)
        self._squares = self._squares + squares + delta**2 * (self.count * frames / total)
        self.count = total

    @property
    def mean(self) -> np.ndarray:
        if self._mean is None:
            raise ValueError("no frames were added")
        return self._mean

    @property
    def std(self) -> np.ndarray:
        if self._squares is None:
            raise ValueError("no frames were added")
        return np.sqrt(self._squares / self.count)


def statistics_file(cache_dir: Path, key: dict) -> Path:
    """Where the statistics of the settings `key` (every setting they depend on) are cached."""
    return cache_dir / f"normalisation-{settings_digest(key)}.npz"


def save_statistics(
    path: Path,
    train: list[CachedRecording],
    samples: list[SentenceSample],
    std_floor: float,
    template_bvh: Path,
    fps: float,
) -> None:
    """Write `column_statistics(train, samples, std_floor)` and `template_text(template_bvh, fps)`
    to `path` atomically."""
    norm = column_statistics(train, samples, std_floor)
    buffer = io.BytesIO()
    np.savez(buffer, template_bvh=np.array(template_text(template_bvh, fps)), **norm.__dict__)
    atomic_write_bytes(path, buffer.getvalue())


def load_statistics(path: Path) -> tuple[Normalisation, str]:
    """The statistics and template BVH text `save_statistics` wrote to `path`; InputError when the
    file is missing (the first process of this machine writes it before the others read it)."""
    if not path.exists():
        raise InputError(
            f"{path}: normalisation statistics missing after the first process of this machine "
            "computed them; data.cache_dir must be one folder all of them see"
        )
    with np.load(path, allow_pickle=False) as data:
        norm = Normalisation(*(data[k] for k in ("audio_mean", "audio_std", "pose_mean", "pose_std")))
        return norm, str(data["template_bvh"])


def column_statistics(
    train: list[CachedRecording], samples: list[SentenceSample], std_floor: float
) -> Normalisation:
    """Per-column float32 mean and std (at least `std_floor`) of the audio and poses of `samples`,
    which view the `train` entries (the pass holds one recording's mapped pages at a time)."""
    audio, poses = ColumnMoments(), ColumnMoments()
    entries = {entry.name: entry for entry in train}
    for name, group in itertools.groupby(samples, key=lambda sample: sample.recording):
        for sample in group:
            audio.add(sample.audio)
            poses.add(sample.poses)
        release_pages(entries[name])
    for entry in train:  # and the shuffled-audio control's donors
        release_pages(entry)
    return Normalisation(
        audio_mean=audio.mean.astype(np.float32),
        audio_std=np.maximum(audio.std, std_floor).astype(np.float32),
        pose_mean=poses.mean.astype(np.float32),
        pose_std=np.maximum(poses.std, std_floor).astype(np.float32),
    )


def template_text(bvh: Path, fps: float) -> str:
    """The first frame of a BVH file, as BVH text (the skeleton generated motion is written on); its
    Frame Time is `1 / fps` when the file has another rate (motion is cached at `fps`)."""
    motion = read_bvh(bvh)
    motion.values = motion.values[:1]
    if not same_rate(file_fps(motion.frame_time), fps):
        motion.frame_time = 1.0 / fps
    return format_bvh(motion)


def warn_of_changed_statistics(saved: Normalisation, current: Normalisation) -> None:
    """Log a warning naming the largest change when a checkpoint's statistics `saved` differ from
    those of the current training data `current` (the data or `std_floor` changed since)."""
    changes = {
        name: float(np.abs(getattr(saved, name) - getattr(current, name)).max())
        for name in saved.__dict__
        if getattr(saved, name).shape == getattr(current, name).shape
    }
    if any(changes.values()):
        largest = max(changes, key=changes.get)
        log.warning(
            "resuming with the checkpoint's normalisation statistics: the current training data "
            "gives other ones (the data or data.std_floor changed since it was saved; largest "
            "change: %s by %.3g)",
            largest,
            changes[largest],
        )
