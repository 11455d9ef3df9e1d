"""Sentences of a recording without a transcript: its speech spans, found in the audio's pauses
(`gesture.audio.pauses`), stand in for its words, so that the word-gap segmentation
(`gesture.data.segmentation`, the same `max_gap_s` and `max_duration_s` rules) cuts its sentences
at the pauses."""

from __future__ import annotations

import logging
from pathlib import Path

from gesture.audio.loading import load_audio
from gesture.audio.pauses import speech_spans
from gesture.data.transcripts import Word

log = logging.getLogger(__name__)

SPEECH = "<speech>"
"""The text of a speech span standing in for words."""


def words_from_pauses(wav: Path, pauses: dict) -> tuple[Word, ...]:
    """The speech spans of `wav` as words with the text `SPEECH`, seconds, in time order (one log
    line per recording). `pauses`: `sample_rate` (Hz, what the audio is analysed at) and the other
    `speech_spans` settings. InputError naming the file when it is not readable audio."""
    settings = dict(pauses)
    sample_rate = settings.pop("sample_rate")
    spans = speech_spans(load_audio(wav, sample_rate), sample_rate, **settings)
    speech_s = sum(end - start for start, end in spans)
    log.info(
        "%s: no transcript: sentences cut at the audio's pauses (%d speech span(s), %.1f s of speech)",
        wav,
        len(spans),
        speech_s,
    )
    return tuple(Word(start, end, SPEECH) for start, end in spans)
