"""Speech-like audio for the demo dataset: a timed plan of phrases, words and syllables, and its sound.

The plan (`plan_speech`) lays out phrases of made-up words: 1-3 syllables per word, about 4-5
syllables per second, gaps under 0.3 s between the words of a phrase and pauses of 0.6-2 s between
phrases, so a transcript segmented at a 0.5 s gap gives one sentence per phrase. Each phrase has a
falling intonation contour (declination) with pitch accents on stressed syllables, within 90-220 Hz.

The sound (`synthesize_speech`) is a source-filter model: a glottal pulse train at the contour's
pitch, shaped per syllable by a cascade of vowel formant resonators and a syllable envelope, with
band-passed noise bursts for the consonants and a faint room-noise floor.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import signal

from gesture.data.transcripts import Word

# Vowel formants F1-F3 (Hz) of an adult male voice; every syllable jitters them a little.
_VOWEL_FORMANTS: dict[str, tuple[float, float, float]] = {
    "a": (730.0, 1090.0, 2440.0),
    "e": (530.0, 1840.0, 2480.0),
    "i": (300.0, 2250.0, 3000.0),
    "o": (570.0, 840.0, 2410.0),
    "u": (320.0, 870.0, 2240.0),
}
_FORMANT_BANDWIDTHS = (70.0, 90.0, 150.0)  # Hz
_FOURTH_FORMANT = (3400.0, 250.0)  # fixed (frequency, bandwidth) Hz: brightness above F3

# Unvoiced consonants: noise band (low, high) Hz and duration range (s); "" is a bare vowel.
_CONSONANTS: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    "t": ((3000.0, 6000.0), (0.025, 0.04)),
    "k": ((1500.0, 3200.0), (0.03, 0.05)),
    "p": ((700.0, 1800.0), (0.02, 0.035)),
    "s": ((4500.0, 9000.0), (0.06, 0.1)),
    "f": ((2500.0, 7000.0), (0.05, 0.08)),
    "h": ((1000.0, 3500.0), (0.04, 0.06)),
    "": ((0.0, 0.0), (0.0, 0.0)),
}


@dataclass(frozen=True)
class SpeechStyle:
    """Timing, pitch and level ranges of the synthetic speaker; (low, high) pairs are uniform ranges."""

    syllables_per_word: tuple[int, int] = (1, 3)
    words_per_phrase: tuple[int, int] = (4, 12)
    vowel_s: tuple[float, float] = (0.1, 0.17)
    word_gap_s: tuple[float, float] = (0.02, 0.22)
    pause_s: tuple[float, float] = (0.6, 2.0)
    lead_in_s: tuple[float, float] = (0.3, 0.9)
    tail_s: float = 0.4
    base_f0_hz: tuple[float, float] = (100.0, 125.0)
    phrase_start_ratio: tuple[float, float] = (1.4, 1.7)
    phrase_end_ratio: tuple[float, float] = (0.88, 0.98)
    accent_ratio: tuple[float, float] = (0.08, 0.25)
    accent_probability: float = 0.6
    accent_width_s: float = 0.07
    f0_range_hz: tuple[float, float] = (90.0, 220.0)
    stressed_level: tuple[float, float] = (0.8, 1.0)
    unstressed_level: tuple[float, float] = (0.35, 0.65)
    phrase_level: tuple[float, float] = (0.55, 1.0)
    consonant_probability: float = 0.8
    consonant_level: float = 0.3
    vowel_rms: float = 0.25
    noise_floor_rms: float = 3e-4


@dataclass(frozen=True)
class Syllable:
    """One syllable, times in seconds: consonant `[start, vowel_start)`, vowel `[vowel_start, end)`.

    `level` is the vowel's amplitude relative to a stressed syllable of a loud phrase (0-1);
    `accent` the relative pitch rise centred on the vowel (0 = none); `formants` F1-F3 in Hz.
    """

    start: float
    vowel_start: float
    end: float
    consonant: str
    vowel: str
    level: float
    accent: float
    formants: tuple[float, float, float]


@dataclass(frozen=True)
class Phrase:
    """Words spoken without a pause; the pitch falls from `f0_start` to `f0_end` (Hz) across it."""

    syllables: tuple[Syllable, ...]
    words: tuple[Word, ...]
    f0_start: float
    f0_end: float

    @property
    def start(self) -> float:
        return self.syllables[0].start

    @property
    def end(self) -> float:
        return self.syllables[-1].end


@dataclass(frozen=True)
class SpeechPlan:
    """Everything a recording says, in time order; `duration_s` is the recording's length."""

    duration_s: float
    base_f0: float
    phrases: tuple[Phrase, ...]
    style: SpeechStyle

    @property
    def words(self) -> list[Word]:
        return [word for phrase in self.phrases for word in phrase.words]

    @property
    def syllables(self) -> list[Syllable]:
        return [syllable for phrase in self.phrases for syllable in phrase.syllables]


