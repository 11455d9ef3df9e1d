"""`python -m gesture.synthetic output=DIR [minutes=M] [seed=S] [recording_minutes=R] [eval_recordings=N]`:
build the demo dataset (synthetic speech, transcripts and motion in the GENEA layout) in DIR, unless
it is there already for these settings (defaults: conf/synthetic.yaml); `debug=true` shows tracebacks.

The earlier form `python -m gesture.data.demo DIR --minutes M --seed S [--recording-minutes R]
[--eval-recordings N] [--debug]` works too, but a bare DIR that holds `=` is read as a setting:
write output=DIR then.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig

from gesture.cli import OptionForm, run_command
from gesture.synthetic.dataset import ensure_demo_dataset

OPTION_FORM = OptionForm(
    positional=("output",),
    options={
        "--minutes": "minutes",
        "--seed": "seed",
        "--recording-minutes": "recording_minutes",
        "--eval-recordings": "eval_recordings",
    },
)


def build(cfg: DictConfig, _passed_on: list[str]) -> Path:
    """Make sure `cfg.output` holds the demo dataset of `cfg`'s settings and print the folder."""
    root = ensure_demo_dataset(
        Path(str(cfg.output)),
        minutes=cfg.minutes,
        seed=cfg.seed,
        recording_minutes=cfg.recording_minutes,
        eval_recordings=cfg.eval_recordings,
    )
    print(root)
    return root


def main(argv: Sequence[str] | None = None) -> None:
    run_command("synthetic", build, argv, OPTION_FORM, usage=__doc__)


if __name__ == "__main__":
    main()
