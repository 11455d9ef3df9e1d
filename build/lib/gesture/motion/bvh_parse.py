"""Parse BVH text: any hierarchy, any channel layout, End Sites, CRLF or LF, tabs or spaces.

The HIERARCHY is parsed token by token (it is small); the MOTION block, which is nearly the whole
file, is parsed by numpy in one pass and checked line by line with vectorised token counts. Every
problem is a `BVHError` naming the source, the line and the problem.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field

import numpy as np

from gesture.errors import InputError
from gesture.motion.skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, EndSite, Motion, Skeleton

CHANNEL_NAMES = POSITION_CHANNELS + ROTATION_CHANNELS
MAX_DEPTH = 256
"""The deepest joint nesting read (the root: 1): far beyond any real skeleton (a human one is about
10 deep), so that a hostile file cannot exhaust the parser's stack."""
_MOTION_LINE = re.compile(r"^[ \t]*MOTION[ \t]*$", re.MULTILINE)
_WHITESPACE_LOW, _WHITESPACE_HIGH, _SPACE, _NEWLINE = 9, 13, 32, 10  # bytes: tab..CR, space, LF
_PLAIN_BYTES = bytes(range(_SPACE, 127)) + bytes(range(_WHITESPACE_LOW, _WHITESPACE_HIGH + 1))
"""Printable ASCII and the whitespace bytes: text that `_loadtxt_values` may read."""


class BVHError(InputError):
    """A malformed BVH file; the message names the file, the line where it applies, and the problem."""


def parse_bvh(text: str, source: str = "<string>") -> Motion:
    """Parse BVH text; `source` names it in error messages."""
    text = text.lstrip("\ufeff")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    motion_line = _MOTION_LINE.search(text)
    if motion_line is None:
        raise BVHError(f"{source}: no MOTION line (truncated file, or not a BVH file?)")
    hierarchy_lines = text[: motion_line.start()].split("\n")
    motion_line_number = len(hierarchy_lines)
    skeleton = _parse_hierarchy(hierarchy_lines, motion_line_number, source)
    return _parse_motion(text, motion_line.end(), motion_line_number, skeleton, source)


@dataclass
class _Tokens:
    """The HIERARCHY as a token stream with line numbers, read front to back."""

    items: list[tuple[str, int]]
    end_line: int
    source: str
    position: int = 0

    def peek(self) -> tuple[str, int] | None:
        return self.items[self.position] if self.position < len(self.items) else None

    def take(self, what: str) -> tuple[str, int]:
        """The next token; a BVHError saying `what` was expected if the HIERARCHY ends first."""
        item = self.peek()
        if item is None:
            raise BVHError(f"{self.source}: line {self.end_line}: expected {what} before MOTION")
        self.position += 1
        return item

    def expect(self, keyword: str, purpose: str = "") -> int:
        """Consume `keyword` (`purpose` says what it is for, in messages); returns its line."""
        token, line = self.take(f"{keyword!r}{purpose}")
        if token != keyword:
            raise BVHError(f"{self.source}: line {line}: expected {keyword!r}{purpose}, found {token!r}")
        return line

    def rest_of_line(self, line: int) -> list[str]:
        """Consume and return the remaining tokens on `line`."""
        found = []
        while (item := self.peek()) is not None and item[1] == line:
            found.append(item[0])
            self.position += 1
        return found

    def words_before_brace(self, line: int) -> list[str]:
        """Like `rest_of_line`, but leaves a trailing '{' (`JOINT name {` on one line) unread."""
        words = self.rest_of_line(line)
        if len(words) > 1 and words[-1] == "{":
            self.position -= 1
            words.pop()
        return words


@dataclass
class _Hierarchy:
    """Joints collected while parsing, in file order."""

    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[list[float]] = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    end_sites: list[EndSite] = field(default_factory=list)


