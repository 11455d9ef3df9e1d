"""Word timings in JSON: the Gentle forced aligner's output and Google speech JSON (GENEA 2020).

- Gentle: ``{"transcript": ..., "words": [{"word": "Nice", "alignedWord": "nice", "case":
  "success", "start": 0.13, "end": 0.43, ...}, ...]}``, times in seconds. A word Gentle could not
  align (``case`` other than ``success``, e.g. ``not-found-in-audio``) has no times and is left out.
- Google: ``[{"alternatives": [{"words": [{"start_time": "0.400s", "end_time": "0.800s", "word":
  "deep"}, ...]}]}, ...]`` or the same list under ``"results"``; the first alternative of each
  result is used. The REST API's and gcloud's camelCase keys (``startTime``, ``endTime``) are read
  too, and a time may be a protobuf Duration (``{"seconds": "1", "nanos": 500000000}``, either part
  left out when 0). A word without a start time starts at 0 s (protobuf JSON leaves out zero
  values); its end time is required.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from gesture.data.transcripts.words import Word, parse_seconds, split_cell
from gesture.errors import InputError

GOOGLE_TIME_KEYS = {"start": ("start_time", "startTime"), "end": ("end_time", "endTime")}
"""The keys of a Google word's start and end time: snake_case (the Python client), camelCase (REST)."""
NANOS_PER_SECOND = 1_000_000_000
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
        end_key = next((k for k in GOOGLE_TIME_KEYS["end"] if isinstance(entry, dict) and k in entry), None)
        if not isinstance(entry, dict) or end_key is None or "word" not in entry:
            raise InputError(
                f"{entry_where}: expected keys 'start_time', 'end_time', 'word' (or 'startTime', 'endTime'), "
                f"found {entry!r}"
            )
        start_key = next((k for k in GOOGLE_TIME_KEYS["start"] if k in entry), None)
        start = 0.0 if start_key is None else _google_seconds(entry[start_key], entry_where)
        end = _google_seconds(entry[end_key], entry_where)
        words.extend(split_cell(start, end, str(entry["word"]), entry_where))
    return words


def _google_seconds(value: Any, where: str) -> float:
    """Seconds from a Google time: ``"0.400s"``, a number, or a protobuf Duration dict."""
    if isinstance(value, dict):
        if not value.keys() <= {"seconds", "nanos"}:
            raise InputError(f"{where}: time {value!r} is not a Duration ({{'seconds': ..., 'nanos': ...}})")
        seconds = parse_seconds(value.get("seconds", 0), where)
        nanos = parse_seconds(value.get("nanos", 0), where)
        return parse_seconds(seconds + nanos / NANOS_PER_SECOND, where)
    return parse_seconds(str(value).removesuffix("s"), where)
