"""A config choice whose Hydra plugin is not installed names the extra to install (one line, exit 2,
before Hydra composes anything); with the plugin installed nothing is printed.

`python -m gesture.train` runs in this process from its file; whether a plugin is installed is
simulated through `gesture.hydra_extras.plugin_installed`, so every case runs whatever is installed.
"""

from __future__ import annotations

import runpy
import sys

import pytest

from gesture import hydra_extras
from gesture.hydra_extras import PLUGIN_CHOICES, check_plugins, plugin_installed
from tests.demo_training import REPO

CASES = [("hparams_search=optuna", "optuna"), ("hydra/launcher=slurm", "slurm")]


def train_command_line(monkeypatch, *overrides: str) -> None:
    """`python -m gesture.train -m +experiment=demo OVERRIDES`, here."""
    monkeypatch.setattr(sys, "argv", ["gesture/train.py", "-m", "+experiment=demo", *overrides])
    runpy.run_path(str(REPO / "gesture" / "train.py"), run_name="__main__")


@pytest.mark.parametrize(("choice", "extra"), CASES, ids=[extra for _, extra in CASES])
def test_a_missing_plugin_names_its_extra(choice, extra, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(hydra_extras, "plugin_installed", lambda module: False)
    monkeypatch.chdir(REPO)
    with pytest.raises(SystemExit) as exited:
        train_command_line(monkeypatch, choice, f"paths.log_dir={tmp_path}")
    assert exited.value.code == 2
    stderr = capsys.readouterr().err
    assert "Traceback" not in stderr and "Could not" not in stderr
    (line,) = [line for line in stderr.splitlines() if line.startswith("error: ")]
    assert choice in line and f"[{extra}]'" in line and "pip install" in line
    assert not any(tmp_path.iterdir()), "nothing ran"


def test_an_installed_plugin_passes(monkeypatch, capsys):
    monkeypatch.setattr(hydra_extras, "plugin_installed", lambda module: True)
    for group, option in PLUGIN_CHOICES:
        check_plugins(["+experiment=demo", f"{group}={option}"])
    assert capsys.readouterr() == ("", "")


def test_plugin_discovery_finds_importable_modules_only():
    assert plugin_installed("hydra_plugins")
    assert not plugin_installed("hydra_plugins.no_such_plugin")
    assert not plugin_installed("no_such_package.no_such_plugin")
