"""The shape of the package: its layers import one way, along the data's journey, and its modules
stay short enough to read."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "gesture"
LAYERS: tuple[tuple[str, ...], ...] = (
    ("gesture.errors",),
    ("gesture.files",),
    ("gesture.motion", "gesture.audio"),
    ("gesture.config", "gesture.hydra_extras", "gesture.cli"),
    ("gesture.character",),
    ("gesture.data",),
    ("gesture.synthetic",),
    ("gesture.model",),
    ("gesture.decoding",),
    ("gesture.checkpoint",),
    ("gesture.generator", "gesture.generation_files"),
    ("gesture.training",),
    ("gesture.evaluation", "gesture.render", "gesture.streaming", "gesture.web"),
    (
        "gesture.__init__",
        "gesture.train",
        "gesture.generate",
        "gesture.evaluate",
        "gesture.stream",
        "gesture.serve",
        "gesture.demo",
        "gesture.data.demo",
        "gesture.synthetic.__main__",
        "gesture.hydra_callbacks",
        "gesture.retarget",
        "gesture.export",
        "gesture.view",
        "gesture.slurm",
        "gesture.slurm_job",
    ),
)
"""From the files to the entry points: a module may import its own layer and earlier ones only.
Whole-recording validation scores what `gesture.generator` generates, so generation comes before
training; `gesture.data.demo` and `gesture.synthetic.__main__` are commands."""
LONGEST_MODULE = 400
LONGEST_ENTRY = {"gesture/serve.py": 100}


def module_name(path: Path) -> str:
    """`gesture/data/cache.py` -> `gesture.data.cache`; a package's `__init__.py` keeps its name
    (`gesture.data.__init__`), so that it falls in its package's layer."""
    return ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts)


def layer(name: str) -> int | None:
    """The index in `LAYERS` of the longest listed name that `name` is or lies under; None if none."""
    matches = [
        (len(listed), index)
        for index, names in enumerate(LAYERS)
        for listed in names
        if name == listed or name.startswith(listed + ".")
    ]
    return max(matches)[1] if matches else None


def is_module(name: str) -> bool:
    """Whether `name` (`gesture.data.demo`) is a module or package of the source tree."""
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imported(path: Path) -> list[tuple[int, str]]:
    """`(line, module)` of every `gesture` module that `path` imports, at any depth of its code."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            # `from gesture.data import demo` imports the module gesture.data.demo.
            names = [
                f"{node.module}.{alias.name}"
                if is_module(f"{node.module}.{alias.name}")
                else node.module or ""
                for alias in node.names
            ]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found += [
            (node.lineno, "gesture.__init__" if n == "gesture" else n)
            for n in names
            if n.split(".")[0] == "gesture"
        ]
    return found


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer() -> None:
    assert [module_name(path) for path in MODULES if layer(module_name(path)) is None] == []


def test_no_module_imports_a_later_layer() -> None:
    later = [
        f"{path.relative_to(PACKAGE.parent)}:{line}: {module_name(path)} (layer {layer(module_name(path))}) "
        f"imports {target} (layer {layer(target)})"
        for path in MODULES
        for line, target in imported(path)
        if layer(target) is None or layer(target) > layer(module_name(path))
    ]
    assert later == []


@pytest.mark.parametrize("path", MODULES, ids=lambda path: str(path.relative_to(PACKAGE.parent)))
def test_modules_are_short(path: Path) -> None:
    relative = path.relative_to(PACKAGE.parent).as_posix()
    lines = len(path.read_text().splitlines())
    assert lines <= LONGEST_ENTRY.get(relative, LONGEST_MODULE), f"{relative}: {lines} lines"
