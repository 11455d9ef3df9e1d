"""What every command-line entry point shares: one way to launch, and input errors as one line.

Every command is a Hydra app made by `command`: its settings are `key=value` overrides of its
`conf/<config>.yaml` (paths too: `python -m gesture.render motion=MOTION.bvh`), `-m` runs a sweep
and `debug=true` shows the traceback of an input error. Bad input ends in one `error:` line and
exit status 2; anything else, a bug, keeps its traceback and exits with status 1.
"""

from __future__ import annotations

import difflib
import functools
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import TypeVar

import hydra
from hydra._internal.utils import get_args_parser
from hydra.errors import HydraException, InstantiationException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError

from gesture.config import CONF_DIR, check_moved_keys, compose_config
from gesture.errors import InputError
from gesture.hydra_extras import check_plugins, check_sbatch, register_launchers

T = TypeVar("T")

INPUT_ERRORS: tuple[type[Exception], ...] = (
    InputError,
    FileNotFoundError,
    NotADirectoryError,
    PermissionError,
    IsADirectoryError,
)
"""Errors that describe bad input: the project's own, and the file system's at input boundaries."""
# Hydra command-line flags after which Hydra, not the command, composes or shows the config.
_NOT_A_SINGLE_RUN = ("multirun", "cfg", "info", "help", "hydra_help", "shell_completion",
                     "experimental_rerun", "config_path", "config_name", "config_dir")  # fmt: skip


def run_reporting_input_errors(job: Callable[[], T], debug: bool) -> T:
    """`job()`; on an input error (`INPUT_ERRORS`, also as the cause of Hydra's
    InstantiationException) print `error: <message>` on one line and exit with status 2. Any other
    exception, and with `debug` an input error too, propagates with its traceback."""
    try:
        return job()
    except (*INPUT_ERRORS, InstantiationException) as raised:
        error = raised.__cause__ if isinstance(raised, InstantiationException) else raised
        if debug or not isinstance(error, INPUT_ERRORS):
            raise
        message = " ".join(str(error).split())
        print(f"error: {message}  (debug=true shows the traceback)", file=sys.stderr)
        sys.exit(2)


def debug_requested(settings: Sequence[str]) -> bool:
    """Whether the command line asks for tracebacks (`debug=true`) before any config is composed."""
    return any(setting.lower() == "debug=true" for setting in settings)


def command(config: str) -> Callable[[Callable[[DictConfig], T]], Callable[[], None]]:
    """Decorator: `job(cfg)` as the `python -m` entry point of `conf/<config>.yaml`. The entry
    point checks `sys.argv` (`check_command_line`), then runs `job` as a Hydra app (`hydra.main`:
    `-m` sweeps, `--cfg job`, `--help`) with its input errors reported by
    `run_reporting_input_errors`; `job`'s return value is the Hydra job's (a sweep's score)."""

    def decorate(job: Callable[[DictConfig], T]) -> Callable[[], None]:
        @functools.wraps(job)
        def hydra_job(cfg: DictConfig) -> T:
            return run_reporting_input_errors(lambda: job(cfg), debug=bool(cfg.debug))

        app = hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name=config)(hydra_job)

        def main() -> None:
            """`python -m` of the command: its command line checked, then the Hydra app."""
            arguments = sys.argv[1:]
            run_reporting_input_errors(
                lambda: (check_command_line(config, arguments), register_launchers()),
                debug=debug_requested(arguments),
            )
            app()

        return main

    return decorate


def check_command_line(config: str, arguments: Sequence[str]) -> None:
    """InputError for the first problem of the command line `arguments` of the command configured
    by `conf/<config>.yaml`: an earlier form (`--output DIR`, `--debug`, a bare path), a key that
    moved, a choice whose Hydra plugin is missing, a SLURM launcher without sbatch, and for a single run (no `-m`, `--cfg`, ...) a
    setting Hydra refuses (an unknown key) or a required setting left out."""
    parsed, unknown = get_args_parser().parse_known_args(list(arguments))
    check_key_value_form(config, arguments, [*parsed.overrides, *unknown])
    check_moved_keys(parsed.overrides)
    check_plugins(parsed.overrides)
    check_sbatch(parsed.overrides)
    if any(getattr(parsed, flag) for flag in _NOT_A_SINGLE_RUN):
        return
    try:
        cfg = compose_config(config, parsed.overrides)
    except HydraException as error:
        raise InputError(_refusal(config, error)) from error
    missing = required_settings(cfg)
    if missing:
        raise InputError(f"pass {missing[0]}=... (a required setting of conf/{config}.yaml)")


def check_key_value_form(config: str, arguments: Sequence[str], loose: Sequence[str]) -> None:
    """InputError naming the `key=value` form for the first of `arguments` that is an earlier form:
    one of `loose` (what Hydra's flags leave) that is an option (`--output DIR`, `--debug`) or a bare
    value (`take.bvh`, where `motion=take.bvh` belongs: a required setting of `conf/<config>.yaml`)."""
    for position, argument in enumerate(arguments):
        if argument not in loose:
            continue
        if argument.startswith("-"):
            raise InputError(_option_in_key_value_form(argument, arguments[position + 1 : position + 2]))
        if "=" not in argument and not argument.startswith("~"):
            keys = required_settings(compose_config(config, []))
            key = keys[0] if len(keys) == 1 else "KEY"
            raise InputError(f"{argument}: settings are key=value, paths too; use {key}={argument}")


def _option_in_key_value_form(option: str, following: Sequence[str]) -> str:
    """The message for an earlier `--name VALUE` (or `--name=VALUE`, `--debug`) form: the setting
    to write instead. `following`: the argument after it, if any (its value, unless a setting)."""
    name, has_value, value = option.lstrip("-").partition("=")
    written = option
    if not has_value and following and not following[0].startswith("-") and "=" not in following[0]:
        value, written = following[0], f"{option} {following[0]}"
    key = name.replace("-", "_")
    setting = "debug=true" if key == "debug" else f"{key}={value or 'VALUE'}"
    return f"{written}: settings are key=value; use {setting}"


def _refusal(config: str, error: HydraException) -> str:
    """The message for a command line that Hydra refuses to compose `conf/<config>.yaml` with; for
    a key the config does not have, the config's nearest keys."""
    cause = error.__cause__
    if isinstance(cause, ConfigAttributeError | ConfigKeyError) and cause.full_key:
        keys = sorted(key for key, _ in _dotted_items(_container(compose_config(config, []))))
        nearest = ", ".join(difflib.get_close_matches(cause.full_key, keys, n=3, cutoff=0.0))
        return f"{cause.full_key}: not a setting of conf/{config}.yaml (nearest: {nearest})"
    return f"{error} ({str(cause).splitlines()[0]})" if cause else str(error)


def required_settings(cfg: DictConfig) -> list[str]:
    """The dotted keys of `cfg` left `???` (mandatory, not given), in config order."""
    return [key for key, value in _dotted_items(_container(cfg)) if value == "???"]


def _container(cfg: DictConfig) -> object:
    """`cfg` as plain containers, interpolations unresolved and `???` left as it is."""
    return OmegaConf.to_container(cfg, resolve=False)


def _dotted_items(node: object, prefix: str = "") -> Iterator[tuple[str, object]]:
    """(dotted key, value) of every entry under the plain config container `node`, sections included."""
    if isinstance(node, dict):
        for name, value in node.items():
            yield f"{prefix}{name}", value
            yield from _dotted_items(value, f"{prefix}{name}.")
