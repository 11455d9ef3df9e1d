"""`python -m gesture.demo` (what `make demo` runs): the whole journey on the embedded demo dataset.

1. train `+experiment=demo` (the demo dataset is generated under data/demo on first use);
2. generate BVH for the demo test split's speech with the best checkpoint;
3. render one video (generated beside natural, with the speech) and a contact sheet;
4. evaluate natural vs the demo model vs a mean-pose baseline: the GENEA objective table.

Everything lands in one folder, `outputs/demo/<time>/` unless `output=DIR` says otherwise
(conf/demo.yaml); `debug=true` shows tracebacks. Every other setting goes to the training, e.g.
`python -m gesture.demo trainer.max_epochs=5`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from gesture.cli import command
from gesture.config import compose_config
from gesture.errors import InputError
from gesture.files import ensure_dir

log = logging.getLogger(__name__)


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


def configured(config: str, overrides: Sequence[str], values: Mapping[str, object]) -> DictConfig:
    """`conf/<config>.yaml` composed with the Hydra `overrides`, then each dotted key of `values`
    set to its value as it is (a path needs no quoting)."""
    cfg = compose_config(config, list(overrides))
    for key, value in values.items():
        OmegaConf.update(cfg, key, value, merge=False)
    return cfg


def run_demo(output: Path, overrides: Sequence[str]) -> dict:
    """Train (with the training settings `overrides`), generate, render and evaluate under `output`;
    returns the evaluation results."""
    from gesture.evaluate import run as evaluate
    from gesture.generate import generate
    from gesture.train import train

    train_dir = output / "train"
    train_cfg = configured("train", ["+experiment=demo", *overrides], {"paths.output_dir": str(train_dir)})
    check_trains(train_cfg)
    train(train_cfg)
    (checkpoint,) = sorted((train_dir / "checkpoints").glob("epoch_*.ckpt"))[-1:]
    test_split = Path(train_cfg.data.root) / train_cfg.data.splits.test
    generated = output / "generated"
    generate(
        configured(
            "generate",
            [],
            {
                "checkpoint": str(checkpoint),
                "input": str(test_split / "wav"),
                "output": str(generated),
                "render": True,
                "natural": str(test_split / "bvh"),
                "paths.output_dir": str(output),
            },
        )
    )
    baseline = write_mean_pose_baseline(checkpoint, test_split / "bvh", output / "mean_pose")
    report = output / "report"
    results = evaluate(
        configured(
            "evaluate",
            [],
            {
                "natural": str(test_split / "bvh"),
                "generated": {"demo_model": str(generated), "mean_pose": str(baseline)},
                "output": str(report),
                "paths.output_dir": str(output),
            },
        )
    )
    print(f"checkpoint: {checkpoint}")
    print(f"generated BVH (open in Blender): {generated}")
    print(f"videos and contact sheets: {sorted(p.name for p in generated.glob('*.mp4'))} in {generated}")
    print(f"objective evaluation: {report / 'metrics.md'}")
    print(f"watch training: tensorboard --logdir {train_dir / 'tensorboard'}")
    return results


def training_overrides(overrides: Sequence[str]) -> list[str]:
    """The settings of the demo's command line that go to its training: all but `output`."""
    return [setting for setting in overrides if setting.lstrip("+~").partition("=")[0] != "output"]


@command("demo")
def main(cfg: DictConfig) -> dict:
    """`python -m gesture.demo`: the journey into `cfg.output`, trained with the command line's settings."""
    return run_demo(Path(str(cfg.output)), training_overrides(HydraConfig.get().overrides.task))


if __name__ == "__main__":
    main()
