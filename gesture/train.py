"""`python -m gesture.train +experiment=NAME [overrides]`: compose the config, fit, report.

Returns the best value of `optimized_metric` (the kept checkpoint's score) so that Hydra sweepers
(e.g. Optuna) can optimise it. `ckpt_path` resolution, and whether a checkpoint fits the configured
net: `gesture.checkpoint`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import hydra
import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.pytorch import Callback
from lightning.pytorch.callbacks import DeviceStatsMonitor, LearningRateMonitor
from lightning.pytorch.loggers import TensorBoardLogger
from omegaconf import DictConfig, OmegaConf

from gesture.checkpoint import check_checkpoint_fits, resolve_ckpt_path, warn_on_changed_settings
from gesture.cli import command
from gesture.config import check_config_moved_keys
from gesture.data.datamodule import GestureDataModule
from gesture.errors import InputError
from gesture.slurm import lightning_plugins, requeued_job_checkpoint
from gesture.training.figures import FreeRunFigure

log = logging.getLogger(__name__)

# Callbacks that write only to a logger (Lightning stops a fit that has the first two and no logger).
LOGGER_CALLBACKS = (LearningRateMonitor, DeviceStatsMonitor, FreeRunFigure)


def check_accelerator(accelerator: str | None, devices: object = None) -> None:
    """InputError when the trainer asks for a GPU (`gpu`/`cuda`) on a machine without a CUDA device,
    or, on GPUs (also through `auto` where a CUDA device is present), for more GPUs (an int
    `devices`) or other GPU indices (a list, or a string such as "0,3") than the machine has."""
    if accelerator == "auto" and torch.cuda.is_available():
        accelerator = "gpu"
    if accelerator not in ("gpu", "cuda"):
        return
    if not torch.cuda.is_available():
        raise InputError(
            f"trainer.accelerator={accelerator} asked for, but no CUDA device is available "
            f"(torch {torch.__version__}); use trainer=cpu (or trainer.accelerator=auto)"
        )
    count = torch.cuda.device_count()
    if isinstance(devices, str):  # Lightning's spellings: "auto", "-1", "2" (a count), "0,3" (indices)
        if "," in devices:
            devices = [int(index) for index in devices.split(",") if index.strip()]
        elif devices.strip().isdigit():
            devices = int(devices)
    indices = isinstance(devices, Sequence) and not isinstance(devices, str)
    if (isinstance(devices, int) and devices > count) or (indices and any(int(i) >= count for i in devices)):
        raise InputError(
            f"trainer.devices={devices} asked for, but this machine has {count} CUDA device(s) "
            f"(indices 0 to {count - 1}); set trainer.devices to fit"
        )


def is_multirun() -> bool:
    """Whether this process runs a job of a Hydra sweep (`-m`, or a config that sets hydra.mode)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def check_stages(cfg: DictConfig) -> None:
    """InputError when `train`/`test`/`ckpt_path` ask for nothing or for a test without a model."""
    if not cfg.train and not cfg.test:
        raise InputError("train=false test=false: nothing to do (set train=true and/or test=true)")
    if not cfg.train and cfg.ckpt_path is None:
        raise InputError(
            "train=false test=true tests a trained checkpoint: name it with ckpt_path=PATH (or ckpt_path=last)"
        )


def check_test_split(datamodule: GestureDataModule) -> None:
    """InputError before any training when `test=true` cannot be scored: the test split is not
    configured, or some of its recordings have no motion (GENEA's `tst/` has no BVH)."""
    splits = datamodule.hparams.splits
    if "test" not in splits:
        raise InputError("test=true: data.splits has no test split")
    scan = datamodule.layout.scan(datamodule.root, splits, "test", require_motion=False)
    without = [r for r in scan.recordings if r.motion is None]
    if without:
        raise InputError(
            f"{scan.source}: test=true scores generation against natural motion, but {len(without)} of "
            f"{len(scan.recordings)} recording(s) have no {scan.pattern('motion')} (GENEA's tst/ has none); leave test "
            f"off and write BVH for its speech with python -m gesture.generate checkpoint=... "
            f"input={without[0].audio.parent}"
        )


def best_score(trainer: L.Trainer, metric: str) -> float | None:
    """The best value of `metric` that a checkpoint callback monitoring it kept (the score of the
    kept checkpoint, also across a resume); None when none monitors it or nothing was scored yet."""
    for callback in trainer.checkpoint_callbacks:
        if getattr(callback, "monitor", None) == metric and callback.best_model_score is not None:
            return float(callback.best_model_score)
    return None


