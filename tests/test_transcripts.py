"""Transcript parsing: the real GENEA TSVs, the space-separated TTS alignment, Google speech JSON, errors."""

from __future__ import annotations

import json
from itertools import pairwise
from pathlib import Path

import pytest
import soundfile

from gesture.data.transcripts import Word, check_transcript_fits, read_transcript

# (file name, rows, last end in seconds), as SOURCES.md lists them.
GENEA_TSVS = [
    ("trn_2023_v0_000_main-agent.tsv", 164, 63.56),
    ("trn_2023_v0_009_main-agent.tsv", 69, 61.23),
    ("trn_2023_v0_057_main-agent.tsv", 544, 183.0),
    ("trn_2023_v0_095_main-agent.tsv", 116, 65.0),
]


def _cells(path: Path) -> list[str]:
    """The word cells of a tab-separated file, read naively (third column of each non-blank line)."""
    return [line.split("\t")[2] for line in path.read_text().splitlines() if line.strip()]


@pytest.mark.parametrize(("name", "rows", "last_end"), GENEA_TSVS)
def test_real_genea_tsv(shared_data: Path, name: str, rows: int, last_end: float) -> None:
    path = shared_data / "genea2023_bvhview" / name
    cells = _cells(path)
    words = read_transcript(path)
    assert len(cells) == rows
    # Multi-word cells become several words: the text survives in order, word for word.
    assert [word.text for word in words] == " ".join(cells).split()
    assert max(word.end for word in words) == pytest.approx(last_end, abs=0.01)
    assert all(isinstance(word, Word) and 0 <= word.start <= word.end for word in words)
    assert [word.start for word in words] == sorted(word.start for word in words)


def test_multi_word_cell_of_real_file_divides_time_evenly(shared_data: Path) -> None:
    words = read_transcript(shared_data / "genea2023_bvhview" / "trn_2023_v0_057_main-agent.tsv")
    there, is_ = next((a, b) for a, b in pairwise(words) if a.start == 6.05 and b.text == "is")
    assert there.text == "there"
    assert there.end == is_.start == pytest.approx((6.05 + 6.24) / 2)
    assert is_.end == 6.24


def test_multi_word_cell_split_in_three(tmp_path: Path) -> None:
    path = tmp_path / "cell.tsv"
    path.write_text("1.0\t2.5\tthere it is\n")
    words = read_transcript(path)
    assert [word.text for word in words] == ["there", "it", "is"]
    assert [(word.start, word.end) for word in words] == [(1.0, 1.5), (1.5, 2.0), (2.0, 2.5)]


def test_space_separated_tts_alignment_with_float_noise(shared_data: Path) -> None:
    path = shared_data / "diffusestylegesture_tts" / "tts_align_process.tsv"
    raw = [line.split(" ", 2) for line in path.read_text().splitlines() if line.strip()]
    words = read_transcript(path)
    assert len(raw) == 21
    assert [word.text for word in words] == [row[2] for row in raw]
    noisy = next(row for row in raw if row[1] == "1.9000000000000001")
    a_word = words[raw.index(noisy)]
    # The noise is rounded away, so "a" (ends 1.9000000000000001) touches "TTS" (starts 1.9) exactly.
    assert a_word.end == 1.9
    assert words[raw.index(noisy) + 1].start == a_word.end


def test_google_speech_json(shared_data: Path) -> None:
    path = shared_data / "gesticulator_demo" / "jeremy_howard.json"
    results = json.loads(path.read_text())
    entries = [entry for result in results for entry in result["alternatives"][0]["words"]]
    words = read_transcript(path)
    assert [word.text for word in words] == [entry["word"] for entry in entries]
    assert words[0] == Word(float(entries[0]["start_time"][:-1]), float(entries[0]["end_time"][:-1]), "deep")
    assert words[-1].end == float(entries[-1]["end_time"].removesuffix("s"))
    assert [word.start for word in words] == sorted(word.start for word in words)


