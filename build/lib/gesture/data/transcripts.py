"""Word-level transcripts: read GENEA TSV and Google speech JSON into timed words.

Two formats are recognised from the file's content, not its name:

- **Delimited text** (GENEA 2022/2023 ``tsv/NAME.tsv``): one row per cell, ``start<TAB>end<TAB>word``,
  times in seconds, no header. Space-separated rows (``start end word``) are read the same way. A cell
  holding several words (``there is``) becomes several words that divide the cell's time evenly.
  Float noise such as ``1.9000000000000001`` is rounded away (see ``_TIME_DECIMALS``).
- **Google speech JSON** (GENEA 2020): ``[{"alternatives": [{"words": [{"start_time": "0.400s",
  "end_time": "0.800s", "word": "deep"}, ...]}]}, ...]`` (or the same list under ``"results"``);
  the first alternative of each result is used.

Every error is an ``InputError`` (a ``ValueError``) that names the file and, for delimited text, the line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gesture.errors import InputError

# Transcript times are given to at most milliseconds; rounding to microseconds removes binary float
# noise (1.9000000000000001 -> 1.9) so that touching words touch exactly.
_TIME_DECIMALS = 6


@dataclass(frozen=True)
class Word:
    """One spoken word: ``start`` and ``end`` in seconds from the start of the recording."""

    start: float
    end: float
    text: str


def read_transcript(path: Path | str, allow_empty: bool = False) -> list[Word]:
    """Read a word transcript (GENEA TSV, space-separated text, or Google speech JSON).

    Returns the words sorted by start time (stable, so equal starts keep file order). Raises
    InputError (a ValueError) naming the file (and line) for a malformed row, a time that is not a
    finite number, ``end < start``, a negative time, or (unless `allow_empty`: a silent recording's
    transcript) a transcript with no words.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: cannot read transcript ({error})") from error
    if text.lstrip().startswith(("[", "{")):
        words = _parse_google_json(text, path)
    else:
        words = _parse_delimited(text, path)
    if not words and not allow_empty:
        raise InputError(f"{path}: transcript holds no words (expected rows of 'start<TAB>end<TAB>word')")
    return sorted(words, key=lambda word: word.start)


def check_transcript_fits(
    words: Sequence[Word], duration_s: float, path: Path | str, tolerance_s: float
) -> None:
    """Raise InputError naming ``path`` when a word ends more than ``tolerance_s`` after the audio.

    ``duration_s`` is the audio's length in seconds; a transcript that runs past it belongs to other
    audio (or was cut), so its sentences would point at frames that do not exist.
    """
    last = max(words, key=lambda word: word.end, default=None)
    if last is not None and last.end > duration_s + tolerance_s:
        raise InputError(
            f"{path}: word {last.text!r} ends at {last.end:.3f} s but the audio lasts only "
            f"{duration_s:.3f} s (tolerance {tolerance_s} s): transcript and audio do not match"
        )


def _parse_delimited(text: str, path: Path) -> list[Word]:
    words: list[Word] = []
    for line_number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}:{line_number}"
        row = line.strip()
        fields = [field.strip() for field in row.split("\t")] if "\t" in row else row.split(None, 2)
        if len(fields) != 3:
            raise InputError(
                f"{where}: expected 'start<TAB>end<TAB>word', found {len(fields)} field(s): {line!r}"
            )
        start = _parse_seconds(fields[0], where)
        end = _parse_seconds(fields[1], where)
        words.extend(_split_cell(start, end, fields[2], where))
    return words


def _parse_google_json(text: str, path: Path) -> list[Word]:
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{path}:{error.lineno}: invalid JSON ({error.msg})") from error
    results = document.get("results") if isinstance(document, dict) else document
    if not isinstance(results, list):
        raise InputError(f"{path}: expected a Google speech JSON list of results with 'alternatives'")
    words: list[Word] = []
    for result_index, result in enumerate(results):
        where = f"{path}: result {result_index}"
        alternatives = result.get("alternatives") if isinstance(result, dict) else None
        if not isinstance(alternatives, list) or not alternatives or not isinstance(alternatives[0], dict):
            raise InputError(f"{where}: expected a non-empty 'alternatives' list")
        words.extend(_google_words(alternatives[0].get("words", []), where))
    return words


def _google_words(entries: Iterable[Any], where: str) -> list[Word]:
    words: list[Word] = []
    for word_index, entry in enumerate(entries):
        entry_where = f"{where}, word {word_index}"
        if not isinstance(entry, dict) or not {"start_time", "end_time", "word"} <= entry.keys():
            raise InputError(
                f"{entry_where}: expected keys 'start_time', 'end_time', 'word', found {entry!r}"
            )
        start = _parse_seconds(str(entry["start_time"]).removesuffix("s"), entry_where)
        end = _parse_seconds(str(entry["end_time"]).removesuffix("s"), entry_where)
        words.extend(_split_cell(start, end, str(entry["word"]), entry_where))
    return words


def _parse_seconds(field: str, where: str) -> float:
    try:
        seconds = float(field)
    except ValueError:
        raise InputError(f"{where}: time {field!r} is not a number of seconds") from None
    if not math.isfinite(seconds) or seconds < 0:
        raise InputError(f"{where}: time {field!r} must be a finite, non-negative number of seconds")
    return round(seconds, _TIME_DECIMALS)


def _split_cell(start: float, end: float, cell: str, where: str) -> list[Word]:
    """The words of one cell, dividing ``[start, end]`` evenly between them."""
    if end < start:
        raise InputError(f"{where}: end {end} s is before start {start} s")
    tokens = cell.split()
    if not tokens:
        raise InputError(f"{where}: empty word")
    step = (end - start) / len(tokens)
    bounds = [round(start + index * step, _TIME_DECIMALS) for index in range(len(tokens))] + [end]
    return [Word(bounds[index], bounds[index + 1], token) for index, token in enumerate(tokens)]
