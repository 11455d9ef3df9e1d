"""Benchmark: padding fraction of length-bucketed batches (`BucketBatchSampler`) against random batches.

Sentence lengths come from the real GENEA 2023 transcripts in ../shared/data/genea2023_bvhview:
each TSV is read with `read_transcript`, segmented with `segment_sentences` and measured in frames
with `sentence_frame_spans`, with the segmentation, fps, minimum sentence length, batch size and
bucket factor of the `+experiment=genea22` data config (`conf/data/genea22.yaml`). The 4 files hold fewer sentences
than one bucket, so a pooled set (those lengths resampled with replacement to `POOLED_SENTENCES`,
fixed seed) is reported too. Padding fractions are means over `EPOCHS` epochs (bucketed: seed 0,
epochs 0..; random: seeds 0..); the build time is the best of `EPOCHS` epochs of batch index lists.
Without ../shared/data beside the checkout the benchmark is skipped and says so.
Run as `python -m experiments.bench_batching`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments.targets import BenchReport
from gesture.config import compose_config
from gesture.data.batching import BucketBatchSampler
from gesture.data.segmentation import segment_sentences, sentence_frame_spans
from gesture.data.transcripts import read_transcript

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
TRANSCRIPTS = SHARED_DATA / "genea2023_bvhview"
POOLED_SENTENCES = 2000
POOL_SEED = 0
EPOCHS = 10
QUICK: dict = {}
"""`main`'s sizes in `make bench-quick`: already small."""


def padding_fraction(batches: Sequence[Sequence[int]], lengths: Sequence[int]) -> float:
    """Fraction of padded frames over all frames of the padded batches."""
    lengths = np.asarray(lengths)
    padded = sum(len(b) * lengths[list(b)].max() for b in batches)
    real = sum(lengths[list(b)].sum() for b in batches)
    return float(1.0 - real / padded) if padded else 0.0


def sentence_lengths(tsvs: list[Path], cfg: DictConfig) -> np.ndarray:
    """`(sentences,)` int lengths in frames at `cfg.fps` of every sentence of every transcript,
    segmented with `cfg.segmentation`; sentences shorter than `cfg.min_sentence_frames` are left
    out, as `GestureDataModule` does."""
    segmentation = OmegaConf.to_container(cfg.segmentation)
    lengths = []
    for tsv in tsvs:
        sentences = segment_sentences(read_transcript(tsv), **segmentation)
        spans = sentence_frame_spans(sentences, cfg.fps, segmentation["max_duration_s"])
        lengths += [end - start for start, end in spans]
    lengths = np.asarray(lengths)
    return lengths[lengths >= cfg.min_sentence_frames]


def random_batches(count: int, batch_size: int, seed: int) -> list[list[int]]:
    """The baseline: a random permutation of `count` indices cut into batches of `batch_size`."""
    order = np.random.default_rng(seed).permutation(count)
    return [order[i : i + batch_size].tolist() for i in range(0, count, batch_size)]


def bucketed_epochs(lengths: np.ndarray, cfg: DictConfig) -> list[Callable[[], list[list[int]]]]:
    """One batch builder per epoch 0..EPOCHS-1 of a shuffling `BucketBatchSampler` (seed 0)."""

    def epoch(number: int) -> Callable[[], list[list[int]]]:
        sampler = BucketBatchSampler(lengths, cfg.batch_size, cfg.bucket_factor, shuffle=True, seed=0)
        sampler.set_epoch(number)
        return lambda: list(sampler)

    return [epoch(number) for number in range(EPOCHS)]


def random_epochs(lengths: np.ndarray, cfg: DictConfig) -> list[Callable[[], list[list[int]]]]:
    """One random-batch builder per seed 0..EPOCHS-1."""
    return [lambda seed=seed: random_batches(len(lengths), cfg.batch_size, seed) for seed in range(EPOCHS)]


def measure(builders: list[Callable[[], list[list[int]]]], lengths: np.ndarray) -> tuple[float, float]:
    """`(mean padding fraction, best wall seconds of building one epoch)` over the builders."""
    fractions, times = [], []
    for build in builders:
        start = time.perf_counter()
        batches = build()
        times.append(time.perf_counter() - start)
        fractions.append(padding_fraction(batches, lengths))
    return float(np.mean(fractions)), min(times)


def table_rows(name: str, lengths: np.ndarray, cfg: DictConfig) -> list[str]:
    """Markdown rows of one length set: padding and build time, bucketed and random, and the ratios."""
    bucketed, bucketed_s = measure(bucketed_epochs(lengths, cfg), lengths)
    shuffled, shuffled_s = measure(random_epochs(lengths, cfg), lengths)
    return [
        f"| {name} | {len(lengths)} | {bucketed:.1%} | {shuffled:.1%} | {bucketed / shuffled:.2f} "
        f"| {bucketed_s * 1e3:.2f} | {shuffled_s * 1e3:.2f} |"
    ]


def main() -> BenchReport:
    """Run the measurement; a Markdown table of padding fractions and batch-building times."""
    tsvs = sorted(TRANSCRIPTS.glob("*.tsv"))
    if not tsvs:
        return BenchReport(
            f"bench_batching: SKIPPED, no transcripts found at {TRANSCRIPTS} (they live in ../shared/data beside the checkout)"
        )
    cfg = compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"]).data
    lengths = sentence_lengths(tsvs, cfg)
    pooled = np.random.default_rng(POOL_SEED).choice(lengths, size=POOLED_SENTENCES, replace=True)
    lines = [
        f"{len(tsvs)} GENEA 2023 transcripts, {lengths.sum() / cfg.fps / 60:.1f} min of sentences, lengths "
        f"{lengths.min()}-{lengths.max()} frames (median {int(np.median(lengths))}) at {cfg.fps} fps; "
        f"batch {cfg.batch_size}, bucket factor {cfg.bucket_factor} "
        f"(bucket = {cfg.batch_size * cfg.bucket_factor} sentences); segmentation "
        f"{OmegaConf.to_container(cfg.segmentation)}, sentences under {cfg.min_sentence_frames} frames left out. "
        f"Pooled: the same lengths resampled with replacement to {POOLED_SENTENCES} sentences (seed {POOL_SEED}).",
        "",
        "| lengths | sentences | padding, bucketed | padding, random | bucketed / random "
        "| build epoch, bucketed (ms) | build epoch, random (ms) |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += table_rows("4 transcripts", lengths, cfg)
    lines += table_rows(f"pooled x{POOLED_SENTENCES}", pooled, cfg)
    return BenchReport("\n".join(lines))


if __name__ == "__main__":
    print(main())
