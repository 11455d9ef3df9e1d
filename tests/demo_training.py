"""Running the real training command on the demo dataset from tests (shared by several test files)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from gesture.checkpoint import build_module, read_checkpoint
from gesture.training.module import GestureModule

REPO = Path(__file__).resolve().parents[1]
# Shorter than the shipped demo (more data and epochs) so the suite stays within its time budget.
TEST_EPOCHS = 15
# A net small enough that a training epoch takes a second (for tests of behaviour, not of learning).
TINY_NET = [
    "model.decoder.hidden_size=16", "model.encoder.model_dim=16", "model.encoder.num_heads=2",
    "model.encoder.key_dim=8", "model.encoder.value_dim=8", "model.decoder.pose_embedding_dim=16",
    "model.encoder.feedforward_dim=32",
]  # fmt: skip
# The session's demo dataset (tests/conftest.py `demo_dataset`): the builder then finds it complete.
DEMO_MINUTES = 2.0


def train_command(
    log_dir: Path, demo_dataset: Path, cache: Path, *overrides: str, multirun: bool = False
) -> list[str]:
    return [
        sys.executable, "-m", "gesture.train", *(["-m"] if multirun else []), "+experiment=demo",
        f"paths.log_dir={log_dir}", f"data.root={demo_dataset}", f"data.cache_dir={cache}",
        f"data.builder.minutes={DEMO_MINUTES}", f"trainer.max_epochs={TEST_EPOCHS}", "data.val_recordings=1",
        *overrides,
    ]  # fmt: skip


def environment() -> dict[str, str]:
    """Unbuffered output and one thread: small nets step faster without thread hand-offs, and the
    test machine may be shared."""
    return {**os.environ, "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1"}


def run(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    env = environment()
    return subprocess.run(command, cwd=REPO, capture_output=True, text=True, env=env, timeout=900, **kwargs)


def train_demo(log_dir: Path, demo_dataset: Path, *overrides: str) -> str:
    """Train `+experiment=demo` into `log_dir` (cache beside it); returns the command's stdout."""
    done = run(train_command(log_dir, demo_dataset, log_dir.parent / f"{log_dir.name}_cache", *overrides))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout


def best_checkpoint(log_dir: Path) -> Path:
    """The best (by val/recording_l1) checkpoint of the one run under `log_dir`."""
    (checkpoint,) = log_dir.glob("train/*/runs/*/checkpoints/epoch_*.ckpt")
    return checkpoint


def load_module(path: Path) -> GestureModule:
    """The trained module of the checkpoint at `path` on the CPU, restored as Lightning restores it:
    weights loaded, and what `on_load_checkpoint` takes (pose joints, template, run config) taken."""
    checkpoint = read_checkpoint(path)
    module = build_module(checkpoint, path)
    module.on_load_checkpoint(checkpoint)
    return module
