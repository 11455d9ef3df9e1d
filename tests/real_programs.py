"""Tests of real programs (ffmpeg, Chromium, node, Blender, a Hydra launcher plugin): a skip when the
program is absent, which `GESTURE_REQUIRE_REAL=1` (set by CI) turns into a failure through the
hook in tests/conftest.py."""

from __future__ import annotations

import shutil

import pytest

REQUIRE_REAL = "GESTURE_REQUIRE_REAL"
PROGRAM_ABSENT = "real program absent"


def require_program(name: str, install: str, found: bool | None = None) -> pytest.MarkDecorator:
    """A mark that skips the test when the real program `name` is absent: not an executable on PATH,
    or, for one that is no executable (a Python plugin), when `found` is False. The skip's reason
    starts with PROGRAM_ABSENT and names `install`, the command that adds the program."""
    present = shutil.which(name) is not None if found is None else found
    return pytest.mark.skipif(not present, reason=f"{PROGRAM_ABSENT}: {name} (install: {install})")
