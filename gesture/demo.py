"""`python -m gesture.demo` (what `make demo` runs): the whole journey on the embedded demo dataset.

1. train `+experiment=demo` (the demo dataset is generated under data/demo on first use);
2. generate BVH for the demo test split's speech with the best checkpoint;
3. render one video (generated beside natural, with the speech) and a contact sheet;
4. evaluate natural vs the demo model vs a mean-pose baseline: the GENEA objective table.

Everything lands in one folder, `outputs/demo/<time>/` unless `output=DIR` says otherwise
(conf/demo.yaml); `debug=true` shows tracebacks. Settings of any other key go to the training,
e.g. `python -m gesture.demo trainer.max_epochs=5`. The earlier `--output DIR` and `--debug` work too.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gesture.cli import OptionForm, run_command
from gesture.config import compose_config

log = logging.getLogger(__name__)

OPTION_FORM = OptionForm(options={"--output": "output"})
"""The command line's earlier form: `--output DIR`."""


def write_mean_pose_baseline(checkpoint: Path, natural_dir: Path, output_dir: Path) -> Path:
    """For every natural BVH, a BVH of the same length that holds the training mean pose."""
    from gesture.generation_files import write_motion
    from gesture.generator import load_generator
    from gesture.motion import read_bvh

    generator = load_generator(checkpoint)
    mean = generator.pose_mean.cpu().numpy()
    output_dir.mkdir(parents=True, exist_ok=True)
    for natural in sorted(natural_dir.glob("*.bvh")):
        frames = read_bvh(natural).num_frames
        write_motion(generator.to_motion(np.tile(mean, (frames, 1))), output_dir / natural.name)
    return output_dir


def run_demo(output: Path, overrides: list[str]) -> dict:
    """Train, generate, render and evaluate under `output`; returns the evaluation results."""
    from gesture.evaluate import run as evaluate
    from gesture.generate import generate
    from gesture.train import train

    train_dir = output / "train"
    train_cfg = compose_config("train", ["+experiment=demo", f"paths.output_dir={train_dir}", *overrides])
    train(train_cfg)
    (checkpoint,) = sorted((train_dir / "checkpoints").glob("epoch_*.ckpt"))[-1:]
    test_split = Path(train_cfg.data.root) / train_cfg.data.splits.test
    generated = output / "generated"
    generate(
        compose_config(
            "generate",
            [
                f"checkpoint={checkpoint}",
                f"input={test_split / 'wav'}",
                f"output={generated}",
                "render=true",
                f"natural={test_split / 'bvh'}",
                f"paths.output_dir={output}",
            ],
        )
    )
    baseline = write_mean_pose_baseline(checkpoint, test_split / "bvh", output / "mean_pose")
    report = output / "report"
    results = evaluate(
        compose_config(
            "evaluate",
            [
                f"natural={test_split / 'bvh'}",
                f"generated={{demo_model: {generated}, mean_pose: {baseline}}}",
                f"output={report}",
                f"paths.output_dir={output}",
            ],
        )
    )
    print(f"checkpoint: {checkpoint}")
    print(f"generated BVH (open in Blender): {generated}")
    print(f"videos and contact sheets: {sorted(p.name for p in generated.glob('*.mp4'))} in {generated}")
    print(f"objective evaluation: {report / 'metrics.md'}")
    print(f"watch training: tensorboard --logdir {train_dir / 'tensorboard'}")
    return results


def main(argv: Sequence[str] | None = None) -> None:
    run_command(
        "demo",
        lambda cfg, training: run_demo(Path(str(cfg.output)), training),
        argv,
        OPTION_FORM,
        usage=__doc__,
        passes_on=True,
    )


if __name__ == "__main__":
    main()
