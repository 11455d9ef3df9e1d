"""Training on crops of whole recordings (`data.training_samples=crops`), cut anew every epoch.

A recording of n frames longer than `crop_frames` = L gives n // L + 1 crops of exactly L frames
that cover it end to end; the k*L - n frames by which they overlap are shared out at random among
their k - 1 junctions, so that with three crops or more the crops start at other frames every epoch
(`crop_starts`). A recording of at most L frames is one crop of all of it. Crops hold speech and
pauses alike, need no transcript, and put every frame at positions anywhere in the encoder's window.
Where the crops fall depends only on (seed, epoch), so a resumed run cuts the same crops.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
from torch.utils.data import Dataset, Sampler

from gesture.data.batching import (
    Normalisation,
    SentenceSample,
    bucketed_batches,
    shuffled_batch_count,
    standardised_item,
)
from gesture.errors import InputError

CropKey = tuple[int, int]
"""`(recording index, first frame)` of one crop: what `CropBatchSampler` yields and `CropDataset` reads."""


def crop_count(frames: int, crop_frames: int) -> int:
    """How many crops `crop_starts` cuts from a recording of `frames` frames."""
    return 1 if frames <= crop_frames else frames // crop_frames + 1


def crop_starts(frames: int, crop_frames: int, rng: np.random.Generator) -> list[int]:
    """The first frames of a recording's `crop_count(frames, crop_frames)` crops, ascending: crops
    of `crop_frames` frames (one crop from 0 when `frames <= crop_frames`) from 0 to `frames`, with
    the overlaps between neighbours drawn from `rng`. ValueError unless both counts are >= 1."""
    if frames < 1 or crop_frames < 1:
        raise ValueError(f"crops need frames >= 1 and crop_frames >= 1, got {frames} and {crop_frames}")
    count = crop_count(frames, crop_frames)
    if count == 1:
        return [0]
    overlap = count * crop_frames - frames
    cuts = np.sort(rng.integers(0, overlap + 1, size=count - 2))
    overlaps = np.diff(np.concatenate([[0], cuts, [overlap]]))
    starts = [0]
    for shared in overlaps:
        starts.append(starts[-1] + crop_frames - int(shared))
    return starts


class CropDataset(Dataset):
    """Crops of whole recordings: `dataset[(r, start)]` is frames start..start + crop_frames (cut at
    the end) of `recordings[r]`, as the same dict a `SentenceDataset` item is (`standardised_item`),
    started from the recording's natural pose before the crop (the mean pose at frame 0)."""

    def __init__(self, recordings: Sequence[SentenceSample], crop_frames: int, normalisation: Normalisation):
        self.recordings = list(recordings)
        self.crop_frames = crop_frames
        self.norm = normalisation

    def __getitem__(self, key: CropKey) -> dict:
        whole = self.recordings[key[0]]
        start, end = key[1], min(key[1] + self.crop_frames, whole.length)
        crop = SentenceSample(
            whole.recording,
            start,
            end,
            whole.audio[start:end],
            whole.poses[start:end],
            whole.poses[start - 1] if start > 0 else None,
        )
        return standardised_item(crop, self.norm)

    def __len__(self) -> int:
        return sum(crop_count(r.length, self.crop_frames) for r in self.recordings)

    @property
    def lengths(self) -> list[int]:
        """Frames of every crop of an epoch (the same every epoch)."""
        return [
            min(r.length, self.crop_frames)
            for r in self.recordings
            for _ in range(crop_count(r.length, self.crop_frames))
        ]


class CropBatchSampler(Sampler[list[CropKey]]):
    """Each epoch's crops (`crop_starts` with the generator of (seed, epoch)) in batches of similar
    length (`bucketed_batches`), as `BucketBatchSampler` shuffles sentences: under DDP each of
    `num_replicas` processes takes every `num_replicas`-th batch, the count rounded down to a
    multiple. InputError for sizes under 1, and when a process would get no batch."""

    def __init__(
        self,
        recording_lengths: Sequence[int],
        crop_frames: int,
        batch_size: int,
        bucket_factor: int,
        seed: int = 0,
        num_replicas: int = 1,
        rank: int = 0,
    ):
        if batch_size < 1 or bucket_factor < 1:
            raise InputError(f"batch_size and bucket_factor must be >= 1, got {batch_size}, {bucket_factor}")
        if crop_frames < 1:
            raise InputError(f"data.crop_frames must be at least 1, got {crop_frames}")
        self.recording_lengths = [int(n) for n in recording_lengths]
        self.crop_frames = crop_frames
        self.batch_size = batch_size
        self.bucket_factor = bucket_factor
        self.seed = seed
        self.num_replicas = num_replicas
        self.rank = rank
        self.epoch = 0
        crops = sum(crop_count(n, crop_frames) for n in self.recording_lengths)
        self._batches = shuffled_batch_count(crops, batch_size, bucket_factor)
        if self._batches < num_replicas:
            raise InputError(
                f"{crops} crops make {self._batches} batches of at most {batch_size}, fewer than the "
                f"{num_replicas} processes: each needs at least one"
            )

    def set_epoch(self, epoch: int) -> None:
        """Pick the epoch whose crops and order the next iteration gives."""
        self.epoch = epoch

    @property
    def sampler(self) -> CropBatchSampler:
        """Its own `sampler`, so that Lightning sets its epoch (as `BucketBatchSampler.sampler`)."""
        return self

    def epoch_crops(self) -> list[CropKey]:
        """This epoch's crops, recording by recording."""
        rng = np.random.default_rng((self.seed, self.epoch))
        return [
            (index, start)
            for index, frames in enumerate(self.recording_lengths)
            for start in crop_starts(frames, self.crop_frames, rng)
        ]

    def __iter__(self) -> Iterator[list[CropKey]]:
        crops = self.epoch_crops()
        lengths = np.array([min(self.recording_lengths[r] - s, self.crop_frames) for r, s in crops])
        rng = np.random.default_rng((self.seed, self.epoch, 1))
        batches = bucketed_batches(lengths, self.batch_size, self.bucket_factor, rng)
        usable = len(batches) - len(batches) % self.num_replicas
        for batch in batches[self.rank : usable : self.num_replicas]:
            yield [crops[i] for i in batch]

    def __len__(self) -> int:
        return self._batches // self.num_replicas
