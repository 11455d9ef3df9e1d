"""Splits of a dataset that is not divided into split folders (BEAT, ZEGGS, a plain folder): each
recording goes to one split by `data.splits`, and `FlatLayout` scans such a dataset.

Each split's value in `data.splits` is a list of recording names (those), a fraction in (0, 1)
(that share of the recordings not listed, at least one, spread evenly over them sorted by the
layout's group label, e.g. the speaker, then by name, so that every group gives its share), or
null (every recording left over; one split at most). Lists are taken first, then fractions in
the order the splits are given, then the rest.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from gesture.data.layouts.recordings import Part, SplitScan, pair_parts
from gesture.errors import DataNotFoundError, InputError

log = logging.getLogger(__name__)


def split_names(
    names: Sequence[str], groups: Mapping[str, str], splits: Mapping[str, object], source: Path
) -> dict[str, list[str]]:
    """`{split: names}` for every split of `splits` (see the module docstring); `groups`: each
    name's group label. InputError naming `source` for a listed name that is not a recording, a
    name listed twice, a bad value, more than one null split, or a split left empty."""
    known, taken, assigned = set(names), {}, {}
    nulls = [split for split, value in splits.items() if value is None]
    if len(nulls) > 1:
        raise InputError(f"data.splits: {', '.join(nulls)} are all null; one split at most takes the rest")
    for split, value in splits.items():
        if isinstance(value, list | tuple):
            for name in value:
                if str(name) not in known:
                    raise InputError(f"data.splits.{split}: {source} holds no recording named {name!r}")
                if str(name) in taken:
                    raise InputError(
                        f"data.splits: {name!r} is listed in both {taken[str(name)]} and {split}"
                    )
                taken[str(name)] = split
            assigned[split] = sorted(str(name) for name in value)
    for split, value in splits.items():
        if split in assigned or value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < 1:
            raise InputError(
                f"data.splits.{split}={value!r}: expected a list of recording names, a fraction in (0, 1) "
                "or null (the recordings left over)"
            )
        left = sorted((name for name in names if name not in taken), key=lambda n: (groups.get(n, ""), n))
        count = min(len(left), max(1, round(value * len(left))))
        picks = np.linspace(0, len(left) - 1, count).round().astype(int) if count else []
        assigned[split] = sorted(left[int(index)] for index in picks)
        taken.update(dict.fromkeys(assigned[split], split))
    for split in nulls:
        assigned[split] = sorted(name for name in names if name not in taken)
    empty = [split for split in splits if not assigned[split]]
    if empty:
        raise InputError(
            f"{source}: the {empty[0]} split has no recording ({len(names)} in all; data.splits={dict(splits)})"
        )
    return {split: assigned[split] for split in splits}


class FlatLayout:
    """A layout whose recordings are all found at once under the root and then split by
    `data.splits` (`split_names`). A subclass sets `parts` and `group` (the label that fractions
    spread over) and finds the files (`find`)."""

    parts: tuple[Part, ...]
    group: str | None = None

    def find(self, root: Path) -> tuple[dict[str, dict[str, Path]], dict[str, dict]]:
        """`(files, labels)`: each part label's `{name: path}` and each name's labels."""
        raise NotImplementedError

    def scan(self, root: Path, splits: Mapping[str, object], split: str, require_motion: bool) -> SplitScan:
        """The SplitScan of `split`: the recordings `split_names` gives it. DataNotFoundError for
        a missing root; InputError for audio without any motion file beside (when motion is
        required) and for a split without usable recordings."""
        root = Path(root)
        if not root.is_dir():
            raise DataNotFoundError(f"{root}: dataset folder not found")
        files, labels = self.find(root)
        audio, motion = (next(p for p in self.parts if p.role == role) for role in ("audio", "motion"))
        if require_motion and files[audio.label] and not files[motion.label]:
            raise InputError(
                f"{root}: {len(files[audio.label])} {audio.pattern} file(s) but no {motion.pattern}: "
                f"every recording needs its motion beside its audio"
            )
        names = sorted(set(files[audio.label]) | set(files[motion.label]))
        groups = {name: str(labels.get(name, {}).get(self.group, "")) for name in names}
        chosen = set(split_names(names, groups, splits, root)[split])
        in_split = {label: {n: p for n, p in found.items() if n in chosen} for label, found in files.items()}
        required = [audio.label] + ([motion.label] if require_motion else [])
        return pair_parts(root, self.parts, in_split, required, labels)


def keep_named(
    root: Path, files: Mapping[str, Mapping[str, Path]], labels_of: Callable[[str], dict | None], form: str
) -> tuple[dict[str, dict[str, Path]], dict[str, dict]]:
    """`(files, labels)` of the names in `files` that `labels_of` parses (it returns their labels,
    None for a name not of the layout's `form`); the others with audio or motion (the first two
    parts) are left out with a log line, transcripts without either silently."""
    names = sorted(set().union(*list(files.values())[:2]))
    labels = {name: found for name in names if (found := labels_of(name)) is not None}
    odd = [name for name in names if name not in labels]
    if odd:
        log.warning("%s: %d name(s) are not %s; left out: %s", root, len(odd), form, ", ".join(odd[:5]))
    return {label: {n: p for n, p in found.items() if n in labels} for label, found in files.items()}, labels