def plan_speech(
    duration_s: float, rng: np.random.Generator, style: SpeechStyle = SpeechStyle()
) -> SpeechPlan:
    """Lay out phrases until `duration_s` seconds are filled (the last phrase ends before the tail).

    Times are rounded to milliseconds, the precision of the transcript. Raises ValueError when the
    duration cannot hold a single phrase.
    """
    base_f0 = float(rng.uniform(*style.base_f0_hz))
    phrases: list[Phrase] = []
    time = float(rng.uniform(*style.lead_in_s))
    while True:
        phrase = _plan_phrase(time, base_f0, rng, style)
        if phrase.end > duration_s - style.tail_s:
            break
        phrases.append(phrase)
        time = phrase.end + float(rng.uniform(*style.pause_s))
    if not phrases:
        raise ValueError(f"a demo recording of {duration_s} s is too short to hold one phrase")
    return SpeechPlan(duration_s=duration_s, base_f0=base_f0, phrases=tuple(phrases), style=style)


def plan_on_words(
    words: Sequence[Word],
    duration_s: float,
    rng: np.random.Generator,
    style: SpeechStyle = SpeechStyle(),
    syllable_s: float = 0.2,
) -> SpeechPlan:
    """A plan that speaks `words` (seconds, in time order, within `duration_s`) at their own times,
    e.g. the word timings of a real transcript: each word is one phrase of syllables about
    `syllable_s` long (at least one) that fill its span exactly, drawn as `plan_speech` draws them."""
    base_f0 = float(rng.uniform(*style.base_f0_hz))
    phrases = []
    for word in words:
        count = max(1, int((word.end - word.start) / syllable_s))
        bounds = np.linspace(word.start, word.end, count + 1)
        level = float(rng.uniform(*style.phrase_level))
        syllables = tuple(
            _fitted(_plan_syllable(a, index == 0, level, rng, style), a, b)
            for index, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))
        )
        phrases.append(
            Phrase(
                syllables=syllables,
                words=(word,),
                f0_start=base_f0 * float(rng.uniform(*style.phrase_start_ratio)),
                f0_end=base_f0 * float(rng.uniform(*style.phrase_end_ratio)),
            )
        )
    return SpeechPlan(duration_s=duration_s, base_f0=base_f0, phrases=tuple(phrases), style=style)


def _fitted(syllable: Syllable, start: float, end: float) -> Syllable:
    """`syllable` stretched to span `[start, end)` seconds, its consonant keeping its share."""
    share = (syllable.vowel_start - syllable.start) / (syllable.end - syllable.start)
    return replace(syllable, start=start, vowel_start=start + share * (end - start), end=end)


