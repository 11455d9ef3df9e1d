"""Timed words, the times and cells every transcript reader turns into them, and the check that a
transcript fits its audio."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gesture.errors import InputError

# Transcript times are given to at most milliseconds; rounding to microseconds removes binary float
# noise (1.9000000000000001 -> 1.9) so that touching words touch exactly.
TIME_DECIMALS = 6


@dataclass(frozen=True)
class Word:
    """One spoken word: ``start`` and ``end`` in seconds from the start of the recording."""

    start: float
    end: float
    text: str


def parse_seconds(value: object, where: str) -> float:
    """Seconds from a number or a numeric string (``"0.400"``; a trailing ``s`` is the caller's),
    rounded to TIME_DECIMALS. InputError naming ``where`` for anything else, a non-finite or a
    negative time."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise InputError(f"{where}: time {value!r} is not a number of seconds")
    try:
        seconds = float(value)
    except ValueError:
        raise InputError(f"{where}: time {value!r} is not a number of seconds") from None
    if not math.isfinite(seconds) or seconds < 0:
        raise InputError(f"{where}: time {value!r} must be a finite, non-negative number of seconds")
    return round(seconds, TIME_DECIMALS)


def split_cell(start: float, end: float, cell: str, where: str) -> list[Word]:
    """The words of one cell, dividing ``[start, end]`` (seconds) evenly between them. InputError
    naming ``where`` when ``end < start`` or the cell holds no word."""
    if end < start:
        raise InputError(f"{where}: end {end} s is before start {start} s")
    tokens = cell.split()
    if not tokens:
        raise InputError(f"{where}: empty word")
    step = (end - start) / len(tokens)
    bounds = [round(start + index * step, TIME_DECIMALS) for index in range(len(tokens))] + [end]
    return [Word(bounds[index], bounds[index + 1], token) for index, token in enumerate(tokens)]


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