def usable_callbacks(callbacks: list[Callback], has_logger: bool) -> list[Callback]:
    """`callbacks` without those that write only to a logger (`LOGGER_CALLBACKS`) when there is none
    (e.g. `logger=none`), each one left out named in an info line."""
    if has_logger:
        return callbacks
    for callback in callbacks:
        if isinstance(callback, LOGGER_CALLBACKS):
            log.info("no logger: %s left out (it writes only to a logger)", type(callback).__name__)
    return [callback for callback in callbacks if not isinstance(callback, LOGGER_CALLBACKS)]


def train(cfg: DictConfig, multirun: bool = False) -> dict[str, float]:
    """Fit and/or test the model described by `cfg` (`multirun`: this is a sweep job); returns the
    logged metrics, with `optimized_metric` the best score of the kept checkpoint (what a sweep
    ranks jobs by), not the last epoch's value."""
    check_config_moved_keys(cfg)
    check_stages(cfg)
    L.seed_everything(cfg.seed, workers=True)
    datamodule = hydra.utils.instantiate(cfg.data, seed=cfg.seed)
    datamodule.check_root()
    if cfg.test:
        check_test_split(datamodule)
    ckpt_path = requeued_job_checkpoint(Path(cfg.paths.output_dir)) or resolve_ckpt_path(cfg, multirun)
    if OmegaConf.select(cfg, "model.decoder.pose_dim") is None:  # data.pose_joints=all: the data's width
        OmegaConf.update(cfg, "model.decoder.pose_dim", datamodule.pose_dim)
    model = hydra.utils.instantiate(cfg.model)
    model.run_config = OmegaConf.to_container(cfg, resolve=True)
    parameters = sum(p.numel() for p in model.net.parameters())
    log.info("net: %.2f M parameters", parameters / 1e6)
    loggers = [hydra.utils.instantiate(c) for c in (cfg.get("logger") or {}).values()]
    callbacks = usable_callbacks(
        [hydra.utils.instantiate(c) for c in (cfg.get("callbacks") or {}).values()], bool(loggers)
    )
    check_accelerator(cfg.trainer.get("accelerator"), cfg.trainer.get("devices"))
    trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers or False, **lightning_plugins(cfg.trainer)
    )
    metrics: dict[str, float] = {}
    if cfg.train:
        if ckpt_path is not None:
            warn_on_changed_settings(
                check_checkpoint_fits(model, ckpt_path, "resume"), model.run_config, ckpt_path
            )
        trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt_path)
        metrics = {k: float(v) for k, v in trainer.callback_metrics.items()}
        best = best_score(trainer, cfg.optimized_metric)
        if best is not None:
            metrics[cfg.optimized_metric] = best
    tested: str | None = None
    if cfg.test:
        if cfg.train:
            kept = trainer.checkpoint_callback.best_model_path if trainer.checkpoint_callback else ""
            tested = kept or None
        else:
            check_checkpoint_fits(model, ckpt_path, "test")
            tested = ckpt_path
        trainer.test(model, datamodule=datamodule, ckpt_path=tested)
        metrics.update({k: float(v) for k, v in trainer.callback_metrics.items()})
    if trainer.is_global_zero:
        report_outputs(cfg, trainer, metrics, tested)
    return metrics


def report_outputs(
    cfg: DictConfig, trainer: L.Trainer, metrics: dict[str, float], tested: str | None
) -> None:
    """Print the score a sweep gets, the checkpoints this run kept and wrote (after training), the
    checkpoint it tested (`tested`, None for none or the last weights in memory), and where the logs are."""
    if cfg.optimized_metric in metrics:
        print(f"{cfg.optimized_metric} (best): {metrics[cfg.optimized_metric]:.6g}")
    checkpoint = trainer.checkpoint_callback
    if cfg.train and checkpoint is not None:
        last = Path(checkpoint.dirpath) / "last.ckpt"
        if checkpoint.best_model_path:
            print(f"best checkpoint: {checkpoint.best_model_path}")
        if last.is_file():
            print(f"last checkpoint: {last}")
    if tested is not None:
        print(f"tested checkpoint: {tested}")
    for logger in trainer.loggers:
        print(f"{type(logger).__name__} logs: {logger.log_dir}")
    if any(isinstance(logger, TensorBoardLogger) for logger in trainer.loggers):
        print(f"watch: tensorboard --logdir {cfg.paths.log_dir}")


@command("train")
def main(cfg: DictConfig) -> float | None:
    """`python -m gesture.train`: train as `cfg` says; the best `optimized_metric`, for a sweep."""
    return train(cfg, is_multirun()).get(cfg.optimized_metric)


if __name__ == "__main__":
    main()
