"""How far int8 decoding is from float32 decoding for a trained checkpoint, on your own speech.

    python -m experiments.compare_decoding CHECKPOINT AUDIO_FILE_OR_DIR [--batch-size 16]

Generates every audio file with `decoder_weights=float32` and with `decoder_weights=int8` (CPU)
and prints, per file and over all files: the RMS difference of the pose features over their
per-feature standard deviation (the float32 motion's), the largest joint-position difference in
cm, the mean jerk of both (GENEA's jerk, cm/s^3, of every joint), their wall times, and how much a
file's int8 motion changes when it is decoded alone instead of in a batch.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from gesture.evaluation.metrics import per_joint_jerk
from gesture.inference import audio_inputs, load_generator
from gesture.motion import joint_positions

EXTENSIONS = ("wav", "flac", "ogg", "mp3", "m4a")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("audio", type=Path, help="an audio file or a folder of them")
    parser.add_argument("--batch-size", type=int, default=16)
    args = parser.parse_args()
    exact, int8 = load_generator(args.checkpoint), load_generator(args.checkpoint, decoder_weights="int8")
    paths = audio_inputs(args.audio, EXTENSIONS)
    features = [exact.audio_features(path) for path in paths]
    results, seconds = {}, {}
    for name, generator in (("float32", exact), ("int8", int8)):
        start = time.perf_counter()
        results[name] = [
            pose
            for first in range(0, len(features), args.batch_size)
            for pose in generator.generate_features(features[first : first + args.batch_size])
        ]
        seconds[name] = time.perf_counter() - start
    spread = np.concatenate(results["float32"]).std(axis=0) + 1e-8
    print(
        "| file | frames | RMS difference / std | largest joint difference (cm) | jerk float32 | jerk int8 |"
    )
    print("|---|---|---|---|---|---|")
    squares, jerks = [], {"float32": [], "int8": []}
    for path, reference, approximate in zip(paths, results["float32"], results["int8"], strict=True):
        difference = (approximate - reference) / spread
        squares.append((difference**2).ravel())
        positions = {
            "float32": joint_positions(exact.to_motion(reference)),
            "int8": joint_positions(int8.to_motion(approximate)),
        }
        for name, value in positions.items():
            jerks[name].append(per_joint_jerk(value, exact.fps).mean())
        largest = np.linalg.norm(positions["int8"] - positions["float32"], axis=-1).max()
        print(
            f"| {path.name} | {len(reference)} | {np.sqrt((difference**2).mean()):.4f} | {largest:.2f} | "
            f"{jerks['float32'][-1]:.1f} | {jerks['int8'][-1]:.1f} |"
        )
    alone = int8.generate_features(features[:1])[0]
    print(
        f"\nAll files: RMS difference / std {np.sqrt(np.concatenate(squares).mean()):.4f}; mean jerk "
        f"float32 {np.mean(jerks['float32']):.1f}, int8 {np.mean(jerks['int8']):.1f}; wall time float32 "
        f"{seconds['float32']:.2f} s, int8 {seconds['int8']:.2f} s ({seconds['float32'] / seconds['int8']:.2f}x). "
        f"{paths[0].name} decoded alone vs in its batch (int8): largest difference {np.abs(alone - results['int8'][0]).max():.2e}."
    )


if __name__ == "__main__":
    main()
