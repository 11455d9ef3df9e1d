"""How far int8 decoding is from float32 decoding for a trained checkpoint, on your own speech.

    python -m experiments.compare_decoding CHECKPOINT AUDIO_FILE_OR_DIR [--batch-size 16]

Generates every audio file with `decoder_weights=float32` and with `decoder_weights=int8` (CPU),
in batches of `--batch-size` files, and prints which int8 path ran (8-bit activations on CPUs with
VNNI, 7-bit without) and, per file and over all files: the RMS difference of the pose features over
their per-feature standard deviation (the float32 motion's), the largest joint-position difference
in cm, the mean jerk of both (GENEA's jerk, cm/s^3, of every joint), and for both weights how much
the file's motion changes when it is decoded alone instead of in its batch (the largest
joint-position difference in cm: float rounding that differs with the batch size, which int8's
quantization steps can carry further). Wall times are those of the batched decodings.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from gesture.decoding.build import build_stepper, decoding_with
from gesture.evaluation.metrics import per_joint_jerk
from gesture.generation_files import audio_inputs
from gesture.generator import Generator, load_generator
from gesture.motion import joint_positions

EXTENSIONS = ("wav", "flac", "ogg", "mp3", "m4a")


def in_batches(generator: Generator, features: Sequence[np.ndarray], batch_size: int) -> list[np.ndarray]:
    """Raw pose features `(frames_i, pose_dim)` of every file, decoded `batch_size` files at a time."""
    return [
        pose
        for first in range(0, len(features), batch_size)
        for pose in generator.generate_features(features[first : first + batch_size])
    ]


def largest_joint_difference(generator: Generator, poses: np.ndarray, other: np.ndarray) -> float:
    """The largest distance (cm) between a joint of `poses` and of `other` (raw pose features) over
    all frames and joints."""
    first, second = (joint_positions(generator.to_motion(p)) for p in (poses, other))
    return float(np.linalg.norm(first - second, axis=-1).max())


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("audio", type=Path, help="an audio file or a folder of them")
    parser.add_argument("--batch-size", type=int, default=16)
    args = parser.parse_args()
    exact = load_generator(args.checkpoint)
    stepper = build_stepper(exact.net.decoder, "int8")
    generators = {"float32": exact, "int8": replace(exact, decoding=decoding_with(exact.net, stepper))}
    paths = audio_inputs(args.audio, EXTENSIONS)
    features = [exact.audio_features(path) for path in paths]
    batched, alone, seconds = {}, {}, {}
    for name, generator in generators.items():
        start = time.perf_counter()
        batched[name] = in_batches(generator, features, args.batch_size)
        seconds[name] = time.perf_counter() - start
        alone[name] = in_batches(generator, features, 1)
    print(
        f"int8 path: {stepper.activation_bits}-bit activations "
        f"({'the int8 kernel has VNNI here' if stepper.activation_bits == 8 else 'the int8 kernel has no VNNI path here'}); "
        f"batches of {args.batch_size} files\n"
    )
    print(
        "| file | frames | RMS difference / std | largest joint difference (cm) | jerk float32 | jerk int8 "
        "| alone vs in batch, int8 (cm) | alone vs in batch, float32 (cm) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    spread = np.concatenate(batched["float32"]).std(axis=0) + 1e-8
    squares, jerks, batch_effect = [], {"float32": [], "int8": []}, {"float32": [], "int8": []}
    for i, path in enumerate(paths):
        reference, approximate = batched["float32"][i], batched["int8"][i]
        squares.append((((approximate - reference) / spread) ** 2).ravel())
        for name, generator in generators.items():
            positions = joint_positions(generator.to_motion(batched[name][i]))
            jerks[name].append(per_joint_jerk(positions, exact.fps).mean())
            batch_effect[name].append(largest_joint_difference(generator, alone[name][i], batched[name][i]))
        print(
            f"| {path.name} | {len(reference)} | {np.sqrt(squares[-1].mean()):.4f} "
            f"| {largest_joint_difference(exact, approximate, reference):.2f} "
            f"| {jerks['float32'][-1]:.1f} | {jerks['int8'][-1]:.1f} "
            f"| {batch_effect['int8'][-1]:.3f} | {batch_effect['float32'][-1]:.3f} |"
        )
    print(
        f"\nAll files: RMS difference / std {np.sqrt(np.concatenate(squares).mean()):.4f}; mean jerk "
        f"float32 {np.mean(jerks['float32']):.1f}, int8 {np.mean(jerks['int8']):.1f}; wall time float32 "
        f"{seconds['float32']:.2f} s, int8 {seconds['int8']:.2f} s ({seconds['float32'] / seconds['int8']:.2f}x). "
        f"Decoded alone vs in its batch, largest joint difference over files: int8 "
        f"{max(batch_effect['int8']):.3f} cm, float32 {max(batch_effect['float32']):.3f} cm."
    )


if __name__ == "__main__":
    main()
