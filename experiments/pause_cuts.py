"""Experiment: how close the sentences cut at the audio's pauses (`gesture.audio.pauses`, used for
recordings without a transcript) come to the sentences cut at the transcript's word gaps.

Both are cut by `segment_sentences` with the data config's rules (max_gap_s, max_duration_s,
long_sentences); the audio's speech spans stand in for the words. A cut is a sentence start or
end; the word-gap cuts are the reference. Reported per source: the share of word-gap cuts with an
audio cut within `TOLERANCE_S` (recall), the share of audio cuts with a word-gap cut that near
(precision), the median distance of each word-gap cut to the nearest audio cut, and the sentence
counts. Sources:

- the demo dataset (synthetic speech and its exact word times);
- the real GENEA 2023 transcripts in ../shared/data (their WAVs are not available: the speech is
  synthesised on their real word timings, `gesture.synthetic.speech.plan_on_words`, so what is
  measured is the pause detector on real speaking rhythm);
- the real TTS recording with its forced alignment (real audio; 9 s, one sentence).

Run as `python -m experiments.pause_cuts [--demo DIR]`; prints the table docs/data.md holds. A few
seconds on 2 cores.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.audio.loading import load_audio
from gesture.audio.pauses import speech_spans
from gesture.config import compose_config
from gesture.data.audio_sentences import detector_settings, pause_segmentation
from gesture.data.segmentation import segment_sentences
from gesture.data.transcripts import Word, read_transcript
from gesture.synthetic.speech import plan_on_words, synthesize_speech

TOLERANCE_S = 0.2
"""How far apart two cuts may be and still count as the same cut, seconds."""
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
GENEA_2023 = "genea2023_bvhview"
TTS = ("diffusestylegesture_tts/tts.wav", "diffusestylegesture_tts/tts_align_process.tsv")
REAL_SPEECH = ("beat_pantomatrix/2_scott_0_103_103_28s.wav", "trinity_demo_audio/audio3_20sec.wav")
"""Real speech recordings without a usable transcript: their pauses as the detector finds them."""
TAIL_S = 1.0
"""Silence after the last word of speech synthesised on a transcript's timings, seconds."""
NOISY_SNR_DB = (20.0, 10.0)
"""Speech-to-noise ratios (dB, speech RMS over its spoken frames) of the noisy variants of the speech
on the GENEA 2023 timings: white noise added, as a room or microphone adds it."""


@dataclass(frozen=True)
class Agreement:
    """Cut agreement of one source (module docstring); times in seconds."""

    source: str
    recordings: int
    word_sentences: int
    audio_sentences: int
    recall: float
    precision: float
    median_offset_s: float


def sentence_cuts(words: Sequence[Word], segmentation: dict) -> np.ndarray:
    """`(2 * sentences,)` float64: every sentence's start and end, seconds."""
    return np.array([t for s in segment_sentences(words, **segmentation) for t in (s.start, s.end)])


def audio_words(samples: np.ndarray, sample_rate: int, pauses: dict) -> list[Word]:
    """The speech spans of `(samples,)` audio at `sample_rate` as words (`pauses`: without its
    `sample_rate`)."""
    return [Word(start, end, "") for start, end in speech_spans(samples, sample_rate, **pauses)]


def agreement(
    source: str,
    pairs: list[tuple[list[Word], list[Word]]],
    segmentation: dict,
    audio_rules: dict | None = None,
) -> Agreement:
    """The agreement over `(transcript words, audio words)` pairs, one per recording; the audio's
    spans are cut with `audio_rules` (the pause-cut rules; None: `segmentation`)."""
    hits, offsets, found, matched, counts = [], [], 0, 0, [0, 0]
    for words, spans in pairs:
        reference = sentence_cuts(words, segmentation)
        candidate = sentence_cuts(spans, audio_rules or segmentation)
        counts[0] += len(reference) // 2
        counts[1] += len(candidate) // 2
        if not len(candidate):
            hits += [False] * len(reference)
            continue
        nearest = np.abs(reference[:, None] - candidate[None, :])
        offsets += nearest.min(1).tolist()
        hits += (nearest.min(1) <= TOLERANCE_S).tolist()
        found += len(candidate)
        matched += int((nearest.min(0) <= TOLERANCE_S).sum())
    return Agreement(
        source=source,
        recordings=len(pairs),
        word_sentences=counts[0],
        audio_sentences=counts[1],
        recall=float(np.mean(hits)),
        precision=matched / found if found else 0.0,
        median_offset_s=float(np.median(offsets)) if offsets else float("nan"),
    )


def demo_pairs(root: Path, sample_rate: int, pauses: dict) -> list[tuple[list[Word], list[Word]]]:
    """`(words, audio words)` of every recording of a demo dataset at `root`."""
    return [
        (read_transcript(tsv), audio_words(load_audio(wav, sample_rate), sample_rate, pauses))
        for wav in sorted(root.glob("*/wav/*.wav"))
        if (tsv := wav.parent.parent / "tsv" / f"{wav.stem}.tsv").is_file()
    ]


