"""Cache entries -> training and evaluation samples: transcript sentences, whole recordings, and the
shuffled-audio control (`data.shuffle_train_audio`)."""

from __future__ import annotations

import logging

import numpy as np

from gesture.data.audio_sentences import from_pauses, pause_segmentation
from gesture.data.batching import SentenceSample
from gesture.data.cache import CachedRecording
from gesture.data.segmentation import segment_sentences, sentence_frame_spans
from gesture.errors import InputError

log = logging.getLogger(__name__)

TRAINING_SAMPLES = ("sentences", "crops")


def check_training_samples(kind: str, crop_frames: int | None) -> None:
    """InputError unless `data.training_samples` is one of `TRAINING_SAMPLES`, and for crops unless
    `data.crop_frames` is a whole number >= 1."""
    if kind not in TRAINING_SAMPLES:
        raise InputError(f"data.training_samples must be one of {list(TRAINING_SAMPLES)}, got {kind!r}")
    if kind == "crops" and (
        isinstance(crop_frames, bool) or not isinstance(crop_frames, int) or crop_frames < 1
    ):
        raise InputError(
            f"data.training_samples=crops needs data.crop_frames, a whole number >= 1, got {crop_frames!r}"
        )


def check_val_recordings(count: int | None) -> None:
    """InputError unless `data.val_recordings` is None (all) or a whole number >= 1."""
    if count is not None and (isinstance(count, bool) or not isinstance(count, int) or count < 1):
        raise InputError(f"data.val_recordings must be null (all) or a whole number >= 1, got {count!r}")


def sentence_samples(
    entries: list[CachedRecording],
    segmentation: dict,
    fps: int,
    min_sentence_frames: int,
    pauses: dict | None = None,
) -> list[SentenceSample]:
    """Sentence samples (views into the cache) of the given recordings, in recording order:
    `segment_sentences(words, **segmentation)` (for words cut from the audio's pauses, with
    `pauses["sentences"]` over `segmentation`: `pause_segmentation`), shorter than
    `min_sentence_frames` left out. A recording whose transcript holds no words (silence only)
    gives none, with a warning naming it."""
    samples = []
    for entry in entries:
        frames = len(entry.audio)
        if not entry.words:
            log.warning("%s: its transcript holds no words (silence only): no sentences from it", entry.name)
            continue
        rules = pause_segmentation(segmentation, pauses) if from_pauses(entry.words) else segmentation
        sentences = segment_sentences(list(entry.words), **rules)
        for start, end in sentence_frame_spans(sentences, fps, rules["max_duration_s"]):
            end = min(end, frames)
            if end - start < max(min_sentence_frames, 1):
                continue
            poses = previous = None
            if entry.poses is not None:
                poses = entry.poses[start:end]
                previous = entry.poses[start - 1] if start > 0 else None
            samples.append(SentenceSample(entry.name, start, end, entry.audio[start:end], poses, previous))
    return samples


def whole_recordings(entries: list[CachedRecording]) -> list[SentenceSample]:
    """Every recording with motion as one sample of all its frames (views into the cache)."""
    return [
        SentenceSample(entry.name, 0, len(entry.audio), entry.audio, entry.poses, None)
        for entry in entries
        if entry.poses is not None and len(entry.audio) > 0
    ]


def shuffled_audio(samples: list[SentenceSample], seed: int, derange: bool = False) -> list[SentenceSample]:
    """The control experiment: each sample's poses with the audio of the sample a permutation drawn
    from `seed` gives (with `derange`, never its own: for the few whole recordings crops train on),
    both cut to the shorter length."""
    log.warning(
        "control experiment: training audio is shuffled across %s", "recordings" if derange else "sentences"
    )
    order = np.random.default_rng(seed).permutation(len(samples))
    if derange and len(samples) > 1:
        order = order[np.argsort(np.roll(order, 1))]
    shuffled = []
    for sample, donor in zip(samples, (samples[i] for i in order), strict=True):
        frames = min(sample.length, donor.length)
        shuffled.append(
            SentenceSample(
                sample.recording,
                sample.start,
                sample.start + frames,
                donor.audio[:frames],
                sample.poses[:frames],
                sample.previous_pose,
            )
        )
    return shuffled
