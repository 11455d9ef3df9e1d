"""The transcript formats besides GENEA tsv: Praat TextGrid (long and short text form), Gentle
aligner JSON, Google speech JSON, each picked by suffix or content, each malformed file one
InputError naming it.

The TextGrid fixtures are written by hand after the Praat manual's page "TextGrid file formats"
(https://www.fon.hum.uva.nl/praat/manual/TextGrid_file_formats.html): its example TextGrid of
2.3 s with the interval tiers "Mary" and "John" and the point tier (`TextTier`) "bell", in both the
long ("text file") and the short ("short text file") form, here with words in Mary's intervals and
a "words" tier as the Montreal Forced Aligner names it. They are not written by our own writer.
Praat ends each value line of the long form with a space, which the source here leaves out (the
linter refuses trailing spaces): `PRAAT_LONG` adds them back.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from gesture.data.transcripts import Word, read_transcript

LONG = """File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 2.3
tiers? <exists>
size = 3
item []:
    item [1]:
        class = "IntervalTier"
        name = "Mary"
        xmin = 0
        xmax = 2.3
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.7
            text = "hello"
        intervals [2]:
            xmin = 0.7
            xmax = 1.1
            text = ""
        intervals [3]:
            xmin = 1.1
            xmax = 2.3
            text = "my friend"
    item [2]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 2.3
        intervals: size = 2
        intervals [1]:
            xmin = 0
            xmax = 1.5
            text = "good"
        intervals [2]:
            xmin = 1.5
            xmax = 2.3
            text = "morning"
    item [3]:
        class = "TextTier"
        name = "bell"
        xmin = 0
        xmax = 2.3
        points: size = 1
        points [1]:
            number = 0.9
            mark = "ding"
"""

SHORT = """File type = "ooTextFile"
Object class = "TextGrid"

0
2.3
<exists>
3
"IntervalTier"
"Mary"
0
2.3
3
0
0.7
"hello"
0.7
1.1
""
1.1
2.3
"my friend"
"IntervalTier"
"words"
0
2.3
2
0
1.5
"good"
1.5
2.3
"morning"
"TextTier"
"bell"
0
2.3
1
0.9
"ding"
"""

PRAAT_LONG = re.sub(r"(?m)^(\s*(?:[a-z]+(?:: size)? = .*|tiers\? <exists>|item \[\]:))$", r"\1 ", LONG)

ONLY_POINTS = """File type = "ooTextFile"
Object class = "TextGrid"

