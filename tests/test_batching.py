"""Length-bucketed batching, padding and collation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from experiments.bench_batching import padding_fraction
from gesture.data.batching import (
    BucketBatchSampler,
    Normalisation,
    SentenceDataset,
    SentenceSample,
    collate_sentences,
)


def _lengths(n: int = 400, seed: int = 0) -> list[int]:
    return np.random.default_rng(seed).integers(30, 900, size=n).tolist()


def test_every_index_once_per_epoch():
    lengths = _lengths()
    sampler = BucketBatchSampler(lengths, batch_size=16, bucket_factor=8, shuffle=True, seed=3)
    batches = list(sampler)
    flat = sorted(i for b in batches for i in b)
    assert flat == list(range(len(lengths)))
    assert len(batches) == len(sampler)


def test_bucketing_pads_much_less_than_random_batches():
    lengths = _lengths()
    bucketed = list(BucketBatchSampler(lengths, batch_size=16, bucket_factor=8, shuffle=True, seed=1))
    order = np.random.default_rng(1).permutation(len(lengths))
    random_batches = [order[i : i + 16].tolist() for i in range(0, len(order), 16)]
    assert padding_fraction(bucketed, lengths) < 0.5 * padding_fraction(random_batches, lengths)


def test_order_depends_on_seed_and_epoch_only():
    lengths = _lengths()
    a = BucketBatchSampler(lengths, 16, 8, shuffle=True, seed=5)
    b = BucketBatchSampler(lengths, 16, 8, shuffle=True, seed=5)
    assert list(a) == list(b)
    b.set_epoch(1)
    assert list(a) != list(b)


def test_ranks_split_batches_without_overlap():
    lengths = _lengths(101)
    ranks = [
        list(BucketBatchSampler(lengths, 8, 4, shuffle=True, seed=0, num_replicas=2, rank=r)) for r in (0, 1)
    ]
    assert len(ranks[0]) == len(ranks[1])
    seen = [i for batches in ranks for b in batches for i in b]
    assert len(seen) == len(set(seen))


def test_collate_pads_and_masks():
    norm = Normalisation(
        np.zeros(2, np.float32), np.ones(2, np.float32), np.zeros(3, np.float32), 2 * np.ones(3, np.float32)
    )
    samples = [
        SentenceSample(
            "a", 0, 5, np.ones((5, 2), np.float32), np.full((5, 3), 4.0, np.float32), np.zeros(3, np.float32)
        ),
        SentenceSample(
            "b", 10, 13, np.ones((3, 2), np.float32), np.full((3, 3), 4.0, np.float32), np.ones(3, np.float32)
        ),
    ]
    batch = collate_sentences([SentenceDataset(samples, norm)[i] for i in range(2)])
    assert batch["audio"].shape == (2, 5, 2) and batch["poses"].shape == (2, 5, 3)
    assert batch["padding_mask"].tolist() == [[False] * 5, [False] * 3 + [True] * 2]
    assert torch.all(batch["poses"][1, :3] == 2.0) and torch.all(batch["poses"][1, 3:] == 0.0)
    assert batch["lengths"].tolist() == [5, 3]
    assert batch["start_pose"].tolist() == [[0.0] * 3, [0.5] * 3]


def test_unshuffled_batches_of_all_ranks_hold_every_sentence_once():
    """Validation and test under DDP: the longest sentences (last in length order) are not dropped,
    and the ranks' batch counts differ by at most one."""
    lengths = [900, 30, 50, 70, 100, 200, 300, 400, 500]
    for replicas in (1, 2, 3):
        for batch_size in (1, 2, 4):
            ranks = [
                list(BucketBatchSampler(lengths, batch_size, 8, shuffle=False, num_replicas=replicas, rank=r))
                for r in range(replicas)
            ]
            seen = sorted(i for batches in ranks for b in batches for i in b)
            assert seen == list(range(len(lengths))), (replicas, batch_size)
            counts = [len(batches) for batches in ranks]
            assert max(counts) - min(counts) <= 1, (replicas, batch_size)
            assert all(len(b) <= batch_size for batches in ranks for b in batches)
            for r in range(replicas):
                sampler = BucketBatchSampler(
                    lengths, batch_size, 8, shuffle=False, num_replicas=replicas, rank=r
                )
                assert len(sampler) == len(ranks[r])


def test_a_rank_without_a_batch_is_a_clear_error():
    with pytest.raises(ValueError, match="3 sentences.*4 processes"):
        BucketBatchSampler([10, 20, 30], 2, 8, shuffle=False, num_replicas=4, rank=0)
    with pytest.raises(ValueError, match="3 batches.*4 processes"):
        BucketBatchSampler([10, 20, 30, 40, 50], 2, 8, shuffle=True, num_replicas=4, rank=0)