def timed_pairs(
    transcripts: list[Path], sample_rate: int, pauses: dict, snr_db: float | None = None, seed: int = 0
) -> list[tuple[list[Word], list[Word]]]:
    """`(words, audio words)` of speech synthesised on each transcript's own word timings, with
    white noise at `snr_db` (None: the synthesiser's own faint noise floor only)."""
    pairs = []
    for index, path in enumerate(transcripts):
        words = read_transcript(path)
        rng = np.random.default_rng([seed, index])
        plan = plan_on_words(words, max(w.end for w in words) + TAIL_S, rng)
        audio = synthesize_speech(plan, sample_rate, rng).astype(np.float64)
        if snr_db is not None:
            times = np.arange(len(audio)) / sample_rate
            spoken = np.zeros(len(audio), dtype=bool)
            for word in words:
                spoken |= (times >= word.start) & (times < word.end)
            level = np.sqrt(np.mean(audio[spoken] ** 2)) * 10 ** (-snr_db / 20)
            audio = audio + level * rng.standard_normal(len(audio))
        pairs.append((words, audio_words(audio, sample_rate, pauses)))
    return pairs


def measure(demo: Path | None, shared: Path = SHARED_DATA) -> list[Agreement]:
    """The agreement on each source that is present (module docstring)."""
    data = compose_config("train", ["paths.output_dir=unused"]).data
    segmentation = dict(data.segmentation)
    rules = pause_segmentation(segmentation, dict(data.pauses))
    pauses = detector_settings(dict(data.pauses))
    rate = pauses.pop("sample_rate")
    results = []
    if demo is not None:
        results.append(agreement("demo dataset", demo_pairs(demo, rate, pauses), segmentation, rules))
    if (shared / GENEA_2023).is_dir():
        transcripts = sorted((shared / GENEA_2023).glob("*.tsv"))
        for snr_db in (None, *NOISY_SNR_DB):
            pairs = timed_pairs(transcripts, rate, pauses, snr_db)
            noise = "" if snr_db is None else f", noise at {snr_db:.0f} dB SNR"
            source = f"GENEA 2023 transcripts (speech on their timings{noise})"
            results.append(agreement(source, pairs, segmentation, rules))
    wav, tsv = (shared / part for part in TTS)
    if wav.is_file():
        pair = (read_transcript(tsv), audio_words(load_audio(wav, rate), rate, pauses))
        results.append(
            agreement("TTS recording with its alignment (real audio)", [pair], segmentation, rules)
        )
    return results


def real_speech(shared: Path = SHARED_DATA) -> list[str]:
    """Per real speech recording without a transcript (`REAL_SPEECH`): its largest pauses and its
    sentence count under the word-gap rules and under the pause-cut rules (markdown rows)."""
    data = compose_config("train", ["paths.output_dir=unused"]).data
    segmentation = dict(data.segmentation)
    rules = pause_segmentation(segmentation, dict(data.pauses))
    pauses = detector_settings(dict(data.pauses))
    rate = pauses.pop("sample_rate")
    rows = [
        "| real speech | length | largest pauses | sentences at max_gap_s "
        f"{segmentation['max_gap_s']} / pause-cut rules (max_gap_s {rules['max_gap_s']}) |",
        "|---|---|---|---|",
    ]
    for name in REAL_SPEECH:
        if not (shared / name).is_file():
            continue
        audio = load_audio(shared / name, rate)
        spans = audio_words(audio, rate, pauses)
        gaps = sorted((b.start - a.end for a, b in zip(spans, spans[1:], strict=False)), reverse=True)
        counts = [len(segment_sentences(spans, **r)) for r in (segmentation, rules)]
        shown = ", ".join(f"{g:.2f}" for g in gaps[:4])
        rows.append(f"| {name} | {len(audio) / rate:.0f} s | {shown} s | {counts[0]} / {counts[1]} |")
    return rows


def table(results: list[Agreement]) -> str:
    """The results as the markdown table of docs/data.md."""
    rows = [
        "| source | recordings | sentences (word gaps / audio pauses) | cuts found (recall) | audio cuts "
        "right (precision) | median distance |",
        "|---|---|---|---|---|---|",
    ]
    rows += [
        f"| {r.source} | {r.recordings} | {r.word_sentences} / {r.audio_sentences} | {r.recall:.0%} | "
        f"{r.precision:.0%} | {1000 * r.median_offset_s:.0f} ms |"
        for r in results
    ]
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demo", type=Path, help="a demo dataset folder (python -m gesture.synthetic)")
    print(table(measure(parser.parse_args().demo)))
    print()
    print("\n".join(real_speech()))


if __name__ == "__main__":
    main()
