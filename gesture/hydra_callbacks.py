"""Hydra callbacks of every command (configured in conf/hydra/default.yaml).

`RunFolderCheck` makes the run folder (`hydra.run.dir`) or the sweep folder (`hydra.sweep.dir`)
before Hydra does, so that a folder that cannot be made (a file in the way, no permission) stops
the command with one line naming it and exit status 2, like every other input error, instead of a
traceback from inside Hydra.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from gesture.cli import run_reporting_input_errors
from gesture.errors import InputError


def make_run_folder(folder: str) -> Path:
    """Create `folder` with its parents; InputError naming it and the reason when that fails."""
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as error:
        raise InputError(f"{path}: cannot create the run folder: a file is in the way ({error})") from error
    except OSError as error:
        raise InputError(f"{path}: cannot create the run folder: {error.strerror or error}") from error
    return path


class RunFolderCheck(Callback):
    """Create the run or sweep folder up front; a failure is a one-line input error."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        run_reporting_input_errors(
            lambda: make_run_folder(config.hydra.run.dir), debug=bool(config.get("debug"))
        )

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        run_reporting_input_errors(
            lambda: make_run_folder(config.hydra.sweep.dir), debug=bool(config.get("debug"))
        )
