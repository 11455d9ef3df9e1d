"""Praat TextGrid word tiers (BEAT, the Montreal Forced Aligner), long or short text form, read with
praatio (https://www.fon.hum.uva.nl/praat/manual/TextGrid_file_formats.html).

The words are the labelled intervals of one interval tier: the one named `word_tier` (any case),
else the first interval tier. Empty intervals and silence labels (`SILENCE_LABELS`: `sil`, `sp`,
`spn`, `<eps>`; conf/common/transcripts.yaml) are left out.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import OmegaConf
from praatio import textgrid
from praatio.data_classes.interval_tier import IntervalTier
from praatio.utilities.errors import PraatioException

from gesture.config import CONF_DIR
from gesture.data.transcripts.words import Word, parse_seconds, split_cell
from gesture.errors import InputError

log = logging.getLogger(__name__)

WORD_TIER = "words"
"""The word tier's name in the Montreal Forced Aligner's and BEAT's TextGrids."""

SILENCE_LABELS = frozenset(
    str(label).strip().lower()
    for label in OmegaConf.load(CONF_DIR / "common" / "transcripts.yaml").silence_labels
)
"""Interval labels that mark silence, not words (compared trimmed, in lower case)."""

TEXTGRID_HEADER = 'File type = "ooTextFile"'
"""How a Praat text file starts (the TextGrid's long and short text forms alike)."""


def parse_textgrid(path: Path, word_tier: str | None) -> list[Word]:
    """The words of the TextGrid at `path`: the labelled intervals of the tier named `word_tier`
    (None: WORD_TIER), else of the first interval tier (logged), in time order, without those
    labelled as silence (`SILENCE_LABELS`). InputError naming
    `path` for a file praatio cannot read or one without an interval tier."""
    try:
        grid = textgrid.openTextgrid(str(path), includeEmptyIntervals=False, reportingMode="silence")
    except (PraatioException, ValueError, IndexError, KeyError, UnicodeError, OSError) as error:
        raise InputError(f"{path}: not a readable Praat TextGrid ({type(error).__name__}: {error})") from None
    tiers = [tier for tier in grid.tiers if isinstance(tier, IntervalTier)]
    wanted = (word_tier or WORD_TIER).lower()
    named = [tier for tier in tiers if tier.name.lower() == wanted]
    if not tiers:
        found = ", ".join(repr(tier.name) for tier in grid.tiers) or "none"
        raise InputError(
            f"{path}: TextGrid has no interval tier to read words from (tiers: {found}); "
            "expected a word tier such as the aligner's 'words'"
        )
    tier = named[0] if named else tiers[0]
    if not named:
        log.info("%s: no tier named %r; words from the first interval tier %r", path, wanted, tier.name)
    words: list[Word] = []
    for index, (start, end, label) in enumerate(tier.entries):
        if label.strip().lower() in SILENCE_LABELS:
            continue
        where = f"{path}: tier {tier.name!r}, interval {index + 1}"
        words.extend(split_cell(parse_seconds(start, where), parse_seconds(end, where), label, where))
    return words