def test_google_json_under_results_key(tmp_path: Path) -> None:
    path = tmp_path / "speech.json"
    document = {
        "results": [{"alternatives": [{"words": [{"start_time": "1.5s", "end_time": "2s", "word": "hi"}]}]}]
    }
    path.write_text(json.dumps(document))
    assert read_transcript(path) == [Word(1.5, 2.0, "hi")]


def test_words_are_sorted_by_start(tmp_path: Path) -> None:
    path = tmp_path / "unsorted.tsv"
    path.write_text("2.0\t2.5\tlater\n\n0.5\t1.0\tfirst\n")
    assert [word.text for word in read_transcript(path)] == ["first", "later"]


@pytest.mark.parametrize(
    ("content", "line", "problem"),
    [
        ("0.0\t0.5\tok\n0.6\tsoon\tword\n", 2, "not a number"),
        ("0.0\t0.5\tok\n\n1.0\t0.8\tbackwards\n", 3, "before start"),
        ("0.0\t0.5\n", 1, "field"),
        ("0.0 0.5\n", 1, "field"),
        ("0.0\t0.5\tok\n1.0\tnan\tword\n", 2, "finite"),
        ("-1.0\t0.5\tword\n", 1, "non-negative"),
    ],
)
def test_malformed_rows_name_file_and_line(tmp_path: Path, content: str, line: int, problem: str) -> None:
    path = tmp_path / "bad.tsv"
    path.write_text(content)
    with pytest.raises(ValueError, match=problem) as caught:
        read_transcript(path)
    assert f"{path}:{line}:" in str(caught.value)


def test_invalid_json_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text('[{"alternatives": [\n  {"words": [}\n]}]')
    with pytest.raises(ValueError, match="invalid JSON") as caught:
        read_transcript(path)
    assert f"{path}:2:" in str(caught.value)


def test_json_word_without_times_names_file_and_word(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps([{"alternatives": [{"words": [{"word": "hi"}]}]}]))
    with pytest.raises(ValueError, match="start_time") as caught:
        read_transcript(path)
    assert str(path) in str(caught.value) and "word 0" in str(caught.value)


@pytest.mark.parametrize("content", ["", "\n  \n\t\n"])
def test_empty_transcript_names_file(tmp_path: Path, content: str) -> None:
    path = tmp_path / "empty.tsv"
    path.write_text(content)
    with pytest.raises(ValueError, match="no words") as caught:
        read_transcript(path)
    assert str(path) in str(caught.value)


def test_missing_transcript_names_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="cannot read") as caught:
        read_transcript(tmp_path / "absent.tsv")
    assert "absent.tsv" in str(caught.value)


def test_transcript_beyond_audio_is_rejected(shared_data: Path) -> None:
    audio = soundfile.info(str(shared_data / "diffusestylegesture_tts" / "tts.wav"))
    fitting = shared_data / "diffusestylegesture_tts" / "tts_align_process.tsv"
    check_transcript_fits(read_transcript(fitting), audio.duration, fitting, tolerance_s=0.1)
    longer = shared_data / "genea2023_bvhview" / "trn_2023_v0_057_main-agent.tsv"
    with pytest.raises(ValueError, match="audio lasts only") as caught:
        check_transcript_fits(read_transcript(longer), audio.duration, longer, tolerance_s=0.1)
    assert str(longer) in str(caught.value)


def test_transcript_fit_tolerance_is_honoured(tmp_path: Path) -> None:
    words = [Word(0.0, 1.0, "a"), Word(1.0, 10.05, "b")]
    check_transcript_fits(words, 10.0, tmp_path / "t.tsv", tolerance_s=0.1)
    with pytest.raises(ValueError, match="'b' ends at 10.050 s"):
        check_transcript_fits(words, 10.0, tmp_path / "t.tsv", tolerance_s=0.01)
