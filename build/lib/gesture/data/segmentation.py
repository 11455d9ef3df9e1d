"""Sentence segmentation of timed words (paper section 3): the samples the model trains on.

Rule: consecutive words (sorted by start) join one sentence while ``start(word) - end(previous) <=
max_gap_s``; a longer gap starts a new sentence. "Previous" is the latest end seen so far in the
sentence, so that overlapping words never make two sentences overlap. Sentences longer than
``max_duration_s`` (``end - start``) are either dropped (``"drop"``) or split (``"split"``) at their
largest internal gap, recursively, until every piece fits; a piece that cannot be cut without
overlapping pieces (a single word longer than the cap, or words that overlap each other all the way)
is dropped. Pauses and durations within a nanosecond of their limit count as equal to it (float
rounding). Times are seconds; frame spans are half-open ``[start_frame, end_frame)``, at most
``max_duration_s * fps`` frames long and disjoint (`sentence_frame_spans`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

from gesture.data.transcripts import Word
from gesture.errors import InputError

logger = logging.getLogger(__name__)

LONG_SENTENCE_POLICIES = ("drop", "split")

# Differences of times such as 1.21 - 0.71 carry float rounding (0.5000000000000001): a pause or a
# duration within a nanosecond of its limit counts as equal to it.
_TIME_TOLERANCE_S = 1e-9

# Times such as 0.2 s give 0.2 * 30 = 6.000000000000001 frames; without a tolerance that would round
# up to frame 7. A millionth of a frame is far below any timing precision of a transcript.
_FRAME_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Sentence:
    """Consecutive words spoken without a long pause; ``start``/``end`` in seconds."""

    words: tuple[Word, ...]

    def __post_init__(self) -> None:
        if not self.words:
            raise ValueError("a Sentence needs at least one word")

    @property
    def start(self) -> float:
        """Start of the first word, seconds."""
        return min(word.start for word in self.words)

    @property
    def end(self) -> float:
        """Latest end of any word, seconds."""
        return max(word.end for word in self.words)

    @property
    def duration(self) -> float:
        """``end - start``, seconds."""
        return self.end - self.start


def segment_sentences(
    words: Sequence[Word], max_gap_s: float, max_duration_s: float, long_sentences: str
) -> list[Sentence]:
    """Group ``words`` into sentences separated by pauses longer than ``max_gap_s`` seconds.

    ``long_sentences`` says what happens to sentences longer than ``max_duration_s`` seconds:
    ``"drop"`` removes them, ``"split"`` cuts them at their largest internal pause until each piece
    fits (pieces that no pause divides, such as single words over the cap, are dropped). The counts
    are logged. Returns the sentences in time order; they never overlap. Raises InputError (a
    ValueError) for an unknown policy or non-positive limits.
    """
    if long_sentences not in LONG_SENTENCE_POLICIES:
        raise InputError(f"long_sentences must be one of {LONG_SENTENCE_POLICIES}, got {long_sentences!r}")
    if max_gap_s < 0 or max_duration_s <= 0:
        raise InputError(
            f"max_gap_s must be >= 0 and max_duration_s > 0, got max_gap_s={max_gap_s}, "
            f"max_duration_s={max_duration_s}"
        )
    ordered = sorted(words, key=lambda word: word.start)
    sentences: list[Sentence] = []
    too_long = 0
    dropped_words = 0
    for group in _split_at_gaps(ordered, max_gap_s):
        if _fits(group, max_duration_s):
            sentences.append(Sentence(tuple(group)))
            continue
        too_long += 1
        if long_sentences == "drop":
            dropped_words += len(group)
            continue
        pieces = _split_until_fits(group, max_duration_s)
        dropped_words += len(group) - sum(len(piece) for piece in pieces)
        sentences.extend(Sentence(tuple(piece)) for piece in pieces)
    if too_long:
        logger.info(
            "%d sentence(s) longer than %.1f s were %s (%d word(s) dropped); %d sentence(s) kept",
            too_long,
            max_duration_s,
            "dropped" if long_sentences == "drop" else "split",
            dropped_words,
            len(sentences),
        )
    return sentences


def sentence_frame_span(sentence: Sentence, fps: float) -> tuple[int, int]:
    """Frames ``[start_frame, end_frame)`` covering the sentence at ``fps`` frames per second.

    Frame k covers time k / fps, so ``start_frame = floor(start * fps)`` and
    ``end_frame = ceil(end * fps)`` (float noise below a millionth of a frame is ignored). A sentence
    of zero duration still spans one frame, so that no sample is empty.
    """
    start_frame = math.floor(sentence.start * fps + _FRAME_TOLERANCE)
    end_frame = math.ceil(sentence.end * fps - _FRAME_TOLERANCE)
    return start_frame, max(end_frame, start_frame + 1)


def sentence_frame_spans(
    sentences: Sequence[Sentence], fps: float, max_duration_s: float
) -> list[tuple[int, int]]:
    """Each sentence's frames ``[start_frame, end_frame)``, for sentences in time order (as
    `segment_sentences` gives them).

    Each span is `sentence_frame_span`, with two limits, so that samples neither outgrow the cap
    nor share frames: it keeps at most ``max_duration_s * fps`` frames (a sentence of exactly the cap
    can touch one frame more than that, e.g. 0.01-30.01 s touches frames 0-900: the last is left
    out), and it starts no earlier than the previous span ends (pieces split at a pause shorter than
    a frame touch one frame; it stays with the earlier piece). A span can then be empty.
    """
    max_frames = math.floor(max_duration_s * fps + _FRAME_TOLERANCE)
    spans: list[tuple[int, int]] = []
    previous_end = 0
    for sentence in sentences:
        start, end = sentence_frame_span(sentence, fps)
        start = max(start, previous_end)
        end = max(min(end, start + max_frames), start)
        spans.append((start, end))
        previous_end = max(previous_end, end)
    return spans


def _fits(words: Sequence[Word], max_duration_s: float) -> bool:
    """Whether the words, sorted by start, span at most ``max_duration_s`` seconds."""
    return max(word.end for word in words) - words[0].start <= max_duration_s + _TIME_TOLERANCE_S


def _internal_gaps(words: Sequence[Word]) -> list[float]:
    """``gaps[i]``: pause before ``words[i + 1]``, measured from the latest end among ``words[: i + 1]``."""
    gaps: list[float] = []
    latest_end = words[0].end
    for word in words[1:]:
        gaps.append(word.start - latest_end)
        latest_end = max(latest_end, word.end)
    return gaps


def _split_at_gaps(words: Sequence[Word], max_gap_s: float) -> list[list[Word]]:
    if not words:
        return []
    groups = [[words[0]]]
    for word, gap in zip(words[1:], _internal_gaps(words), strict=True):
        if gap > max_gap_s + _TIME_TOLERANCE_S:
            groups.append([word])
        else:
            groups[-1].append(word)
    return groups


def _split_until_fits(words: list[Word], max_duration_s: float) -> list[list[Word]]:
    """Cut at the largest internal pause until every piece fits. A piece over the cap without a
    pause (a single word, or words that overlap: a cut there would give overlapping pieces) is dropped.

    Iterative (a stack, kept in time order) because a long monologue can need many cuts.
    """
    fitting: list[list[Word]] = []
    pending = [words]
    while pending:
        piece = pending.pop()
        if _fits(piece, max_duration_s):
            fitting.append(piece)
            continue
        gaps = _internal_gaps(piece)
        if gaps and max(gaps) >= -_TIME_TOLERANCE_S:
            cut = gaps.index(max(gaps)) + 1
            pending.extend([piece[cut:], piece[:cut]])
    return fitting
