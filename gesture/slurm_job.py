"""The callable each job of a `hydra/launcher=slurm` sweep runs (submitit pickles it into the job):
hydra-submitit-launcher's SlurmLauncher, imported only where the `slurm` extra is installed."""

from __future__ import annotations

from typing import Any

from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher

from gesture.slurm import handle_sigterm_once


class GuardedSlurmLauncher(SlurmLauncher):
    """SlurmLauncher whose job, run in a SLURM job, first makes submitit's SIGTERM handler (installed
    just before) run once and not for a cancelled job (`handle_sigterm_once`), so that a `scancel`
    during the job's start-up (Hydra, data set-up, the model) is not undone by a requeue."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        handle_sigterm_once()
        return super().__call__(*args, **kwargs)
