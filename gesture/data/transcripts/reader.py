"""`read_transcript`: one word transcript, whatever its format, as timed words sorted by start."""

from __future__ import annotations

from pathlib import Path

from gesture.data.transcripts.delimited import parse_delimited
from gesture.data.transcripts.speech_json import parse_speech_json
from gesture.data.transcripts.textgrid import TEXTGRID_HEADER, parse_textgrid
from gesture.data.transcripts.words import Word
from gesture.errors import InputError

TEXTGRID_SUFFIX = ".textgrid"
EMPTY_HINTS = {
    "textgrid": "its word tier has no labelled interval other than silence",
    "json": "Gentle: no word aligned (all not-found-in-audio?); Google: no words in its results",
    "delimited": "expected rows of 'start<TAB>end<TAB>word'",
}
"""What an empty transcript of each format lacks (the hint of its error)."""


def read_transcript(path: Path | str, allow_empty: bool = False, word_tier: str | None = None) -> list[Word]:
    """Read a word transcript: a Praat TextGrid (by its `.TextGrid` suffix or its header; words from
    `word_tier`, see `parse_textgrid`), Gentle or Google speech JSON (text that starts with `{` or
    `[`), else GENEA delimited rows.

    Returns the words sorted by start time (stable, so equal starts keep file order). Raises
    InputError naming the file (and line, tier, result or word) for a malformed file, a time that is
    not a finite non-negative number, `end < start`, or (unless `allow_empty`: a silent recording's
    transcript) a transcript with no words.
    """
    path = Path(path)
    if path.suffix.lower() == TEXTGRID_SUFFIX:
        words, kind = parse_textgrid(path, word_tier), "textgrid"
    else:
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as error:
            raise InputError(f"{path}: cannot read transcript ({error})") from error
        if text.lstrip().startswith(TEXTGRID_HEADER):
            words, kind = parse_textgrid(path, word_tier), "textgrid"
        elif text.lstrip().startswith(("[", "{")):
            words, kind = parse_speech_json(text, path), "json"
        else:
            words, kind = parse_delimited(text, path), "delimited"
    if not words and not allow_empty:
        raise InputError(f"{path}: transcript holds no words ({EMPTY_HINTS[kind]})")
    return sorted(words, key=lambda word: word.start)
