"""The package as a user installs it: the configs are found inside an installed copy and beside the
package in a checkout; a wheel built from the checkout carries every module and config, and
installed in a fresh venv its commands run from any folder."""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from gesture.config import CONF_DIR, find_conf_dir

REPO = Path(__file__).resolve().parents[1]
# What the wheel is built from (pyproject.toml names README.md as the long description).
WHEEL_SOURCES = ("gesture", "conf", "hydra_plugins", "pyproject.toml", "README.md")


def test_conf_is_the_installed_package_own_else_the_one_beside_it(tmp_path: Path) -> None:
    installed = tmp_path / "site-packages" / "gesture"
    (installed / "conf").mkdir(parents=True)
    (tmp_path / "site-packages" / "conf").mkdir()  # another distribution's top-level conf/
    checkout = tmp_path / "checkout"
    (checkout / "gesture").mkdir(parents=True)
    assert find_conf_dir(installed) == installed / "conf"
    assert find_conf_dir(checkout / "gesture") == checkout / "conf"
    assert CONF_DIR == REPO / "conf"


def run(command: list[str | Path], cwd: Path) -> str:
    """`command`'s stdout, run in `cwd` without PYTHONPATH (so that nothing of the checkout is
    importable); AssertionError with its output when it fails."""
    env = {name: value for name, value in os.environ.items() if name != "PYTHONPATH"}
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{command} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def build_wheel(folder: Path) -> Path:
    """The wheel of a copy of the checkout's package sources, built in `folder` without network."""
    source = folder / "source"
    for name in WHEEL_SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(REPO / name, source / name)
    pip_wheel = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index"]
    run([*pip_wheel, "--wheel-dir", folder / "dist", source], cwd=folder)
    (wheel,) = (folder / "dist").glob("gesture-*.whl")
    return wheel


def fresh_venv_with(wheel: Path, venv: Path) -> tuple[Path, Path]:
    """(interpreter, site-packages) of a new venv at `venv` holding `wheel`, which finds its
    dependencies in this interpreter's site-packages (a .pth file) but nothing of the checkout."""
    run([sys.executable, "-m", "venv", "--without-pip", venv], cwd=venv.parent)
    python = venv / "bin" / "python"
    run(
        [sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", wheel],
        cwd=venv,
    )
    site_packages = Path(
        run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], venv).strip()
    )
    (site_packages / "dependencies.pth").write_text("".join(f"{path}\n" for path in site.getsitepackages()))
    return python, site_packages


@pytest.mark.real
def test_the_wheel_carries_every_module_and_config_and_runs_from_another_folder(tmp_path: Path) -> None:
    wheel = build_wheel(tmp_path)
    with zipfile.ZipFile(wheel) as archive:
        packaged = {name for name in archive.namelist() if name.startswith("gesture/")}
        plugins = {name for name in archive.namelist() if name.startswith("hydra_plugins/")}
    modules = {
        f"gesture/{path.relative_to(REPO / 'gesture').as_posix()}"
        for path in (REPO / "gesture").rglob("*.py")
    }
    configs = {f"gesture/conf/{path.relative_to(CONF_DIR).as_posix()}" for path in CONF_DIR.rglob("*.yaml")}
    pages = {f"gesture/web/static/{path.name}" for path in (REPO / "gesture" / "web" / "static").iterdir()}
    assert packaged == modules | configs | pages
    assert plugins == {"hydra_plugins/gesture_slurm/__init__.py"}, "the launcher of hydra/launcher=slurm"

    python, site_packages = fresh_venv_with(wheel, tmp_path / "venv")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    info = run([python, "-m", "gesture.train", "--info", "all", "+experiment=demo"], elsewhere)
    assert f"file://{site_packages / 'gesture' / 'conf'} " in info and "\nexperiment_name: demo\n" in info
    run([python, "-m", "gesture.synthetic", "output=demo", "minutes=0.5", "recording_minutes=0.25",
         "eval_recordings=1", "seed=0"], elsewhere)  # fmt: skip
    assert sorted(path.name for path in (elsewhere / "demo" / "trn" / "bvh").iterdir()) == [
        "trn_demo_000.bvh", "trn_demo_001.bvh"
    ]  # fmt: skip
