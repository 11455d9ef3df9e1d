"""The Hydra launcher of `hydra/launcher=slurm` and `slurm_gpu` (conf/hydra/launcher/): the submitit
SLURM launcher of hydra-submitit-launcher (the `slurm` extra), with a refused submission and a job
that ends without a result each told in one line, exit status 2 (`gesture.slurm`).

Hydra instantiates launchers from the `hydra_plugins` package only, and imports every module in it
at start, also where the extra is not installed: submitit is imported when a launcher is made."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hydra.core.utils import JobReturn
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig


class GestureSlurmLauncher(Launcher):
    """hydra-submitit-launcher's SlurmLauncher (made with the same `params`), whose failures
    `gesture.slurm.launch_reporting_failures` reports."""

    def __init__(self, **params: Any) -> None:
        from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher

        self.submitit = SlurmLauncher(**params)
        self.config: DictConfig | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.submitit.setup(hydra_context=hydra_context, task_function=task_function, config=config)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        from gesture.slurm import launch_reporting_failures

        assert self.config is not None, "Hydra calls setup before launch"
        return launch_reporting_failures(self.submitit, self.config, job_overrides, initial_job_idx)
