"""What every command-line entry point shares: one command-line style and input errors as one line.

Every command takes Hydra `key=value` settings (`python -m gesture.render motion=MOTION.bvh`) and
`debug=true` for a traceback. The Hydra apps (train, generate, evaluate, evaluation.fgd) get them
from `@hydra.main`; the commands that make no run folder of their own (render, demo, synthetic)
compose their config with `run_command`, which also reads the `--option VALUE` form they took
before (`python -m gesture.data.demo data/demo --minutes 4 --seed 0`) and refuses a setting whose
key is not in the command's config.
"""

from __future__ import annotations

import difflib
import logging
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from hydra.errors import HydraException, InstantiationException
from omegaconf import DictConfig, OmegaConf

from gesture.config import compose_config  # also registers the configs' resolvers
from gesture.errors import InputError

T = TypeVar("T")
log = logging.getLogger("gesture")

# Errors that describe bad input: the project's own, and the file system's at input boundaries.
# Anything else (a ValueError of a broken internal contract too) is a bug and keeps its traceback.
INPUT_ERRORS = (InputError, FileNotFoundError, NotADirectoryError, PermissionError, IsADirectoryError)
LOG_FORMAT = "[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"
"""Hydra's own job-logging format, so every command logs alike."""
# A value that the Hydra override grammar reads as the plain string it is (else it is quoted).
_PLAIN_VALUE = re.compile(r"[\w./+-]+", re.ASCII)
# Backslashes the grammar reads as escapes in a quoted value: those before a quote or the closing one.
_ESCAPING = re.compile(r"(\\*)('|$)")


def run_reporting_input_errors(job: Callable[[], T], debug: bool) -> T:
    """Run `job`; on an input error print `error: <message>` on one line and exit with status 2.
    An input error raised while Hydra instantiates a config node (a model setting refused when the
    model is built) counts as one, reported without Hydra's wrapping.

    With `debug` the exception propagates with its full traceback.
    """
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


@dataclass(frozen=True)
class OptionForm:
    """The `--option VALUE` command line a command took before `key=value` settings: its bare
    arguments set the `positional` keys in order, `--name VALUE` (or `--name=VALUE`) sets
    `options["--name"]`, and `--debug` is `debug=true`."""

    positional: tuple[str, ...] = ()
    options: Mapping[str, str] = field(default_factory=dict)


def as_settings(argv: Sequence[str], form: OptionForm) -> list[str]:
    """The command line `argv` as Hydra `key=value` settings: those already in that form (and
    `+key=`, `~key`) as they are, the rest translated by `form`. InputError for an argument that
    is neither."""
    settings: list[str] = []
    positional = list(form.positional)
    arguments = list(argv)
    while arguments:
        argument = arguments.pop(0)
        if argument == "--debug":
            settings.append("debug=true")
        elif argument.startswith("--"):
            name, has_value, value = argument.partition("=")
            if name not in form.options:
                raise InputError(f"unknown option {name}; settings are key=value, e.g. debug=true")
            if not has_value:
                if not arguments:
                    raise InputError(f"{name} needs a value")
                value = arguments.pop(0)
            settings.append(f"{form.options[name]}={override_value(value)}")
        elif "=" in argument or argument.startswith("~"):
            settings.append(argument)
        elif positional:
            settings.append(f"{positional.pop(0)}={override_value(argument)}")
        else:
            raise InputError(f"unexpected argument {argument!r}; settings are key=value")
    return settings


def override_value(value: object) -> str:
    """`value` (a path, a number, any text) written so that a Hydra override reads it back as the
    same string: bare when plain, else single-quoted."""
    value = str(value)
    if _PLAIN_VALUE.fullmatch(value):
        return value
    escaped = _ESCAPING.sub(lambda m: m.group(1) * 2 + ("\\'" if m.group(2) else ""), value)
    return f"'{escaped}'"


def compose_or_exit(config: str, settings: list[str], debug: bool) -> DictConfig:
    """`conf/<config>.yaml` composed with `settings`; a Hydra error (an unknown key, a malformed
    setting) is printed as one `error:` line and exits with status 1, as the Hydra apps exit. With
    `debug` it propagates with its traceback."""
    try:
        return compose_config(config, settings)
    except HydraException as error:
        if debug:
            raise
        message = " ".join(str(error).split())
        print(f"error: {message}  (debug=true shows the traceback)", file=sys.stderr)
        sys.exit(1)


def run_command(
    config: str,
    job: Callable[[DictConfig, list[str]], T],
    argv: Sequence[str] | None = None,
    form: OptionForm = OptionForm(),
    usage: str = "",
    passes_on: bool = False,
) -> T:
    """`python -m ...` of a command configured by `conf/<config>.yaml`: compose it with the command
    line's settings (`argv`, default `sys.argv[1:]`, read through `form`) and run `job(cfg, rest)`,
    input errors reported as one line (exit 2). `rest` holds the settings whose key is not in the
    config when `passes_on` (the command hands them to another config); otherwise it is empty and
    such a setting is an input error that lists the config's nearest keys. `-h`/`--help` prints
    `usage`."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    if {"-h", "--help"} & set(arguments):
        print(usage.strip())
        sys.exit(0)
    logging.basicConfig(level=logging.INFO, format=LOG_FORMAT)
    debug = debug_requested(arguments)
    own, rest = run_reporting_input_errors(
        lambda: _split_settings(config, as_settings(arguments, form), passes_on), debug=debug
    )
    cfg = compose_or_exit(config, own, debug)
    return run_reporting_input_errors(lambda: job(_complete(cfg, config), rest), debug=bool(cfg.debug))


def _split_settings(config: str, settings: list[str], passes_on: bool) -> tuple[list[str], list[str]]:
    """(settings of keys in `conf/<config>.yaml`, the others), each in command-line order; unless
    `passes_on`, InputError for the first of the others, naming the config's nearest keys."""
    keys = _config_keys(OmegaConf.to_container(compose_config(config, []), resolve=False))
    own, rest = [], []
    for setting in settings:
        key = setting.lstrip("+~").partition("=")[0]
        if key in keys:
            own.append(setting)
        elif passes_on:
            rest.append(setting)
        else:
            nearest = ", ".join(difflib.get_close_matches(key, sorted(keys), n=3, cutoff=0.0))
            raise InputError(f"{key}: not a setting of conf/{config}.yaml (nearest: {nearest})")
    return own, rest


def _config_keys(node: object, prefix: str = "") -> set[str]:
    """Every dotted key of a config container `node` (sections and their keys)."""
    if not isinstance(node, dict):
        return set()
    keys: set[str] = set()
    for key, value in node.items():
        keys |= {f"{prefix}{key}", *_config_keys(value, f"{prefix}{key}.")}
    return keys


def _complete(cfg: DictConfig, config: str) -> DictConfig:
    """`cfg` when every setting has a value; InputError naming the first one left `???`."""
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise InputError(f"pass {missing[0]}=... (a required setting of conf/{config}.yaml)")
    return cfg