def _parse_hierarchy(lines: list[str], motion_line: int, source: str) -> Skeleton:
    tokens = _Tokens(
        [(t, n) for n, line in enumerate(lines, start=1) for t in line.split()], motion_line, source
    )
    tokens.expect("HIERARCHY")
    found = _Hierarchy()
    while (item := tokens.peek()) is not None:
        token, line = item
        if token == "}":
            raise BVHError(f"{source}: line {line}: unbalanced braces: '}}' closes nothing")
        if token != "ROOT":
            raise BVHError(f"{source}: line {line}: expected 'ROOT', found {token!r} (unbalanced braces?)")
        tokens.position += 1
        _parse_joint(tokens, line, -1, found, 1)
    if not found.names:
        raise BVHError(f"{source}: line {motion_line}: the HIERARCHY has no ROOT joint")
    return Skeleton(
        names=tuple(found.names),
        parents=tuple(found.parents),
        offsets=np.array(found.offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(found.channels),
        end_sites=tuple(found.end_sites),
    )


def _parse_joint(tokens: _Tokens, keyword_line: int, parent: int, found: _Hierarchy, depth: int) -> None:
    """Parse `NAME { OFFSET .. CHANNELS .. children }` after its ROOT/JOINT keyword, `depth` joints
    deep (the root: 1); BVHError beyond MAX_DEPTH."""
    source = tokens.source
    if depth > MAX_DEPTH:
        raise BVHError(
            f"{source}: line {keyword_line}: joints nested more than {MAX_DEPTH} deep (the most a BVH "
            "skeleton is read with)"
        )
    name_tokens = tokens.words_before_brace(keyword_line)
    if len(name_tokens) != 1 or name_tokens[0] == "{":
        raise BVHError(
            f"{source}: line {keyword_line}: expected one joint name after ROOT/JOINT, found {name_tokens}"
        )
    name = name_tokens[0]
    if name in found.names:
        raise BVHError(f"{source}: line {keyword_line}: joint name {name!r} appears twice")
    open_line = tokens.expect("{", f" opening joint {name!r}")
    index = len(found.names)
    found.names.append(name)
    found.parents.append(parent)
    found.offsets.append(_parse_offset(tokens))
    found.channels.append(_parse_channels(tokens))
    while True:
        token, line = tokens.take(
            f"'}}' closing joint {name!r} opened at line {open_line} (unbalanced braces)"
        )
        if token == "}":
            return
        if token == "JOINT":
            _parse_joint(tokens, line, index, found, depth + 1)
        elif token == "End":
            if tokens.words_before_brace(line) != ["Site"]:
                raise BVHError(f"{source}: line {line}: expected 'End Site'")
            tokens.expect("{", " opening an End Site")
            offset = _parse_offset(tokens)
            tokens.expect("}", f" closing the End Site of {name!r} (unbalanced braces)")
            found.end_sites.append(EndSite(parent=index, offset=np.array(offset, dtype=np.float64)))
        else:
            raise BVHError(
                f"{source}: line {line}: expected 'JOINT', 'End Site' or '}}' in joint {name!r}, found {token!r}"
            )


def _parse_offset(tokens: _Tokens) -> list[float]:
    line = tokens.expect("OFFSET")
    parts = tokens.rest_of_line(line)
    if len(parts) != 3:
        raise BVHError(f"{tokens.source}: line {line}: OFFSET needs 3 numbers, found {len(parts)}")
    return [_finite_number(part, line, tokens.source) for part in parts]


def _parse_channels(tokens: _Tokens) -> tuple[str, ...]:
    line = tokens.expect("CHANNELS")
    parts = tokens.rest_of_line(line)
    source = tokens.source
    if not parts or not parts[0].isdigit():
        raise BVHError(f"{source}: line {line}: CHANNELS needs a channel count, found {parts[:1]}")
    names = tuple(parts[1:])
    if int(parts[0]) != len(names):
        raise BVHError(f"{source}: line {line}: CHANNELS says {parts[0]} but lists {len(names)} names")
    for channel in names:
        if channel not in CHANNEL_NAMES:
            raise BVHError(
                f"{source}: line {line}: unknown channel name {channel!r} (known: {', '.join(CHANNEL_NAMES)})"
            )
    if len(set(names)) != len(names):
        raise BVHError(f"{source}: line {line}: a channel is listed twice in {' '.join(names)}")
    return names


def _finite_number(token: str, line: int, source: str) -> float:
    """`token` as a float; BVHError naming `line` of `source` unless it is a finite number."""
    try:
        value = float(token)
    except ValueError:
        raise BVHError(f"{source}: line {line}: {token!r} is not a number") from None
    if not np.isfinite(value):
        raise BVHError(f"{source}: line {line}: {token!r} is not a finite number")
    return value


def _parse_motion(text: str, position: int, motion_line: int, skeleton: Skeleton, source: str) -> Motion:
    """Parse `Frames:`, `Frame Time:` and the frame lines that follow the MOTION line."""
    frames_text, position, frames_line = _header_line(text, position, motion_line, "Frames:", source)
    if not frames_text.isdigit():
        raise BVHError(
            f"{source}: line {frames_line}: 'Frames:' needs a non-negative whole number, found {frames_text!r}"
        )
    time_text, position, time_line = _header_line(text, position, frames_line, "Frame Time:", source)
    frame_time = _finite_number(time_text, time_line, source)
    if frame_time <= 0:
        raise BVHError(f"{source}: line {time_line}: 'Frame Time:' must be positive, found {time_text!r}")
    values = _parse_frames(
        text[position:], time_line, int(frames_text), frames_line, skeleton.num_channels, source
    )
    return Motion(skeleton=skeleton, frame_time=frame_time, values=values)


def _header_line(text: str, position: int, line: int, label: str, source: str) -> tuple[str, int, int]:
    """Find the next non-blank line after `position` (which ends line `line`) and check that it reads
    `label VALUE` (any whitespace between the label's words); returns VALUE, the position at that
    line's end and its line number."""
    last_line = line
    while True:
        if position >= len(text):
            raise BVHError(
                f"{source}: line {last_line}: the MOTION section ends before {label!r} (truncated file?)"
            )
        end = text.find("\n", position + 1)
        end = len(text) if end < 0 else end
        line += 1
        content = text[position:end].strip()
        position = end
        if content:
            break
    pattern = r"\s+".join(re.escape(word) for word in label.split()) + r"\s*(.*)"
    found = re.fullmatch(pattern, content)
    if found is None:
        raise BVHError(f"{source}: line {line}: expected {label!r}, found {content[:40]!r}")
    value = found.group(1).split()
    if len(value) != 1:
        raise BVHError(f"{source}: line {line}: {label!r} needs one value, found {value}")
    return value[0], position, line


def _parse_frames(
    block: str, line_before: int, declared: int, frames_line: int, channels: int, source: str
) -> np.ndarray:
    """`(frames, channels)` float64 from the frame lines. `block` is the text after line `line_before`
    (the Frame Time line), starting at that line's newline, so the k-th newline begins line
    `line_before + k`."""
    data = block.encode("utf-8")
    per_line = _tokens_per_line(np.frombuffer(data, dtype=np.uint8))
    tokens = int(per_line.sum(dtype=np.int64))
    data_lines = np.flatnonzero(per_line)
    wrong = data_lines[per_line[data_lines] != channels]
    if wrong.size:
        line = int(wrong[0])
        raise BVHError(
            f"{source}: line {line_before + line}: expected {channels} values (one per channel), "
            f"found {per_line[line]}" + (" (truncated file?)" if line == data_lines[-1] else "")
        )
    if data_lines.size != declared:
        raise BVHError(
            f"{source}: line {frames_line}: 'Frames: {declared}' but the MOTION section has {data_lines.size} frame lines"
            + (" (truncated file?)" if data_lines.size < declared else "")
        )
    if not tokens:
        return np.empty((0, channels))
    if not data.translate(None, _PLAIN_BYTES):
        values = _loadtxt_values(data, (declared, channels))
        if values is not None:
            return values
    try:
        values = np.fromstring(block, dtype=np.float64, sep=" ")
    except ValueError:
        values = np.empty(0)
    if values.size != tokens or not np.all(np.isfinite(values)):
        _raise_first_bad_value(block, line_before, source)
    return values.reshape(declared, channels)


def _loadtxt_values(data: bytes, shape: tuple[int, int]) -> np.ndarray | None:
    """The fast path for frame lines `data` of `_PLAIN_BYTES` only: numpy's C `loadtxt` reads them
    about 1.6x as fast as `fromstring`; on such text both split tokens at the same whitespace and
    round each decimal correctly, so the values are the same to the bit. None wherever it does not
    give `shape` finite values (a token it cannot read): `fromstring` and the checks then decide, as
    without it. (Other text stays with `fromstring`: `loadtxt` would also split at Unicode spaces.)"""
    try:
        values = np.loadtxt(io.BytesIO(data), dtype=np.float64, comments=None, ndmin=2, encoding="ascii")
    except ValueError:
        return None
    return values if values.shape == shape and np.all(np.isfinite(values)) else None


def _tokens_per_line(raw: np.ndarray) -> np.ndarray:
    """`(newlines + 1,)` int: how many whitespace-separated tokens each line of the `(bytes,)` uint8
    text holds (entry k: the line after the k-th newline). Whitespace: tab, LF, VT, FF, CR, space."""
    if not raw.size:
        return np.zeros(1, dtype=np.int64)
    space = (raw >= _WHITESPACE_LOW) & (raw <= _WHITESPACE_HIGH)
    space |= raw == _SPACE
    starts = ~space  # a token starts at a non-space byte after a space byte, or at the very start
    starts[1:] &= space[:-1]
    newlines = np.flatnonzero(raw == _NEWLINE)
    bounds = np.concatenate([[0], newlines])
    # A line of n bytes holds at most (n + 1) // 2 tokens: uint16 counts (the fastest sum) fit below
    # 2**17 bytes a line. Only the first line can be empty (text starting with a newline); reduceat
    # then gives it starts[0], which is 0 there.
    longest = max(int(np.diff(bounds).max(initial=0)), raw.size - int(bounds[-1]))
    counts = np.uint16 if longest < 2**17 - 1 else np.int32
    return np.add.reduceat(starts.view(np.uint8), bounds, dtype=counts)


def _raise_first_bad_value(block: str, line_before: int, source: str) -> None:
    """Error path only: find the first token that is not a finite number and name its line."""
    for offset, line in enumerate(block.split("\n")):
        for token in line.split():
            _finite_number(token, line_before + offset, source)
    raise BVHError(f"{source}: the frame values could not be read as numbers")