def pitch_contour(plan: SpeechPlan, times: np.ndarray) -> np.ndarray:
    """Intonation at `times` (seconds, `(n,)`): `(n,)` float64 Hz, defined everywhere.

    Inside a phrase: geometric declination from `f0_start` to `f0_end` times Gaussian pitch accents;
    outside phrases: the speaker's base pitch. Clipped to `style.f0_range_hz`.
    """
    style = plan.style
    f0 = np.full(times.shape, plan.base_f0, dtype=np.float64)
    for phrase in plan.phrases:
        inside = (times >= phrase.start) & (times < phrase.end)
        t = times[inside]
        progress = (t - phrase.start) / (phrase.end - phrase.start)
        contour = phrase.f0_start * (phrase.f0_end / phrase.f0_start) ** progress
        for syllable in phrase.syllables:
            if syllable.accent > 0.0:
                centre = 0.5 * (syllable.vowel_start + syllable.end)
                contour *= 1.0 + syllable.accent * np.exp(-0.5 * ((t - centre) / style.accent_width_s) ** 2)
        f0[inside] = contour
    return np.clip(f0, *style.f0_range_hz)


def voiced_mask(plan: SpeechPlan, times: np.ndarray) -> np.ndarray:
    """`(n,)` bool: True where `times` (seconds) fall inside a vowel."""
    mask = np.zeros(times.shape, dtype=bool)
    for syllable in plan.syllables:
        mask |= (times >= syllable.vowel_start) & (times < syllable.end)
    return mask


def synthesize_speech(plan: SpeechPlan, sample_rate: int, rng: np.random.Generator) -> np.ndarray:
    """The plan's sound: `(round(duration_s * sample_rate),)` float32 in [-1, 1], mono."""
    style = plan.style
    num_samples = round(plan.duration_s * sample_rate)
    times = np.arange(num_samples, dtype=np.float64) / sample_rate
    phase = np.cumsum(pitch_contour(plan, times) / sample_rate)
    source = _glottal_pulse_derivative(phase - np.floor(phase))
    audio = style.noise_floor_rms * rng.standard_normal(num_samples)
    for syllable in plan.syllables:
        _add_vowel(audio, source, syllable, sample_rate, style)
        if syllable.consonant:
            _add_consonant(audio, syllable, sample_rate, rng, style)
    return np.clip(audio, -1.0, 1.0).astype(np.float32)


def _plan_phrase(start: float, base_f0: float, rng: np.random.Generator, style: SpeechStyle) -> Phrase:
    phrase_level = float(rng.uniform(*style.phrase_level))
    syllables: list[Syllable] = []
    words: list[Word] = []
    time = start
    for word_index in range(int(rng.integers(style.words_per_phrase[0], style.words_per_phrase[1] + 1))):
        if word_index:
            time += float(rng.uniform(*style.word_gap_s))
        count = int(rng.integers(style.syllables_per_word[0], style.syllables_per_word[1] + 1))
        stressed = int(rng.integers(count))
        word_syllables = []
        for index in range(count):
            syllable = _plan_syllable(time, index == stressed, phrase_level, rng, style)
            word_syllables.append(syllable)
            time = syllable.end
        text = "".join(syllable.consonant + syllable.vowel for syllable in word_syllables)
        words.append(Word(word_syllables[0].start, word_syllables[-1].end, text))
        syllables.extend(word_syllables)
    return Phrase(
        syllables=tuple(syllables),
        words=tuple(words),
        f0_start=base_f0 * float(rng.uniform(*style.phrase_start_ratio)),
        f0_end=base_f0 * float(rng.uniform(*style.phrase_end_ratio)),
    )


def _plan_syllable(
    start: float, stressed: bool, phrase_level: float, rng: np.random.Generator, style: SpeechStyle
) -> Syllable:
    consonant = ""
    if rng.random() < style.consonant_probability:
        consonant = str(rng.choice([letter for letter in _CONSONANTS if letter]))
    consonant_s = float(rng.uniform(*_CONSONANTS[consonant][1])) if consonant else 0.0
    vowel = str(rng.choice(list(_VOWEL_FORMANTS)))
    formants = tuple(float(f * rng.uniform(0.95, 1.05)) for f in _VOWEL_FORMANTS[vowel])
    level_range = style.stressed_level if stressed else style.unstressed_level
    accented = stressed and rng.random() < style.accent_probability
    vowel_start = round(start + consonant_s, 3)
    return Syllable(
        start=round(start, 3),
        vowel_start=vowel_start,
        end=round(vowel_start + float(rng.uniform(*style.vowel_s)), 3),
        consonant=consonant,
        vowel=vowel,
        level=phrase_level * float(rng.uniform(*level_range)),
        accent=float(rng.uniform(*style.accent_ratio)) if accented else 0.0,
        formants=(formants[0], formants[1], formants[2]),
    )