0
2.3
<exists>
1
"TextTier"
"bell"
0
2.3
1
0.9
"ding"
"""


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("form", [LONG, PRAAT_LONG, SHORT], ids=["long", "long as Praat writes it", "short"])
def test_textgrid_word_tier_is_read_in_both_text_forms(form, tmp_path):
    path = write(tmp_path / "take.TextGrid", form)
    assert read_transcript(path) == [Word(0.0, 1.5, "good"), Word(1.5, 2.3, "morning")]
    mary = read_transcript(path, word_tier="mary")
    assert mary == [Word(0.0, 0.7, "hello"), Word(1.1, 1.7, "my"), Word(1.7, 2.3, "friend")]


def test_a_utf16_textgrid_as_praat_writes_non_ascii_text(tmp_path):
    path = tmp_path / "take.TextGrid"
    path.write_bytes(LONG.replace('"good"', '"größer"').encode("utf-16"))
    assert [word.text for word in read_transcript(path)] == ["größer", "morning"]


def test_without_the_named_tier_the_first_interval_tier_is_read(tmp_path, caplog):
    path = write(tmp_path / "take.TextGrid", LONG.replace('"words"', '"phones"'))
    with caplog.at_level("INFO", logger="gesture.data.transcripts.textgrid"):
        words = read_transcript(path)
    assert [word.text for word in words] == ["hello", "my", "friend"]
    assert "first interval tier 'Mary'" in caplog.text


def test_a_textgrid_is_known_by_its_header_whatever_its_suffix(tmp_path):
    path = write(tmp_path / "take.txt", SHORT)
    assert [word.text for word in read_transcript(path)] == ["good", "morning"]


def test_a_textgrid_without_an_interval_tier_is_one_error_naming_it(tmp_path):
    path = write(tmp_path / "bell.TextGrid", ONLY_POINTS)
    with pytest.raises(ValueError, match=r"bell\.TextGrid: TextGrid has no interval tier .*tiers: 'bell'"):
        read_transcript(path)


def test_a_truncated_textgrid_is_one_error_naming_it(tmp_path):
    path = write(tmp_path / "cut.TextGrid", SHORT[: SHORT.index('"words"')])
    with pytest.raises(ValueError, match=r"cut\.TextGrid: not a readable Praat TextGrid") as caught:
        read_transcript(path)
    assert "\n" not in str(caught.value)


def test_real_gentle_json_gives_its_aligned_words(shared_data):
    """tts_align.txt is Gentle's output for tts.wav (SOURCES.md): its words with case `success`,
    times as written but for float noise (1.9000000000000001 -> 1.9); "TTS", which Gentle did not
    find in the audio, has no times and is left out."""
    path = shared_data / "diffusestylegesture_tts" / "tts_align.txt"
    entries = json.loads(path.read_text())["words"]
    aligned = [entry for entry in entries if entry["case"] == "success"]
    assert [entry["word"] for entry in entries if entry not in aligned] == ["TTS"]
    words = read_transcript(path)
    assert [word.text for word in words] == [entry["word"] for entry in aligned]
    assert [(word.start, word.end) for word in words] == [
        pytest.approx((entry["start"], entry["end"]), abs=1e-6) for entry in aligned
    ]
    assert Word(1.81, 1.9, "a") in words


@pytest.mark.parametrize(
    ("document", "problem"),
    [
        ({"words": {"word": "hi"}}, r"Gentle JSON 'words' must be a list"),
        ({"words": [{"word": "hi", "case": "success", "start": 0.1}]}, r"word 0: aligned word 'hi' has no 'start' and 'end'"),
        ({"words": [{"word": "hi", "case": "success", "start": "soon", "end": 1}]}, r"word 0: time 'soon' is not a number"),
        ({"words": [{"word": "hi", "start": [0], "end": 1}]}, r"word 0: time \[0\] is not a number"),
        ({"transcript": "hi"}, r"neither Gentle JSON .* nor Google speech JSON"),
        ([{"alternatives": []}], r"result 0: expected a non-empty 'alternatives' list"),
        ([{"alternatives": [{"words": "hi"}]}], r"result 0: 'words' must be a list"),
    ],
)  # fmt: skip
def test_malformed_speech_json_is_one_error_naming_the_file(document, problem, tmp_path):
    path = write(tmp_path / "words.json", json.dumps(document))
    with pytest.raises(ValueError, match=problem) as caught:
        read_transcript(path)
    assert str(path) in str(caught.value) and "\n" not in str(caught.value)


@pytest.mark.parametrize("silence", ["sil", "sp", "<eps>", "spn", "SIL", " "])
def test_textgrid_silence_labels_are_not_words(silence, tmp_path):
    """The Montreal Forced Aligner and Kaldi label pauses `sil`, `sp`, `spn` or `<eps>` (conf
    common/transcripts.yaml): such intervals are left out like empty ones."""
    path = write(tmp_path / "take.TextGrid", LONG.replace('text = "morning"', f'text = "{silence}"'))
    assert read_transcript(path) == [Word(0.0, 1.5, "good")]


GOOGLE_REST = {
    "results": [
        {
            "alternatives": [
                {
                    "transcript": "deep learning",
                    "words": [
                        {"startTime": "0.400s", "endTime": "0.800s", "word": "deep"},
                        {
                            "startTime": {"seconds": "1", "nanos": 100000000},
                            "endTime": {"seconds": 2},
                            "word": "learning",
                        },
                    ],
                }
            ]
        }
    ]
}
"""The REST API's / gcloud's shape (camelCase keys), with a protobuf Duration time
(https://cloud.google.com/speech-to-text/docs/reference/rest/v1/speech/recognize#wordinfo)."""


def test_google_json_with_camelcase_keys_and_protobuf_durations_is_read(tmp_path):
    path = write(tmp_path / "take.json", json.dumps(GOOGLE_REST))
    assert read_transcript(path) == [Word(0.4, 0.8, "deep"), Word(1.1, 2.0, "learning")]


def test_a_gentle_json_with_no_aligned_word_gets_a_gentle_hint(tmp_path):
    words = [{"word": "hi", "case": "not-found-in-audio"}, {"word": "there", "case": "not-found-in-audio"}]
    path = write(tmp_path / "take.json", json.dumps({"transcript": "hi there", "words": words}))
    with pytest.raises(
        ValueError, match=r"take\.json: transcript holds no words \(Gentle: no word aligned"
    ) as caught:
        read_transcript(path)
    assert "start<TAB>end" not in str(caught.value)
