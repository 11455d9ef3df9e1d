"""Experiment: whole-recording generation against per-sentence generation, for each remedy of the
train/inference mismatch (issue: what users get is what we measure).

Each candidate is a demo training (`+experiment=demo`, 25 epochs) with its overrides, for every
seed; each trained `last.ckpt` is then decoded as `gesture.generate` decodes it (`load_generator`,
`Generator.generate_features`, whole recordings in encoder windows, one decoder state) under each
inference variant of the candidate (pre-roll frames, encoder window), and, as the reference, per
sentence: the recording cut into its transcript's sentences and the pauses between them, each piece
encoded alone, decoded by one continuous decoder over the file. Scores on the val and test
recordings' frames with motion (`gesture.training.whole_recordings`): L1 in units of the whole
training recordings' spread (one divisor for every candidate, as validation scores) and mean joint
distance (cm); the start of each file: frame-0 joint distance and the mean joint speed over
frames 0-3 (cm/s), beside natural motion's mean distance and 95th-percentile joint speed.

Run as `python -m experiments.whole_recording [--seeds 1234 7 42] [--epochs 25] [--only NAME ...]
[--out DIR]`: it writes `DIR/results.json` (every seed's value; trainings already in DIR are
reused) and prints the table that experiments/RESULTS.md holds. About 1-3 minutes per training on
2 cores: not part of `make bench`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import hydra
import numpy as np
import torch

from gesture.config import compose_config
from gesture.data.batching import SentenceSample
from gesture.generator import Generator, load_generator
from gesture.motion import from_pose_features, joint_positions
from gesture.training.whole_recordings import mean_scores, recording_pose_std, score_generated

SEEDS = (1234, 7, 42)
EPOCHS = 25
PREROLL = 30
SPLITS = ("val", "test")


@dataclass(frozen=True)
class Candidate:
    """A training (`overrides` of `+experiment=demo`) and its inference variants: name -> net
    settings set on the loaded generator (`preroll_frames`, `encoder_window`)."""

    name: str
    overrides: tuple[str, ...]
    variants: dict[str, dict] = field(default_factory=dict)


CANDIDATES = (
    Candidate(
        "sentences (today)",
        ("data.training_samples=sentences", "model.encoder_window=900"),
        {
            "whole file": {"preroll_frames": 0},
            f"whole file, pre-roll {PREROLL}": {"preroll_frames": PREROLL},
            "whole file, encoder_window 150": {
                "encoder_window": 150,
                "encoder_overlap": 75,
                "preroll_frames": 0,
            },
        },
    ),
    Candidate(
        "crops 900, batch 2",
        (
            "data.training_samples=crops",
            "data.crop_frames=900",
            "model.encoder_window=900",
            "data.batch_size=2",
        ),
        {"whole file": {"preroll_frames": 0}, f"whole file, pre-roll {PREROLL}": {"preroll_frames": PREROLL}},
    ),
    Candidate(
        "crops 300, window 300",
        ("data.training_samples=crops", "data.crop_frames=300", "model.encoder_window=300"),
        {"whole file": {"preroll_frames": 0}, f"whole file, pre-roll {PREROLL}": {"preroll_frames": PREROLL}},
    ),
    Candidate(
        "crops 300, window 300, curriculum to cap at 0.8 of the epochs",
        (
            "data.training_samples=crops",
            "data.crop_frames=300",
            "model.encoder_window=300",
            "callbacks.curriculum.reach_cap_at=0.8",
        ),
        {f"whole file, pre-roll {PREROLL}": {"preroll_frames": PREROLL}},
    ),
)


def slug(candidate: Candidate) -> str:
    """The candidate's folder name."""
    return "".join(ch if ch.isalnum() else "_" for ch in candidate.name)


