"""Sentences of a recording without a transcript: its speech spans, found in the audio's pauses
(`gesture.audio.pauses`), stand in for its words, so that the word-gap segmentation
(`gesture.data.segmentation`, the same `max_gap_s` and `max_duration_s` rules) cuts its sentences
at the pauses, with the gap and long-sentence rules of `pauses.sentences` over the data's
(`pause_segmentation`): real speech pauses are far shorter than a transcript's word gaps."""

from __future__ import annotations

import logging
from pathlib import Path

from gesture.audio.loading import load_audio
from gesture.audio.pauses import speech_spans
from gesture.data.transcripts import Word

log = logging.getLogger(__name__)

SPEECH = "<speech>"
"""The text of a speech span standing in for words."""
SENTENCES = "sentences"
"""The key of `pauses` that holds the sentence rules of pause-cut recordings, not a detector setting."""


def detector_settings(pauses: dict) -> dict:
    """`pauses` without its `sentences` rules: the pause detector's settings (and cache key)."""
    return {name: value for name, value in pauses.items() if name != SENTENCES}


def pause_segmentation(segmentation: dict, pauses: dict | None) -> dict:
    """The `segment_sentences` settings of a recording whose words are speech spans:
    `segmentation` with `pauses["sentences"]` (a shorter `max_gap_s`, `long_sentences`) over it."""
    return {**segmentation, **((pauses or {}).get(SENTENCES) or {})}


def from_pauses(words) -> bool:
    """Whether `words` are speech spans standing in for words (`words_from_pauses`)."""
    return bool(words) and all(word.text == SPEECH for word in words)


def words_from_pauses(wav: Path, pauses: dict) -> tuple[Word, ...]:
    """The speech spans of `wav` as words with the text `SPEECH`, seconds, in time order (one log
    line per recording). `pauses`: `sample_rate` (Hz, what the audio is analysed at) and the other
    `speech_spans` settings. InputError naming the file when it is not readable audio."""
    settings = detector_settings(pauses)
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
