"""The batch samplers and loader seeds of `GestureDataModule`'s DataLoaders: `batch_sampler` picks
the sampler that fits a split's dataset (sentences: `BucketBatchSampler`; crops of whole
recordings: `CropBatchSampler`), `loader_generator` seeds its workers."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import torch

from gesture.data.batching import BucketBatchSampler, SentenceDataset
from gesture.data.crops import CropBatchSampler, CropDataset
from gesture.errors import InputError


def batch_sampler(
    dataset: SentenceDataset | CropDataset,
    hparams,
    shuffle: bool,
    world: int,
    rank: int,
    source: Path,
) -> BucketBatchSampler | CropBatchSampler:
    """The batch sampler of `dataset` with the data settings `hparams` (batch_size, bucket_factor,
    seed), sharded for process `rank` of `world`; `shuffle` applies to sentences (crops are always
    drawn anew). InputError naming `source` (the split's folder) when the split is too small."""
    shards = {"seed": hparams.seed, "num_replicas": world, "rank": rank}
    try:
        if isinstance(dataset, CropDataset):
            lengths = [r.length for r in dataset.recordings]
            return CropBatchSampler(
                lengths, dataset.crop_frames, hparams.batch_size, hparams.bucket_factor, **shards
            )
        return BucketBatchSampler(
            dataset.lengths, hparams.batch_size, hparams.bucket_factor, shuffle=shuffle, **shards
        )
    except InputError as error:
        raise InputError(f"{source}: {error} (data.batch_size, trainer.devices)") from None


def loader_generator(seed: int, split: str) -> torch.Generator:
    """The generator a DataLoader of `split` draws its workers' base seed from, seeded from
    (`seed`, split), so that dropout's draws from torch's global generator do not depend on
    when loader workers start (a resumed run starts them again)."""
    state = np.random.SeedSequence([seed, zlib.crc32(split.encode())]).generate_state(1, np.uint64)
    return torch.Generator().manual_seed(int(state[0]))
