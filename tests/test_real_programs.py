"""`require_program` skips a test whose real program is absent; `GESTURE_REQUIRE_REAL=1` (CI) makes
that skip a failure and leaves every other skip a skip."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.real_programs import REQUIRE_REAL

TESTS = """
import pytest
from tests.real_programs import require_program

@require_program("no-such-program-for-gesture", "apt-get install no-such-program-for-gesture")
def test_absent_program():
    pass

@require_program("the Hydra submitit launcher", "pip install -e '.[slurm]'", found=True)
def test_present_plugin():
    pass

def test_absent_sample_data():
    pytest.skip("real sample data not found at ../shared/data")
"""


@pytest.fixture
def session(pytester: pytest.Pytester) -> pytest.Pytester:
    """A pytest session with this suite's conftest.py and the three tests of TESTS."""
    pytester.makeconftest((Path(__file__).parent / "conftest.py").read_text())
    pytester.makepyfile(test_programs=TESTS)
    return pytester


def test_an_absent_program_is_a_skip_that_names_its_install(session, monkeypatch):
    monkeypatch.delenv(REQUIRE_REAL, raising=False)
    result = session.runpytest("-rs")
    result.assert_outcomes(passed=1, skipped=2)
    result.stdout.fnmatch_lines(["*real program absent: no-such-program-for-gesture (install: apt-get*"])


def test_require_real_fails_an_absent_program_but_skips_absent_data(session, monkeypatch):
    monkeypatch.setenv(REQUIRE_REAL, "1")
    result = session.runpytest("-rs")
    result.assert_outcomes(passed=1, skipped=1, errors=1)
    result.stdout.fnmatch_lines(
        ["*no-such-program-for-gesture*GESTURE_REQUIRE_REAL=1*", "*sample data not found*"]
    )
