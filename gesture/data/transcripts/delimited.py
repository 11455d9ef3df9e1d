"""GENEA transcripts: ``start<TAB>end<TAB>word`` rows (or space separated), seconds, no header."""

from __future__ import annotations

from pathlib import Path

from gesture.data.transcripts.words import Word, parse_seconds, split_cell
from gesture.errors import InputError


def parse_delimited(text: str, path: Path) -> list[Word]:
    """The words of delimited rows in file order; blank lines are skipped. A tab-separated row keeps
    spaces inside its word cell, a space-separated one takes everything after the second field as
    the cell. InputError naming ``path:line`` for a row that is not three fields of two times and a
    cell."""
    words: list[Word] = []
    for line_number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}:{line_number}"
        row = line.strip()
        fields = [field.strip() for field in row.split("\t")] if "\t" in row else row.split(None, 2)
        if len(fields) != 3:
            raise InputError(
                f"{where}: expected 'start<TAB>end<TAB>word', found {len(fields)} field(s): {line!r}"
            )
        start = parse_seconds(fields[0], where)
        end = parse_seconds(fields[1], where)
        words.extend(split_cell(start, end, fields[2], where))
    return words
