"""Every `python -m gesture...` command of README.md and docs/*.md composes its config.

The commands are those in fenced code blocks (lines continued with a backslash joined; commands in
inline code of the prose are not read). Each is composed in process through Hydra's compose API
(`gesture.config.compose_config`) with the config its module runs and its settings, as the command
composes them before it runs: a sweep (`-m`) job by job, the demo's training settings into the
training config. A stale command (an unknown module, key, config group or experiment, a key that
moved, a required setting left out, a setting not in `key=value` form) fails, naming the document,
the line and the command. Nothing trains and no process starts: the whole file takes seconds.
"""

from __future__ import annotations

import functools
import re
import shlex
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra._internal.utils import get_args_parser
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from gesture.config import compose_config
from gesture.errors import InputError
from gesture.hydra_extras import check_plugins

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = (REPO / "README.md", *sorted((REPO / "docs").glob("*.md")))

COMMAND_CONFIGS = {
    "gesture.train": "train",
    "gesture.generate": "generate",
    "gesture.evaluate": "evaluate",
    "gesture.evaluation.fgd": "fgd",
    "gesture.render": "render",
    "gesture.demo": "demo",
    "gesture.synthetic": "synthetic",
    "gesture.serve": "serve",
    "gesture.stream": "stream",
    "gesture.retarget": "retarget",
    "gesture.export": "export",
    "gesture.view": "view",
}
"""Each command's root config under conf/: the `config_name` of its module's `@hydra.main`, or
the config its `run_command(...)` composes."""

DEMO_TRAINING = ["+experiment=demo"]
"""What `gesture.demo` puts before the settings it hands to its training config (gesture/demo.py)."""

PLACEHOLDERS = {"<time>": "2026-12-22_10-00-00"}
"""A plausible value for each placeholder the documented commands hold (a run folder's time)."""

_FENCE = re.compile(r"^\s*(```|~~~)")
_COMMAND = re.compile(r"(?:\S*/)?python3?\s+-m\s+gesture\b")
_PLACEHOLDER = re.compile(r"<[A-Za-z][\w ]*>")
_SHELL_OPERATORS = {"&&", "||", ";", "|"}


class StaleCommand(Exception):
    """A documented command that does not compose; the message names its document, line and why."""


class MissingPlugin(Exception):
    """A documented command that needs a Hydra plugin whose extra this installation lacks."""


@dataclass(frozen=True)
class DocumentedCommand:
    """A `python -m gesture...` command of a document: `document` (relative to the checkout), the
    1-based `line` it starts on, and its `text` from `python` on (continuation lines joined)."""

    document: str
    line: int
    text: str

    def __str__(self) -> str:
        return f"{self.document}:{self.line}: {' '.join(self.text.split())}"


def code_lines(markdown: str) -> Iterator[tuple[int, str]]:
    """(1-based number of the first line, the logical line) for every line of `markdown`'s fenced
    code blocks, a line that ends with a backslash joined with the next."""
    in_block = False
    start, pending = 0, ""
    for number, line in enumerate(markdown.splitlines(), start=1):
        if _FENCE.match(line):
            in_block = not in_block
            continue
        if not in_block:
            continue
        if pending:
            line = line.lstrip()
        else:
            start = number
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1]
            continue
        yield start, pending + line
        pending = ""


def documented_commands(document: str, markdown: str) -> list[DocumentedCommand]:
    """Every `python -m gesture...` command in the code blocks of `markdown`, named `document`."""
    return [
        DocumentedCommand(document, number, line[found.start() :].strip())
        for number, line in code_lines(markdown)
        for found in _COMMAND.finditer(line)
    ]


def all_documented_commands() -> list[DocumentedCommand]:
    """The commands of README.md and docs/*.md, in document and line order."""
    return [
        command
        for path in DOCUMENTS
        for command in documented_commands(str(path.relative_to(REPO)), path.read_text(encoding="utf-8"))
    ]


def command_line(command: DocumentedCommand) -> tuple[str, list[str]]:
    """(module, arguments) of `command` as the shell splits it, placeholders replaced by
    `PLACEHOLDERS`, up to a comment or shell operator. StaleCommand for a placeholder without a value."""
    text = command.text
    for placeholder, value in PLACEHOLDERS.items():
        text = text.replace(placeholder, value)
    unknown = _PLACEHOLDER.search(text)
    if unknown:
        raise StaleCommand(
            f"{command}: {unknown.group()} has no value in PLACEHOLDERS (tests/test_readme.py)"
        )
    _python, _m, module, *tokens = shlex.split(text, comments=True)
    arguments: list[str] = []
    for token in tokens:
        if token in _SHELL_OPERATORS:
            break
        arguments.append(token)
    return module, arguments


