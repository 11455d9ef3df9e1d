"""Sentence samples, padding into batches, and length-bucketed batch order."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset, Sampler

from gesture.data.mapped import shareable, unshared
from gesture.errors import InputError


@dataclass(frozen=True)
class Normalisation:
    """Per-column mean and std of the training split (std already floored), float32."""

    audio_mean: np.ndarray  # (audio_dim,)
    audio_std: np.ndarray  # (audio_dim,)
    pose_mean: np.ndarray  # (pose_dim,)
    pose_std: np.ndarray  # (pose_dim,)


@dataclass(frozen=True)
class SentenceSample:
    """One sentence of one recording: frames [start, end) of its cached arrays.

    `previous_pose` is the recording's pose just before the sentence (frame start - 1): the
    decoder's input at the sentence's first frame, so that it learns to continue from where the
    motion is rather than to jump from a fixed pose. None at the recording's first frame, where
    there is no previous pose: the decoder then starts from the training mean pose, as generation
    does (never from the target frame itself).
    """

    recording: str
    start: int
    end: int
    audio: np.ndarray  # (frames, audio_dim) float32, raw features
    poses: np.ndarray | None  # (frames, pose_dim) float32, raw pose features
    previous_pose: np.ndarray | None = None  # (pose_dim,) float32, raw pose features

    @property
    def length(self) -> int:
        return self.end - self.start

    def __getstate__(self) -> dict:
        """Arrays that view a mapped cache entry pickle as where they lie in it (DataLoader workers
        started by 'spawn' or 'forkserver' map the entry again rather than receive a copy)."""
        return {name: shareable(value) for name, value in vars(self).items()}

    def __setstate__(self, state: dict) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, unshared(value))


class SentenceDataset(Dataset):
    """Standardised sentence samples: each item is a dict with `audio` (T, audio_dim), `poses`
    (T, pose_dim) and `start_pose` (pose_dim,) float32 tensors (both absent for audio-only
    splits; `start_pose` is zero, the mean pose, at a recording's first frame), and `name`."""

    def __init__(self, samples: Sequence[SentenceSample], normalisation: Normalisation):
        self.samples = list(samples)
        self.norm = normalisation

    def __len__(self) -> int:
        return len(self.samples)

    @property
    def lengths(self) -> list[int]:
        return [s.length for s in self.samples]

    def __getitem__(self, index: int) -> dict:
        return standardised_item(self.samples[index], self.norm)


def standardised_item(sample: SentenceSample, norm: Normalisation) -> dict:
    """A sample as a dataset item: `audio` (T, audio_dim), `poses` (T, pose_dim) and `start_pose`
    (pose_dim,) float32 tensors standardised by `norm` (the last two absent for audio-only samples;
    `start_pose` zero, the mean pose, at a recording's first frame), and `name`."""
    item = {
        "name": f"{sample.recording}:{sample.start}-{sample.end}",
        "audio": torch.from_numpy((sample.audio - norm.audio_mean) / norm.audio_std),
    }
    if sample.poses is not None:
        item["poses"] = torch.from_numpy((sample.poses - norm.pose_mean) / norm.pose_std)
        previous = norm.pose_mean if sample.previous_pose is None else sample.previous_pose
        item["start_pose"] = torch.from_numpy((previous - norm.pose_mean) / norm.pose_std)
    return item


def collate_sentences(items: list[dict]) -> dict:
    """Pad a list of samples to the longest one.

    Returns `audio` (B, T, audio_dim), `poses` (B, T, pose_dim) and `start_pose` (B, pose_dim)
    when present, `padding_mask` (B, T) bool with True on padded frames, `lengths` (B,) int64
    and `names`.
    """
    lengths = torch.tensor([len(item["audio"]) for item in items], dtype=torch.int64)
    longest = int(lengths.max())
    batch = {
        "names": [item["name"] for item in items],
        "lengths": lengths,
        "padding_mask": torch.arange(longest)[None, :] >= lengths[:, None],
        "audio": _pad([item["audio"] for item in items], longest),
    }
    if all("poses" in item for item in items):
        batch["poses"] = _pad([item["poses"] for item in items], longest)
        batch["start_pose"] = torch.stack([item["start_pose"] for item in items])
    return batch


def _pad(tensors: list[torch.Tensor], length: int) -> torch.Tensor:
    out = tensors[0].new_zeros((len(tensors), length, tensors[0].shape[-1]))
    for i, t in enumerate(tensors):
        out[i, : len(t)] = t
    return out


def bucketed_batches(
    lengths: np.ndarray, batch_size: int, bucket_factor: int, rng: np.random.Generator
) -> list[list[int]]:
    """Indices 0..len(lengths)-1 in batches of similar length, in shuffled order: shuffle them, cut
    them into buckets of `batch_size * bucket_factor`, sort each bucket by length, cut it into
    batches of `batch_size` (the bucket's last may be smaller), and shuffle the batches."""
    order = rng.permutation(len(lengths))
    bucket = batch_size * bucket_factor
    batches = []
    for b in range(0, len(order), bucket):
        chunk = order[b : b + bucket]
        chunk = chunk[np.argsort(lengths[chunk], kind="stable")]
        batches += [chunk[i : i + batch_size].tolist() for i in range(0, len(chunk), batch_size)]
    return [batches[i] for i in rng.permutation(len(batches))]


def shuffled_batch_count(items: int, batch_size: int, bucket_factor: int) -> int:
    """How many batches `bucketed_batches` makes of `items` indices: full buckets, then the last one."""
    full, rest = divmod(items, batch_size * bucket_factor)
    return full * bucket_factor + math.ceil(rest / batch_size)


class BucketBatchSampler(Sampler[list[int]]):
    """Batches of sentences of similar length, so padding stays small.

    Shuffled (training), each epoch: shuffle all indices, cut them into buckets of `batch_size *
    bucket_factor`, sort each bucket by length, cut it into batches, and shuffle the batch order.
    The order depends only on (seed, epoch). Under DDP each of `num_replicas` processes takes every
    `num_replicas`-th batch; the batch count is rounded down to a multiple, so all ranks run the
    same number of steps (the few left-over batches differ from epoch to epoch).

    Unshuffled (validation, test): the indices in length order; rank r takes every
    `num_replicas`-th one from the r-th, and cuts its share into batches. Every index belongs to
    exactly one batch of one rank; the ranks' batch counts differ by at most one.

    InputError for a batch size or bucket factor under 1, and when a rank would get no batch at all.
    """

    def __init__(
        self,
        lengths: Sequence[int],
        batch_size: int,
        bucket_factor: int,
        shuffle: bool,
        seed: int = 0,
        num_replicas: int = 1,
        rank: int = 0,
    ):
        if batch_size < 1 or bucket_factor < 1:
            raise InputError(f"batch_size and bucket_factor must be >= 1, got {batch_size}, {bucket_factor}")
        self.lengths = np.asarray(lengths)
        self.batch_size = batch_size
        self.bucket_factor = bucket_factor
        self.shuffle = shuffle
        self.seed = seed
        self.num_replicas = num_replicas
        self.rank = rank
        self.epoch = 0
        if shuffle and self._shuffled_batch_count() < num_replicas:
            raise InputError(
                f"{len(self.lengths)} sentences make {self._shuffled_batch_count()} batches of at most "
                f"{batch_size}, fewer than the {num_replicas} processes: each needs at least one"
            )
        if not shuffle and len(self.lengths) < num_replicas:
            raise InputError(
                f"{len(self.lengths)} sentences to evaluate, fewer than the {num_replicas} processes: "
                "each needs at least one"
            )

    def set_epoch(self, epoch: int) -> None:
        """Pick the epoch whose order the next iteration gives (Lightning calls it every epoch)."""
        self.epoch = epoch

    @property
    def sampler(self) -> BucketBatchSampler:
        """Lightning sets the epoch of a DataLoader's `sampler` and of its `batch_sampler.sampler`,
        not of the batch sampler itself: this one is its own `sampler`, so its epoch is set."""
        return self

    def _shuffled_batch_count(self) -> int:
        """Batches per epoch before the DDP rounding."""
        return shuffled_batch_count(len(self.lengths), self.batch_size, self.bucket_factor)

    def _shuffled_batches(self) -> list[list[int]]:
        """This epoch's batches of all ranks, in their shuffled order."""
        rng = np.random.default_rng((self.seed, self.epoch))
        return bucketed_batches(self.lengths, self.batch_size, self.bucket_factor, rng)

    def _evaluation_share(self) -> np.ndarray:
        """This rank's indices, shortest first."""
        order = np.argsort(self.lengths, kind="stable")
        return order[self.rank :: self.num_replicas]

    def __iter__(self) -> Iterator[list[int]]:
        if not self.shuffle:
            share = self._evaluation_share()
            yield from (
                share[i : i + self.batch_size].tolist() for i in range(0, len(share), self.batch_size)
            )
            return
        batches = self._shuffled_batches()
        usable = len(batches) - len(batches) % self.num_replicas
        yield from batches[self.rank : usable : self.num_replicas]

    def __len__(self) -> int:
        if not self.shuffle:
            return math.ceil(len(self._evaluation_share()) / self.batch_size)
        return self._shuffled_batch_count() // self.num_replicas
