"""Word timings in JSON: the Gentle forced aligner's output and Google speech JSON (GENEA 2020).

- Gentle: ``{"transcript": ..., "words": [{"word": "Nice", "alignedWord": "nice", "case":
  "success", "start": 0.13, "end": 0.43, ...}, ...]}``, times in seconds. A word Gentle could not
  align (``case`` other than ``success``, e.g. ``not-found-in-audio``) has no times and is left out.
- Google: ``[{"alternatives": [{"words": [{"start_time": "0.400s", "end_time": "0.800s", "word":
  "deep"}, ...]}]}, ...]`` or the same list under ``"results"``; the first alternative of each
  result is used.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from gesture.data.transcripts.words import Word, parse_seconds, split_cell
from gesture.errors import InputError

GENTLE_ALIGNED = "success"
"""Gentle's ``case`` of a word it aligned (the others carry no times)."""


def parse_speech_json(text: str, path: Path) -> list[Word]:
    """The words of a Gentle or Google speech JSON document, in file order. InputError naming
    ``path`` (and the result or word) for invalid JSON or a document of neither shape."""
    try:
        document = json.loads(text)
    except json.JSONDecodeError as error:
        raise InputError(f"{path}:{error.lineno}: invalid JSON ({error.msg})") from error
    if isinstance(document, dict) and "words" in document:
        return _gentle_words(document["words"], path)
    results = document.get("results") if isinstance(document, dict) else document
    if not isinstance(results, list):
        raise InputError(
            f"{path}: neither Gentle JSON ({{'words': [...]}}) nor Google speech JSON "
            "(a list of results with 'alternatives')"
        )
    words: list[Word] = []
    for result_index, result in enumerate(results):
        where = f"{path}: result {result_index}"
        alternatives = result.get("alternatives") if isinstance(result, dict) else None
        if not isinstance(alternatives, list) or not alternatives or not isinstance(alternatives[0], dict):
            raise InputError(f"{where}: expected a non-empty 'alternatives' list")
        words.extend(_google_words(alternatives[0].get("words", []), where))
    return words


def _gentle_words(entries: Any, path: Path) -> list[Word]:
    if not isinstance(entries, list):
        raise InputError(f"{path}: Gentle JSON 'words' must be a list, found {type(entries).__name__}")
    words: list[Word] = []
    for word_index, entry in enumerate(entries):
        where = f"{path}: word {word_index}"
        if not isinstance(entry, dict) or "word" not in entry:
            raise InputError(f"{where}: expected a Gentle word with 'word', 'case', 'start', 'end'")
        if entry.get("case", GENTLE_ALIGNED) != GENTLE_ALIGNED:
            continue
        if not {"start", "end"} <= entry.keys():
            raise InputError(f"{where}: aligned word {entry['word']!r} has no 'start' and 'end'")
        start, end = parse_seconds(entry["start"], where), parse_seconds(entry["end"], where)
        words.extend(split_cell(start, end, str(entry["word"]), where))
    return words


def _google_words(entries: Iterable[Any], where: str) -> list[Word]:
    if not isinstance(entries, list):
        raise InputError(f"{where}: 'words' must be a list")
    words: list[Word] = []
    for word_index, entry in enumerate(entries):
        entry_where = f"{where}, word {word_index}"
        if not isinstance(entry, dict) or not {"start_time", "end_time", "word"} <= entry.keys():
            raise InputError(
                f"{entry_where}: expected keys 'start_time', 'end_time', 'word', found {entry!r}"
            )
        start = parse_seconds(str(entry["start_time"]).removesuffix("s"), entry_where)
        end = parse_seconds(str(entry["end_time"]).removesuffix("s"), entry_where)
        words.extend(split_cell(start, end, str(entry["word"]), entry_where))
    return words
