"""Benchmark: raw-space FGD, the exact low-rank route against the dense pytorch-fid formula.

Run as `python -m experiments.bench_fgd`. Both take the same normalised chunks of synthetic smooth
motion (sinusoids plus drift per joint). The dense formula (`np.cov`, `scipy.linalg.sqrtm` of the
covariance product, an eps offset when it is singular) is timed at a size where it is feasible;
at GENEA 2022's full size (58 joints, 40 one-minute files, n = 30 / 60 / 90 frames: up to 15,660
columns) only the low-rank route is timed, and the dense one's time is extrapolated by the cube of
the width from the measured one.
"""

from __future__ import annotations

import time

import numpy as np
from scipy import linalg

from experiments.targets import BenchReport, Target
from gesture.evaluation.frechet import frechet_distance_of_samples, make_chunks

JOINTS = 58
FPS = 30
COMPARE_FRAMES = 10  # chunk length of the dense comparison: 10 x 174 = 1,740 columns
COMPARE_FILES = 4  # 4 files of 20 s: 472 chunks of 10 frames each side, fewer than the columns
COMPARE_SECONDS = 20
FULL_FILES = 40  # GENEA 2022's test split: 40 files of 1 min
FULL_SECONDS = 60
FULL_LENGTHS = (30, 60, 90)
QUICK = {"full_files": 10, "full_lengths": (30,)}
"""`main`'s sizes in `make bench-quick`."""
AGREEMENT_TARGET = 1e-4
"""Relative difference to the dense formula must stay below this."""
SPEED_UP_TARGET = 10.0
"""The low-rank route should be at least this many times faster at the comparison size."""


def synthetic_files(rng: np.random.Generator, files: int, frames: int, scale: float) -> list[np.ndarray]:
    """`files` arrays `(frames, JOINTS, 3)`: per-joint sinusoids of random phase and rate, plus drift."""
    t = np.arange(frames)[:, None, None] / FPS
    result = []
    for _ in range(files):
        phase = rng.uniform(0, 2 * np.pi, size=(1, JOINTS, 3))
        rate = rng.uniform(0.2, 2.0, size=(1, JOINTS, 3))
        drift = np.cumsum(rng.normal(scale=0.1, size=(frames, JOINTS, 3)), axis=0)
        result.append(scale * np.sin(2 * np.pi * rate * t + phase) + drift)
    return result


def dense_pytorch_fid(a: np.ndarray, b: np.ndarray, eps: float = 1e-6) -> float:
    """The organisers' formula on samples `(n, dims)`: dense covariances and `sqrtm` of their product."""
    cov_a, cov_b = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    root = linalg.sqrtm(cov_a @ cov_b)
    if not np.isfinite(root).all():
        offset = np.eye(cov_a.shape[0]) * eps
        root = linalg.sqrtm((cov_a + offset) @ (cov_b + offset))
    diff = a.mean(axis=0) - b.mean(axis=0)
    return float(diff @ diff + np.trace(cov_a) + np.trace(cov_b) - 2 * np.trace(root.real))


def timed(function, *args) -> tuple[float, float]:
    """(result, wall seconds) of one call."""
    start = time.perf_counter()
    result = function(*args)
    return result, time.perf_counter() - start


def flat_chunks(files: list[np.ndarray], length: int) -> np.ndarray:
    """Chunks `(n, length * dims)` float32 at stride length // 2, normalised by unit statistics."""
    dims = 3 * JOINTS
    chunks = make_chunks(files, length, length // 2, np.zeros(dims), np.full(dims, 10.0))
    return chunks.reshape(chunks.shape[0], -1)


def main(full_files: int = FULL_FILES, full_lengths: tuple[int, ...] = FULL_LENGTHS) -> BenchReport:
    """Time both routes at the comparison size, the low-rank one at full size (`full_files` files of
    FULL_SECONDS, chunks of each of `full_lengths` frames); a Markdown table."""
    rng = np.random.default_rng(0)
    frames = COMPARE_SECONDS * FPS
    natural = flat_chunks(synthetic_files(rng, COMPARE_FILES, frames, 5.0), COMPARE_FRAMES)
    generated = flat_chunks(synthetic_files(rng, COMPARE_FILES, frames, 4.0), COMPARE_FRAMES)
    exact, exact_s = timed(frechet_distance_of_samples, generated, natural)
    dense, dense_s = timed(dense_pytorch_fid, generated.astype(np.float64), natural.astype(np.float64))
    relative = abs(exact - dense) / abs(dense)
    width = natural.shape[1]
    lines = [
        f"Comparison: {natural.shape[0]} natural and {generated.shape[0]} generated chunks of "
        f"{COMPARE_FRAMES} frames x {3 * JOINTS} columns ({width} wide); FGD {exact:.4f} (low-rank) vs "
        f"{dense:.4f} (dense), relative difference {relative:.1e}.",
        "",
        "| chunk length | columns | chunks (natural / generated) | low-rank (s) | dense (s) | speed-up |",
        "|---|---|---|---|---|---|",
        f"| {COMPARE_FRAMES} | {width} | {natural.shape[0]} / {generated.shape[0]} | {exact_s:.3f} | "
        f"{dense_s:.2f} | {dense_s / exact_s:.0f}x |",
    ]
    full_frames = FULL_SECONDS * FPS
    natural_files = synthetic_files(rng, full_files, full_frames, 5.0)
    generated_files = synthetic_files(rng, full_files, full_frames, 4.0)
    for length in full_lengths:
        a, b = flat_chunks(generated_files, length), flat_chunks(natural_files, length)
        _, seconds = timed(frechet_distance_of_samples, a, b)
        estimate = dense_s * (a.shape[1] / width) ** 3
        lines.append(
            f"| {length} | {a.shape[1]} | {b.shape[0]} / {a.shape[0]} | {seconds:.2f} | "
            f"~{estimate / 60:.0f} min (extrapolated) | ~{estimate / seconds:.0f}x |"
        )
    targets = [
        Target(
            "raw FGD, low-rank vs dense formula, relative difference", relative, AGREEMENT_TARGET, "{:.1e}"
        ),
        Target(
            f"raw FGD at {width} columns, speed-up over dense sqrtm",
            dense_s / exact_s,
            SPEED_UP_TARGET,
            "{:.0f}x",
            higher_is_better=True,
        ),
    ]
    return BenchReport("\n".join(lines), targets)


if __name__ == "__main__":
    print(main())
