"""Shared test fixtures: where the real sample files live (and a skip when they are absent), the
session's demo dataset and training, a command run in this process; under `GESTURE_REQUIRE_REAL=1`,
a failure for a test whose real program is absent."""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Callable, Generator, Iterator
from pathlib import Path

import pytest
from hydra.core.hydra_config import HydraConfig

from tests.real_programs import PROGRAM_ABSENT, REQUIRE_REAL

# `pytester` runs the hook below on a test file of its own (tests/test_real_programs.py).
pytest_plugins = ["pytester"]

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(__file__).resolve().parents[1] / ".numba_cache"))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """Under `GESTURE_REQUIRE_REAL=1` a test skipped because a real program is absent
    (tests/real_programs.py `require_program`) fails instead, so that a broken install of one
    cannot pass by skipping. Other skips (no `../shared/data`, no CUDA) stay skips."""
    report = yield
    skip_reason = report.longrepr[2] if report.skipped and isinstance(report.longrepr, tuple) else ""
    if os.environ.get(REQUIRE_REAL) == "1" and PROGRAM_ABSENT in skip_reason:
        report.outcome = "failed"
        report.longrepr = f"{skip_reason} ({REQUIRE_REAL}=1: every real program must be present)"
    return report


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The folder of real public sample files (`../shared/data`); skips the test when absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(
            f"real sample data not found at {SHARED_DATA} (it sits beside the checkout as ../shared/data)"
        )
    return SHARED_DATA


@pytest.fixture(scope="session")
def demo_dataset(tmp_path_factory) -> Path:
    """A small embedded demo dataset (about 2 minutes of training speech), built once per session."""
    from experiments.configs import build_demo_dataset
    from tests.demo_training import DEMO_MINUTES

    return build_demo_dataset(tmp_path_factory.mktemp("demo") / "demo", DEMO_MINUTES)


@pytest.fixture(scope="session")
def demo_cache(tmp_path_factory) -> Path:
    """A feature cache folder shared by the in-process runs on `demo_dataset`: entries are keyed by
    file contents and settings, so the first run fills it and the others (and corrupted copies of
    the dataset, but for their corrupted file) read it."""
    return tmp_path_factory.mktemp("demo_cache")


@pytest.fixture(scope="session")
def demo_run(demo_dataset, tmp_path_factory) -> tuple[Path, str]:
    """A demo training on `demo_dataset` as a user runs it: (its log folder, its stdout)."""
    from tests.demo_training import train_demo

    log_dir = tmp_path_factory.mktemp("runs") / "real"
    return log_dir, train_demo(log_dir, demo_dataset)


@pytest.fixture(scope="session")
def demo_checkpoint(demo_run) -> Path:
    """The best checkpoint of the session's demo training."""
    from tests.demo_training import best_checkpoint

    return best_checkpoint(demo_run[0])


@pytest.fixture
def run_main(monkeypatch) -> Iterator[Callable[..., None]]:
    """`run_main(main, *arguments)`: a command's entry point (`gesture.render.main`, ...) run in this
    process as `python -m ... arguments` runs it; the root logger's handlers and level (which
    Hydra's job logging replaces) and Hydra's run state are put back afterwards."""
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level

    def run(main: Callable[[], None], *arguments: str) -> None:
        monkeypatch.setattr(sys, "argv", ["python -m", *arguments])
        main()

    yield run
    root.handlers[:], root.level = handlers, level
    HydraConfig.instance().cfg = None


@pytest.fixture
def one_thread():
    """Tiny nets step faster on one thread (the suite's subprocesses run with OMP_NUM_THREADS=1)."""
    import torch  # here, so that collecting the suite does not import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