def train_candidate(candidate: Candidate, seed: int, epochs: int, folder: Path) -> Path:
    """`last.ckpt` of the candidate's demo training with `seed` under `folder` (trained unless it is there)."""
    checkpoint = folder / "checkpoints" / "last.ckpt"
    if checkpoint.is_file():
        return checkpoint
    command = [
        sys.executable, "-m", "gesture.train", "+experiment=demo", f"seed={seed}",
        f"trainer.max_epochs={epochs}", f"hydra.run.dir={folder}", "logger=csv",
        "callbacks.progress_bar.refresh_rate=0", *candidate.overrides,
    ]  # fmt: skip
    print("training:", " ".join(command[2:]), flush=True)
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return checkpoint


def demo_datamodule():
    """The demo DataModule (sentences), set up: its val/test recordings and sentences."""
    cfg = compose_config("train", ["+experiment=demo", "paths.output_dir=unused"])
    datamodule = hydra.utils.instantiate(cfg.data)
    datamodule.setup("fit")
    return datamodule


def per_sentence_features(
    generator: Generator, recording: SentenceSample, spans: list[tuple[int, int]]
) -> np.ndarray:
    """Raw pose features of a recording generated per sentence: the recording cut at the sentence
    `spans` (and the pauses between them), each piece encoded alone, one decoder over the file."""
    cuts = sorted({0, recording.length, *(s for span in spans for s in span)})
    pieces = [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
    with torch.inference_mode():
        encoding = torch.cat([generator.encode(np.array(recording.audio[a:b])) for a, b in pieces])
        encoding = generator.net.with_preroll(encoding[None])
        start = encoding.new_zeros(1, generator.net.decoder.pose_dim)
        poses = generator.decoding(encoding, start)[0, generator.net.preroll_frames :]
        return (poses * generator.pose_std + generator.pose_mean).cpu().numpy()


def start_of_file(
    generator: Generator, recording: SentenceSample, generated: np.ndarray
) -> tuple[float, float]:
    """`(frame-0 joint distance cm, mean joint speed over frames 0-3 cm/s)` of generated features."""
    joints = generator.pose_joints
    motion = generator.to_motion(generated[:5])
    natural = from_pose_features(np.asarray(recording.poses[:5]), generator.template, joints=joints)
    positions = joint_positions(motion, joints=joints)
    frame0 = float(np.linalg.norm(positions[0] - joint_positions(natural, joints=joints)[0], axis=-1).mean())
    speed = float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).mean() * generator.fps)
    return frame0, speed


def natural_reference(generator: Generator, recordings: list[SentenceSample]) -> tuple[float, float]:
    """Natural motion's `(95th-percentile joint speed, mean joint speed over frames 0-3)`, cm/s."""
    speeds, starts = [], []
    for recording in recordings:
        motion = from_pose_features(
            np.asarray(recording.poses), generator.template, joints=generator.pose_joints
        )
        positions = joint_positions(motion, joints=generator.pose_joints)
        speed = np.linalg.norm(np.diff(positions, axis=0), axis=-1) * generator.fps
        speeds.append(speed.ravel())
        starts.append(speed[:4].mean())
    return float(np.percentile(np.concatenate(speeds), 95)), float(np.mean(starts))


