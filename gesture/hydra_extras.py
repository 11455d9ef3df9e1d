"""Config choices that need a Hydra plugin from one of the package's extras (pyproject.toml).

`check_plugins` looks at the command line before Hydra composes it (`gesture.cli.check_command_line`)
and stops a choice whose plugin is missing (`hparams_search=optuna` without the Optuna sweeper,
`hydra/launcher=slurm` without submitit) with an InputError naming the extra to install, and a SLURM
launcher where no `sbatch` is on PATH.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from hydra.core.plugins import Plugins

from gesture.errors import InputError


@dataclass(frozen=True)
class PluginExtra:
    """The Hydra plugin a config choice needs: its module, what it is, and the extra that installs it."""

    module: str
    description: str
    extra: str


_OPTUNA = PluginExtra("hydra_plugins.hydra_optuna_sweeper", "the Hydra Optuna sweeper plugin", "optuna")
_SUBMITIT = PluginExtra(
    "hydra_plugins.hydra_submitit_launcher", "the Hydra submitit launcher plugin", "slurm"
)

# (config group, option) as typed on the command line -> the plugin it needs.
PLUGIN_CHOICES: dict[tuple[str, str], PluginExtra] = {
    ("hparams_search", "optuna"): _OPTUNA,
    ("hydra/sweeper", "optuna"): _OPTUNA,
    ("hydra/launcher", "slurm"): _SUBMITIT,
    ("hydra/launcher", "slurm_gpu"): _SUBMITIT,
    ("hydra/launcher", "local"): _SUBMITIT,
    ("hydra/launcher", "submitit_slurm"): _SUBMITIT,
    ("hydra/launcher", "submitit_local"): _SUBMITIT,
}
# Launchers that submit every job with SLURM's sbatch.
SLURM_LAUNCHERS = ("slurm", "slurm_gpu", "submitit_slurm")


def plugin_installed(module: str) -> bool:
    """Whether `module` (a `hydra_plugins.*` package) can be imported."""
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def install_command(extra: str) -> str:
    """The pip command that adds `extra` to this installation of the package: `pip install -e
    'CHECKOUT[extra]'` for an editable install, `pip install 'gesture[extra]'` otherwise."""
    try:
        direct_url = metadata.distribution("gesture").read_text("direct_url.json")
    except metadata.PackageNotFoundError:
        direct_url = None
    if direct_url:
        origin = json.loads(direct_url)
        if origin.get("dir_info", {}).get("editable") and origin.get("url", "").startswith("file://"):
            checkout = Path(origin["url"].removeprefix("file://"))
            if checkout.resolve() == Path.cwd().resolve():
                return f"pip install -e '.[{extra}]'"
            return f"pip install -e '{checkout}[{extra}]'"
    return f"pip install 'gesture[{extra}]'"


def check_plugins(overrides: list[str]) -> None:
    """InputError for the first command-line choice (`GROUP=OPTION`, `+GROUP=OPTION`) whose
    Hydra plugin is not installed, naming the extra that installs it."""
    for override in overrides:
        key, _, value = override.lstrip("+").partition("=")
        plugin = PLUGIN_CHOICES.get((key, value))
        if plugin is not None and not plugin_installed(plugin.module):
            raise InputError(
                f"{override} needs {plugin.description}, which is not installed: {install_command(plugin.extra)}"
            )


def check_sbatch(overrides: list[str]) -> None:
    """InputError when the command line picks a SLURM launcher (`SLURM_LAUNCHERS`) and no `sbatch`
    is on PATH (this machine is not one of a SLURM cluster)."""
    for override in overrides:
        key, _, value = override.lstrip("+").partition("=")
        if key == "hydra/launcher" and value in SLURM_LAUNCHERS and shutil.which("sbatch") is None:
            raise InputError(
                f"{override} submits each job with SLURM's sbatch, which is not on PATH: run the sweep on "
                "a machine of the cluster (a login node), or use hydra/launcher=local (local processes); "
                "tests/slurm/start_cluster.sh starts a one-node cluster on this machine"
            )


def register_launchers() -> None:
    """Register the package's Hydra launcher (`hydra_plugins.gesture_slurm`) with Hydra, which finds
    plugins by listing the `hydra_plugins` folders on sys.path and so misses an editable install's.
    InputError when the install predates the package (an editable install made before it)."""
    try:
        from hydra_plugins.gesture_slurm import GestureSlurmLauncher
    except ModuleNotFoundError as error:
        if not (error.name or "").startswith("hydra_plugins"):
            raise
        raise InputError(
            f"{error.name} is not importable: this install of gesture predates it; install again "
            "(make install, or pip install -e . in the checkout)"
        ) from None

    Plugins.instance().register(GestureSlurmLauncher)
