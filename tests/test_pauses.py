"""Sentences from the audio: the pause detector (gesture/audio/pauses.py) and the recordings without
a transcript whose sentences it cuts (gesture/data/audio_sentences.py)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from omegaconf import OmegaConf

from experiments.pause_cuts import TOLERANCE_S, agreement, measure, sentence_cuts
from gesture.audio.pauses import speech_spans
from gesture.config import compose_config
from gesture.data.audio_sentences import SPEECH, words_from_pauses
from gesture.data.cache import CachedRecording
from gesture.data.features import RecordingFeatures
from gesture.data.layouts.recordings import Recording
from gesture.data.samples import sentence_samples
from gesture.data.segmentation import segment_sentences
from gesture.data.transcripts import Word, read_transcript

RATE = 16000


@pytest.fixture(scope="module")
def data_settings():
    data = compose_config("train", ["paths.output_dir=unused"]).data
    pauses = dict(data.pauses)
    return (
        dict(data.segmentation),
        pauses,
        {k: v for k, v in pauses.items() if k not in ("sample_rate", "sentences")},
    )


def bursts(spans: list[tuple[float, float]], seconds: float, seed: int = 0) -> np.ndarray:
    """Noise bursts (std 0.1) at `spans` (seconds) over a faint noise floor (std 1e-3)."""
    rng = np.random.default_rng(seed)
    audio = 1e-3 * rng.standard_normal(int(seconds * RATE))
    for start, end in spans:
        audio[int(start * RATE) : int(end * RATE)] += 0.1 * rng.standard_normal(
            int(end * RATE) - int(start * RATE)
        )
    return audio


def test_speech_spans_are_found_where_the_speech_is(data_settings):
    _, _, pauses = data_settings
    truth = [(0.5, 1.6), (2.4, 3.0), (4.1, 5.5)]
    found = speech_spans(bursts(truth, 6.0), RATE, **pauses)
    assert len(found) == len(truth)
    np.testing.assert_allclose(np.array(found), np.array(truth), atol=0.03)


def test_short_gaps_join_and_clicks_are_dropped(data_settings):
    _, _, pauses = data_settings
    click = (3.0, 3.0 + pauses["min_speech_s"] / 2)
    stop = (1.0 + pauses["bridge_s"] / 2, 2.0)  # a gap shorter than bridge_s after the first burst
    found = speech_spans(bursts([(0.5, 1.0), stop, click], 4.0), RATE, **pauses)
    assert len(found) == 1 and found[0] == pytest.approx((0.5, 2.0), abs=0.03)
    assert speech_spans(np.zeros(RATE), RATE, **pauses) == []


def test_a_recording_without_transcript_gets_sentences_from_its_pauses(demo_dataset, data_settings, caplog):
    """A demo recording cached without its transcript: the speech spans stand in for its words, and
    its sentences (the word-gap rules) fall where its transcript's do."""
    segmentation, pauses, _ = data_settings
    wav = demo_dataset / "val" / "wav" / "val_demo_000.wav"
    audio = {"sample_rate": 24000, "n_mfcc": 20, "n_fft": 2048, "fmax_hz": 8000, "top_db": 80.0}
    features = RecordingFeatures(30, audio, (), 1.0, pauses=pauses)
    with caplog.at_level(logging.INFO, logger="gesture.data.audio_sentences"):
        entry = features(Recording("val_demo_000", wav, None, None), "key")
    assert f"{wav}: no transcript: sentences cut at the audio's pauses" in caplog.text
    words = read_transcript(demo_dataset / "val" / "tsv" / "val_demo_000.tsv")
    result = agreement("demo", [(words, list(entry.words))], segmentation)
    assert len(sentence_cuts(entry.words, segmentation)) == len(sentence_cuts(words, segmentation))
    assert result.recall == 1.0 and result.precision == 1.0 and result.median_offset_s < TOLERANCE_S / 2


@pytest.mark.real
def test_cuts_on_the_real_genea_2023_timings_match_the_word_gap_cuts(shared_data):
    """The figures of docs/data.md: on speech laid on the real GENEA 2023 word timings, every
    word-gap cut has an audio cut within TOLERANCE_S; with noise at 10 dB SNR, still 95%. The
    pause-cut rules (data.pauses.sentences: max_gap_s 0.2, real speech pauses being short) also cut
    inside some word-gap sentences: about two thirds of the audio cuts are word-gap cuts."""
    results = {r.source: r for r in measure(None, shared_data)}
    clean = results["GENEA 2023 transcripts (speech on their timings)"]
    noisy = results["GENEA 2023 transcripts (speech on their timings, noise at 10 dB SNR)"]
    assert clean.recordings == 4 and clean.recall == 1.0 and clean.precision >= 0.6
    assert noisy.recall >= 0.95 and noisy.precision >= 0.6
    assert results["TTS recording with its alignment (real audio)"].recall == 1.0


@pytest.mark.parametrize(
    "name", ["beat_pantomatrix/2_scott_0_103_103_28s.wav", "trinity_demo_audio/audio3_20sec.wav"]
)
def test_real_speech_without_a_transcript_is_cut_into_several_sentences(name, shared_data):
    """Real speech pauses are short (largest: 0.26 s in the BEAT MP3, 0.48 s in the Trinity clip):
    at the word-gap max_gap_s=0.5 each file is one sentence; the pause-cut rules (conf
    data.pauses.sentences) cut it into several."""
    data = compose_config("train", ["paths.output_dir=unused"]).data
    pauses = OmegaConf.to_container(data.pauses)
    words = words_from_pauses(shared_data / name, pauses)
    segmentation = OmegaConf.to_container(data.segmentation)
    assert len(segment_sentences(list(words), **segmentation)) == 1
    entry = CachedRecording(
        name="a", key="k", audio=np.zeros((30 * 30, 4), np.float32), poses=None, words=words
    )
    samples = sentence_samples([entry], segmentation, 30, 10, pauses)
    assert len(samples) >= 3


def test_an_over_long_pause_cut_sentence_is_split_not_dropped():
    """Speech spans with no pause longer than the pause gap, 40 s in all (over max_duration_s=30):
    split at their longest pause, though the data's long_sentences is `drop`."""
    words = tuple(Word(0.5 * i + (0.15 if i == 30 else 0.0), 0.5 * i + 0.4, SPEECH) for i in range(80))
    entry = CachedRecording(
        name="a", key="k", audio=np.zeros((45 * 30, 4), np.float32), poses=None, words=words
    )
    segmentation = {"max_gap_s": 0.5, "max_duration_s": 30.0, "long_sentences": "drop"}
    pauses = {"sentences": {"max_gap_s": 0.2, "long_sentences": "split"}}
    assert sentence_samples([entry], segmentation, 30, 10) == []
    assert len(sentence_samples([entry], segmentation, 30, 10, pauses)) == 2
