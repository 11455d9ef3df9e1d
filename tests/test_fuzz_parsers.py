"""Fuzzing: mutated real BVH and transcript files either parse or raise ValueError, quickly."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gesture.data.transcripts import read_transcript
from gesture.motion import parse_bvh

FUZZ = settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.function_scoped_fixture])


def small_bvh(shared_data: Path) -> str:
    """The PyMO sample's hierarchy with its first 4 frames (keeps each parse fast)."""
    text = (shared_data / "pymo_demo" / "AV_8Walk_Meredith_HVHA_Rep1.bvh").read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip().splitlines()
    return head + "MOTION\nFrames: 4\n" + lines[1] + "\n" + "\n".join(lines[2:6]) + "\n"


@st.composite
def mutations(draw, text: str) -> str:
    """A few random edits of `text`: replace, delete or insert characters, or cut, repeat or drop lines."""
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["replace", "delete", "insert", "cut", "repeat_line", "drop_line"]))
        if not text:
            break
        at = draw(st.integers(0, len(text) - 1))
        if kind == "replace":
            text = (
                text[:at] + draw(st.sampled_from(list("0123456789.-e{}\n\t :abcXYZnaNinf"))) + text[at + 1 :]
            )
        elif kind == "delete":
            text = text[:at] + text[at + draw(st.integers(1, 40)) :]
        elif kind == "insert":
            text = text[:at] + draw(st.text(max_size=12)) + text[at:]
        elif kind == "cut":
            text = text[:at]
        else:
            lines = text.splitlines(keepends=True)
            i = draw(st.integers(0, len(lines) - 1))
            lines[i : i + 1] = [lines[i]] * 2 if kind == "repeat_line" else []
            text = "".join(lines)
    return text


def test_mutated_bvh_parses_or_raises_value_error(shared_data):
    original = small_bvh(shared_data)
    assert parse_bvh(original, "fuzz").num_frames == 4

    @FUZZ
    @given(mutations(original))
    def check(text: str) -> None:
        try:
            motion = parse_bvh(text, "fuzz")
        except ValueError:
            return
        assert motion.values.shape == (motion.num_frames, motion.skeleton.num_channels)

    check()


@pytest.mark.parametrize(
    "relative",
    [
        "genea2023_bvhview/trn_2023_v0_009_main-agent.tsv",
        "diffusestylegesture_tts/tts_align_process.tsv",
        "gesticulator_demo/jeremy_howard.json",
    ],
)
def test_mutated_transcript_parses_or_raises_value_error(shared_data, tmp_path, relative):
    original = (shared_data / relative).read_text()

    @FUZZ
    @given(mutations(original))
    def check(text: str) -> None:
        path = tmp_path / Path(relative).name
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        try:
            words = read_transcript(path)
        except ValueError:
            return
        assert all(w.end >= w.start for w in words)

    check()
