"""Resuming a run: which checkpoint `ckpt_path` means, and whether it fits the configured run.

`ckpt_path=last` is this run's own latest checkpoint (docs/training.md, "Resume"); a checkpoint whose weights
do not fit the configured net is refused with one line (`gesture.checkpoint.check_checkpoint_fits`),
and one whose model settings differ from this run's (a swept learning rate, dropout) is resumed with
a warning that names them, since the optimizer state, learning rate included, comes from the
checkpoint.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from gesture.checkpoint import saved_config
from gesture.errors import InputError

log = logging.getLogger(__name__)

# Settings compared between a checkpoint's config and the resuming run's.
COMPARED_SECTIONS = ("model", "data")


def resolve_ckpt_path(cfg: DictConfig, multirun: bool) -> str | None:
    """The checkpoint `cfg.ckpt_path` names: None, an existing file, or for `last` this run's own
    latest checkpoint.

    `last` is `checkpoints/last.ckpt` in this run's folder when there is one (a sweep job whose
    `hydra.sweep.dir` names an earlier sweep: job N resumes that sweep's job N). Otherwise a single
    run takes the newest `runs/*/checkpoints/last.ckpt` of its experiment (never a sweep job's); a
    sweep job starts from scratch (logged) when another job of its sweep has a last.ckpt (a killed
    sweep whose later jobs never ran, or were killed before their first epoch ended), and stops with
    an InputError saying how to name the sweep to resume when none has.
    """
    if cfg.ckpt_path is None:
        return None
    if cfg.ckpt_path != "last":
        path = Path(cfg.ckpt_path)
        if not path.is_file():
            raise InputError(f"ckpt_path={path}: no such checkpoint file")
        return str(path)
    own = Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"
    if own.is_file():
        return str(own)
    if multirun:
        return sweep_job_without_checkpoint(Path(cfg.paths.output_dir))
    runs = Path(cfg.paths.log_dir) / cfg.task_name / cfg.experiment_name / "runs"
    candidates = sorted(runs.glob("*/checkpoints/last.ckpt"), key=lambda p: p.stat().st_mtime)
    if not candidates:
        raise InputError(f"ckpt_path=last: no last.ckpt under {runs}")
    return str(candidates[-1])


def sweep_job_without_checkpoint(job_dir: Path) -> None:
    """None (this job starts from scratch, logged) when `ckpt_path=last` names no checkpoint for
    sweep job folder `job_dir` but another job of its sweep (the folder above) has a last.ckpt;
    InputError when none has, so the sweep is not one to resume."""
    sweep = job_dir.parent
    if not any(sweep.glob("*/checkpoints/last.ckpt")):
        raise InputError(
            f"ckpt_path=last in a sweep resumes each job from its own folder of the sweep named by "
            f"hydra.sweep.dir, but no job of {sweep} has a checkpoints/last.ckpt: name the sweep to resume "
            "with hydra.sweep.dir=<its multiruns/<time> folder>"
        )
    log.info(
        "ckpt_path=last: %s has no checkpoints/last.ckpt (the sweep stopped before this job trained an "
        "epoch): this job starts from scratch",
        job_dir,
    )


def changed_settings(saved: object, current: object, prefix: str) -> list[str]:
    """`key=current (checkpoint: saved)` for every leaf where two nested config dicts differ."""
    if isinstance(saved, dict) and isinstance(current, dict):
        return [
            change
            for key in sorted(saved.keys() | current.keys(), key=str)
            for change in changed_settings(saved.get(key), current.get(key), f"{prefix}.{key}")
        ]
    return [] if saved == current else [f"{prefix}={current} (checkpoint: {saved})"]


def warn_on_changed_settings(content: dict, run_config: dict, ckpt_path: str) -> None:
    """Log a warning naming the model and data settings in which `run_config` differs from the
    config the checkpoint was written with (paths and run folders are expected to differ)."""
    saved = saved_config(content)
    changes = [
        change
        for section in COMPARED_SECTIONS
        for change in changed_settings(saved.get(section), run_config.get(section), section)
        if not change.startswith(("data.root", "data.cache_dir"))
    ]
    if changes:
        log.warning(
            "resuming %s, whose settings differ from this run's: %s; the optimizer state (learning rate "
            "included) comes from the checkpoint",
            ckpt_path,
            "; ".join(changes[:8]) + (f"; ... ({len(changes) - 8} more)" if len(changes) > 8 else ""),
        )
