"""Hydra callbacks of every command (configured in conf/hydra/default.yaml).

`RunFolderCheck` makes the run folder (`hydra.run.dir`) or the sweep folder (`hydra.sweep.dir`)
before Hydra does, so that a folder that cannot be made (a file in the way, no permission) stops
the command with one line naming it and exit status 2, like every other input error, instead of a
traceback from inside Hydra.
"""

from __future__ import annotations

from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from gesture.cli import run_reporting_input_errors
from gesture.files import ensure_dir


class RunFolderCheck(Callback):
    """Create the run or sweep folder up front; a failure is a one-line input error."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        run_reporting_input_errors(
            lambda: ensure_dir(config.hydra.run.dir, "run folder"), debug=bool(config.get("debug"))
        )

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        run_reporting_input_errors(
            lambda: ensure_dir(config.hydra.sweep.dir, "sweep folder"), debug=bool(config.get("debug"))
        )
