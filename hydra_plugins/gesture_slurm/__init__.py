"""The Hydra launcher of `hydra/launcher=slurm` and `slurm_gpu` (conf/hydra/launcher/): the submitit
SLURM launcher of hydra-submitit-launcher (the `slurm` extra), with a refused submission and a job
that ends without a result each told in one line, exit status 2 (`gesture.slurm`); its jobs guard
their SIGTERM handler from their start (`gesture.slurm_job`) and requeue at SIGTERM whatever
`hydra.launcher.setup` holds.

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
    """hydra-submitit-launcher's SlurmLauncher (`gesture.slurm_job.GuardedSlurmLauncher`, made with
    the same `params`, its `setup` lines followed by `export SUBMITIT_PREEMPT_SIGNAL=...`, the
    `preempt_signal` of conf/common/slurm.yaml), whose failures `gesture.slurm.launch_reporting_failures`
    reports."""

    def __init__(self, **params: Any) -> None:
        from gesture.slurm import settings
        from gesture.slurm_job import GuardedSlurmLauncher

        export = f"export SUBMITIT_PREEMPT_SIGNAL={settings().preempt_signal}"
        params["setup"] = [*(params.get("setup") or []), export]
        self.submitit = GuardedSlurmLauncher(**params)
        self.config: DictConfig | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.submitit.setup(hydra_context=hydra_context, task_function=task_function, config=config)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        from gesture.slurm import launch_reporting_failures

        assert self.config is not None, "Hydra calls setup before launch"
        return launch_reporting_failures(self.submitit, self.config, job_overrides, initial_job_idx)
