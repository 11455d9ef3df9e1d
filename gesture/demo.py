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
from omegaconf import DictConfig

from gesture.cli import OptionForm, compose_or_exit, override_value, run_command
from gesture.errors import InputError
from gesture.files import ensure_dir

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
    ensure_dir(output_dir, "mean-pose baseline folder")
    for natural in sorted(natural_dir.glob("*.bvh")):
        frames = read_bvh(natural).num_frames
        write_motion(generator.to_motion(np.tile(mean, (frames, 1))), output_dir / natural.name)
    return output_dir


def check_trains(train_cfg: DictConfig) -> None:
    """InputError when the training settings train no epoch (no checkpoint to generate with)."""
    if train_cfg.trainer.get("max_epochs") == 0:
        raise InputError(
            "trainer.max_epochs=0: the demo generates with a trained checkpoint, so it needs at least 1"
        )


def run_demo(output: Path, overrides: list[str], debug: bool = False) -> dict:
    """Train (with the training settings `overrides`), generate, render and evaluate under `output`;
    returns the evaluation results. A setting Hydra refuses is one line (exit 1); `debug`: its traceback."""
    from gesture.evaluate import run as evaluate
    from gesture.generate import generate
    from gesture.train import train

    def composed(config: str, settings: dict[str, object], *given: str) -> DictConfig:
        quoted = [f"{key}={override_value(value)}" for key, value in settings.items()]
        return compose_or_exit(config, [*quoted, *given], debug)

    train_dir = output / "train"
    train_cfg = composed("train", {"paths.output_dir": train_dir}, "+experiment=demo", *overrides)
    check_trains(train_cfg)
    train(train_cfg)
    (checkpoint,) = sorted((train_dir / "checkpoints").glob("epoch_*.ckpt"))[-1:]
    test_split = Path(train_cfg.data.root) / train_cfg.data.splits.test
    generated = output / "generated"
    generate(
        composed(
            "generate",
            {
                "checkpoint": checkpoint,
                "input": test_split / "wav",
                "output": generated,
                "render": "true",
                "natural": test_split / "bvh",
                "paths.output_dir": output,
            },
        )
    )
    baseline = write_mean_pose_baseline(checkpoint, test_split / "bvh", output / "mean_pose")
    report = output / "report"
    runs = f"{{demo_model: {override_value(generated)}, mean_pose: {override_value(baseline)}}}"
    results = evaluate(
        composed(
            "evaluate",
            {"natural": test_split / "bvh", "output": report, "paths.output_dir": output},
            f"generated={runs}",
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
        lambda cfg, training: run_demo(Path(str(cfg.output)), training, bool(cfg.debug)),
        argv,
        OPTION_FORM,
        usage=__doc__,
        passes_on=True,
    )


if __name__ == "__main__":
    main()