def compositions(command: DocumentedCommand) -> list[tuple[str, list[str]]]:
    """(config name, overrides) of every config `command` composes: one per job of a sweep (`-m`,
    split as Hydra's basic sweeper splits it); for the demo, its own config with its own keys and the
    training config with the rest. StaleCommand for an unknown module or a non-Hydra argument;
    MissingPlugin for a choice whose Hydra plugin is not installed (`hparams_search=optuna`)."""
    module, arguments = command_line(command)
    if module not in COMMAND_CONFIGS:
        raise StaleCommand(f"{command}: {module} is not a command (known: {', '.join(COMMAND_CONFIGS)})")
    config = COMMAND_CONFIGS[module]
    parsed, not_hydra = get_args_parser().parse_known_args(arguments)
    if not_hydra:
        raise StaleCommand(f"{command}: {' '.join(not_hydra)}: settings are key=value")
    try:
        check_plugins(parsed.overrides)
    except InputError as error:
        raise MissingPlugin(f"{command}: {error}") from error
    jobs = [parsed.overrides]
    if parsed.multirun:
        try:
            overrides = OverridesParser.create().parse_overrides(parsed.overrides)
        except HydraException as error:
            raise StaleCommand(f"{command}: {error}") from error
        jobs = [job for batch in BasicSweeper.split_arguments(overrides, None) for job in batch]
    if module != "gesture.demo":
        return [(config, job) for job in jobs]
    return [run for job in jobs for run in demo_compositions(job)]


def demo_compositions(overrides: list[str]) -> list[tuple[str, list[str]]]:
    """The demo's (config name, overrides): conf/demo.yaml with the settings of its keys, and the
    training config (`+experiment=demo`) with the others, as `gesture.demo` hands them on."""
    demo = OmegaConf.to_container(composed("demo", ()), resolve=False)
    own = [setting for setting in overrides if _has_key(demo, _key(setting))]
    training = [setting for setting in overrides if not _has_key(demo, _key(setting))]
    return [("demo", own), ("train", [*DEMO_TRAINING, *training])]


def _key(setting: str) -> str:
    """The dotted key a Hydra override (`key=value`, `+key=value`, `~key`) sets."""
    return setting.lstrip("+~").partition("=")[0]


def _has_key(container: object, key: str) -> bool:
    """Whether the dotted `key` is a setting (or section) of the plain config `container`."""
    for part in key.split("."):
        if not isinstance(container, dict) or part not in container:
            return False
        container = container[part]
    return True


def required_left_out(cfg: DictConfig) -> list[str]:
    """The top-level settings of `cfg` left `???` (required, not given); the configs of conf/ keep
    their required settings at the top level."""
    return [str(key) for key in cfg if OmegaConf.is_missing(cfg, key)]


@functools.cache
def composed(config: str, overrides: tuple[str, ...]) -> DictConfig:
    """`conf/<config>.yaml` composed with `overrides`, once per distinct pair (the documents repeat
    commands); Hydra's (or the moved keys' InputError) when it refuses them."""
    return compose_config(config, list(overrides))


def check_command(command: DocumentedCommand) -> None:
    """Compose every config `command` composes; StaleCommand naming the document, line, command and
    the reason for the first that Hydra refuses or that leaves a required setting out, and
    MissingPlugin (from `compositions`) when it needs a plugin that is not installed."""
    for config, overrides in compositions(command):
        try:
            cfg = composed(config, tuple(overrides))
        except (HydraException, OmegaConfBaseException, InputError) as error:
            reason = " ".join(str(error).split())
            raise StaleCommand(f"{command}: conf/{config}.yaml refuses {overrides}: {reason}") from error
        left_out = required_left_out(cfg)
        if left_out:
            raise StaleCommand(f"{command}: conf/{config}.yaml needs {left_out[0]}=... (a required setting)")


COMMANDS = all_documented_commands()


@pytest.mark.parametrize("command", COMMANDS, ids=lambda command: f"{command.document}:{command.line}")
def test_documented_command_composes(command: DocumentedCommand) -> None:
    try:
        check_command(command)
    except MissingPlugin as missing:
        pytest.skip(str(missing))
    except StaleCommand as stale:
        pytest.fail(str(stale), pytrace=False)


def test_every_command_is_documented() -> None:
    """The finder reads the code blocks: each command module appears in at least one of them."""
    documented = {command_line(command)[0] for command in COMMANDS}
    assert sorted(set(COMMAND_CONFIGS) - documented) == []


@pytest.mark.parametrize(
    "stale",
    [
        "python -m gesture.train +experiment=genea2022",  # no such experiment
        "python -m gesture.train model.decoder.hiden_size=128",  # no such key
        "python -m gesture.train hparams_search=grid",  # no such option of a config group
        "python -m gesture.train optimizer=adamw",  # no such config group (it is model.optimizer)
        "python -m gesture.train -m +experiment=demo model.decoder.hidden=128,256",  # a sweep's key
        "python -m gesture.train model.decoder.hidden_size=128,256",  # a sweep without -m
        "python -m gesture.train model.free_run_sentences=4",  # a key that moved
        "python -m gesture.demo trainer.max_epoch=5",  # a training key, through the demo
        "python -m gesture.generate input=speech.wav",  # a required setting left out
        "python -m gesture.render take.bvh",  # a bare path where motion=take.bvh belongs
        "python -m gesture.synthetic --output data/demo",  # an option, not key=value
        "python -m gesture.data.demo output=data/demo",  # not a command
        "python -m gesture.generate checkpoint=PATH input=<file>",  # a placeholder without a value
    ],
)
def test_a_stale_command_fails_naming_its_place(stale: str) -> None:
    markdown = f"Run it:\n\n```bash\n{stale} \\\n    debug=true   # a comment\n```\n"
    (command,) = documented_commands("docs/stale.md", markdown)
    with pytest.raises(StaleCommand) as raised:
        check_command(command)
    assert str(raised.value).startswith(f"docs/stale.md:4: {stale} debug=true")