def _glottal_pulse_derivative(cycle_phase: np.ndarray) -> np.ndarray:
    """Derivative of a Rosenberg glottal flow pulse at `cycle_phase` in [0, 1): `(n,)` float64.

    The flow opens over 40% of the cycle and closes over 16%; differentiating it (lip radiation)
    gives the sharp negative peak at closure that makes voiced speech buzz with harmonics.
    """
    opening, closing = 0.4, 0.16
    flow = np.where(
        cycle_phase < opening,
        0.5 * (1.0 - np.cos(np.pi * cycle_phase / opening)),
        np.where(
            cycle_phase < opening + closing,
            np.cos(0.5 * np.pi * (cycle_phase - opening) / closing),
            0.0,
        ),
    )
    return np.diff(flow, prepend=flow[:1])


def _resonator(frequency: float, bandwidth: float, sample_rate: int) -> np.ndarray:
    """A Klatt formant resonator with unity gain at 0 Hz, as one second-order section `(6,)`."""
    radius = np.exp(-np.pi * bandwidth / sample_rate)
    feedback = 2.0 * radius * np.cos(2.0 * np.pi * frequency / sample_rate)
    gain = 1.0 - feedback + radius**2
    return np.array([gain, 0.0, 0.0, 1.0, -feedback, radius**2])


def _add_vowel(
    audio: np.ndarray, source: np.ndarray, syllable: Syllable, sample_rate: int, style: SpeechStyle
) -> None:
    """Filter the source through the syllable's formants, shape it and add it to `audio` in place."""
    begin = round(syllable.vowel_start * sample_rate)
    stop = min(round(syllable.end * sample_rate), audio.size)
    length = stop - begin
    sections = [
        _resonator(f, b, sample_rate) for f, b in zip(syllable.formants, _FORMANT_BANDWIDTHS, strict=True)
    ]
    sections.append(_resonator(*_FOURTH_FORMANT, sample_rate))
    voiced = signal.sosfilt(np.stack(sections), source[begin:stop])
    voiced /= np.sqrt(np.mean(voiced**2)) + 1e-12
    audio[begin:stop] += style.vowel_rms * syllable.level * voiced * _vowel_envelope(length, sample_rate)


def _vowel_envelope(length: int, sample_rate: int) -> np.ndarray:
    """`(length,)` amplitude: a 25 ms raised-cosine attack, a plateau, and a cosine fade over the last 40%."""
    envelope = np.ones(length)
    attack = min(round(0.025 * sample_rate), length)
    envelope[:attack] = 0.5 * (1.0 - np.cos(np.pi * np.arange(attack) / attack))
    release = max(1, round(0.4 * length))
    envelope[length - release :] *= 0.5 * (1.0 + np.cos(np.pi * np.arange(1, release + 1) / release))
    return envelope


def _add_consonant(
    audio: np.ndarray, syllable: Syllable, sample_rate: int, rng: np.random.Generator, style: SpeechStyle
) -> None:
    """Add the syllable's band-passed noise burst (Hann envelope) to `audio` in place."""
    begin = round(syllable.start * sample_rate)
    stop = min(round(syllable.vowel_start * sample_rate), audio.size)
    low, high = _CONSONANTS[syllable.consonant][0]
    band = signal.butter(2, [low, min(high, 0.45 * sample_rate)], btype="band", fs=sample_rate, output="sos")
    noise = signal.sosfilt(band, rng.standard_normal(stop - begin))
    noise /= np.sqrt(np.mean(noise**2)) + 1e-12
    level = style.vowel_rms * style.consonant_level * syllable.level
    audio[begin:stop] += level * noise * np.hanning(stop - begin)