def evaluate(checkpoint: Path, candidate: Candidate, datamodule) -> dict:
    """Every inference variant's and the per-sentence reference's scores of one checkpoint."""
    results = {}
    spans: dict[str, list[tuple[int, int]]] = {}
    for split in SPLITS:
        for sample in datamodule.datasets[split].samples:
            spans.setdefault(sample.recording, []).append((sample.start, sample.end))
    # One divisor for every candidate: the spread of the whole training recordings.
    pose_std = recording_pose_std(datamodule.recordings["train"], datamodule.hparams.std_floor)
    variants = dict(candidate.variants)
    variants["per sentence"] = {"preroll_frames": 0}
    variants[f"per sentence, pre-roll {PREROLL}"] = {"preroll_frames": PREROLL}
    for variant, settings in variants.items():
        generator = load_generator(checkpoint)
        for key, value in settings.items():
            setattr(generator.net, key, value)
        row = {}
        for split in SPLITS:
            recordings = datamodule.evaluation_recordings(split)
            if variant.startswith("per sentence"):
                generated = [
                    per_sentence_features(generator, r, spans.get(r.recording, [])) for r in recordings
                ]
            else:
                generated = generator.generate_features([np.array(r.audio) for r in recordings])
            scores = [
                score_generated(generator, r, g, pose_std) for r, g in zip(recordings, generated, strict=True)
            ]
            l1, joint_cm = mean_scores(scores)
            starts = np.array(
                [start_of_file(generator, r, g) for r, g in zip(recordings, generated, strict=True)]
            )
            row[split] = {
                "l1": l1,
                "joint_cm": joint_cm,
                "frame0_cm": float(starts[:, 0].mean()),
                "start_speed_cm_s": float(starts[:, 1].mean()),
            }
        results[variant] = row
    return results


def summary(values: list[float]) -> str:
    """`mean ± std (v1, v2, ...)` with the sample standard deviation."""
    array = np.array(values)
    spread = array.std(ddof=1) if len(array) > 1 else 0.0
    return f"{array.mean():.4f} ± {spread:.4f} ({', '.join(f'{v:.4f}' for v in array)})"


def table(results: dict, seeds: list[int]) -> str:
    """The markdown table of `results[candidate][seed][variant][split][measure]`."""
    lines = [
        "| training | decoding | val L1 | test L1 | val joint cm | test joint cm | frame-0 cm (val) | speed 0-3 cm/s (val) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, by_seed in results.items():
        runs = [by_seed[str(seed)] for seed in seeds if str(seed) in by_seed]
        for variant in runs[0]:
            cells = [
                summary([run[variant][split][measure] for run in runs])
                for measure, split in (
                    ("l1", "val"),
                    ("l1", "test"),
                    ("joint_cm", "val"),
                    ("joint_cm", "test"),
                )
            ]
            start = [
                f"{np.mean([run[variant]['val'][m] for run in runs]):.2f}"
                for m in ("frame0_cm", "start_speed_cm_s")
            ]
            lines.append(f"| {name} | {variant} | " + " | ".join(cells + start) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS))
    parser.add_argument("--epochs", type=int, default=EPOCHS)
    parser.add_argument("--only", nargs="*", help="candidate names to run (default: all)")
    parser.add_argument("--out", type=Path, default=Path("outputs/whole_recording"))
    parser.add_argument("--table", action="store_true", help="print the table of the results file only")
    parser.add_argument("--results", type=Path, help="the results file (default: DIR/results.json)")
    args = parser.parse_args()
    results_path = args.results or args.out / "results.json"
    results = json.loads(results_path.read_text()) if results_path.is_file() else {}
    datamodule = demo_datamodule()
    candidates = [c for c in CANDIDATES if not args.only or c.name in args.only]
    for candidate in [] if args.table else candidates:
        for seed in args.seeds:
            checkpoint = train_candidate(candidate, seed, args.epochs, args.out / slug(candidate) / str(seed))
            results.setdefault(candidate.name, {})[str(seed)] = evaluate(checkpoint, candidate, datamodule)
            results_path.parent.mkdir(parents=True, exist_ok=True)
            results_path.write_text(json.dumps(results, indent=1))
    generator = load_generator(
        args.out / slug(candidates[0]) / str(args.seeds[0]) / "checkpoints" / "last.ckpt"
    )
    natural = {
        split: natural_reference(generator, datamodule.evaluation_recordings(split)) for split in SPLITS
    }
    print(table(results, args.seeds))
    for split, (p95, start) in natural.items():
        print(
            f"natural motion ({split}): 95th-percentile joint speed {p95:.2f} cm/s, frames 0-3 {start:.2f} cm/s"
        )


if __name__ == "__main__":
    main()
