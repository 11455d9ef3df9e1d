"""Read and write BVH files: any hierarchy, any channel layout, End Sites, CRLF or LF, tabs or spaces.

The HIERARCHY is parsed token by token (it is small; gesture.motion.bvh_hierarchy); the MOTION
block, which is nearly the whole file, is parsed by numpy in one pass and checked line by line with
vectorised token counts.
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np

from gesture.files import atomic_write_bytes
from gesture.motion.bvh_hierarchy import BVHError, finite_number, parse_hierarchy
from gesture.motion.skeleton import EndSite, Motion, Skeleton

_MOTION_LINE = re.compile(r"^[ \t]*MOTION[ \t]*$", re.MULTILINE)
_WHITESPACE_LOW, _WHITESPACE_HIGH, _SPACE, _NEWLINE = 9, 13, 32, 10  # bytes: tab..CR, space, LF
_PLAIN_BYTES = bytes(range(_SPACE, 127)) + bytes(range(_WHITESPACE_LOW, _WHITESPACE_HIGH + 1))
"""Printable ASCII and the whitespace bytes: text that `_loadtxt_values` may read."""


def read_bvh(path: str | os.PathLike[str]) -> Motion:
    """Read a BVH file into a `Motion` (`values` `(frames, channels)` float64, file units and degrees)."""
    path = Path(path)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise BVHError(f"{path}: not UTF-8 text ({error.reason} at byte {error.start})") from None
    return parse_bvh(text, source=str(path))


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
    skeleton = parse_hierarchy(hierarchy_lines, motion_line_number, source)
    return _parse_motion(text, motion_line.end(), motion_line_number, skeleton, source)


def format_bvh(motion: Motion, precision: int = 6) -> str:
    """BVH text of `motion`: motion values with `precision` decimals; offsets and frame time exactly
    (shortest round-trip form), so that the skeleton never drifts over repeated write/read cycles."""
    if not isinstance(precision, int) or precision < 0:
        raise ValueError(f"precision must be a non-negative int of decimals, got {precision!r}")
    skeleton = motion.skeleton
    values = np.asarray(motion.values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != skeleton.num_channels:
        raise ValueError(f"motion values of shape {values.shape} do not fit {skeleton.num_channels} channels")
    if not np.all(np.isfinite(values)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(values), axis=1))[0])
        raise ValueError(
            f"motion values are not finite (first at frame {frame}); a BVH cannot hold NaN or inf"
        )
    if not (np.isfinite(motion.frame_time) and motion.frame_time > 0):
        raise ValueError(f"frame time must be a positive number of seconds, got {motion.frame_time!r}")
    lines = ["HIERARCHY", *_hierarchy_lines(skeleton), "MOTION", f"Frames: {values.shape[0]}"]
    lines.append(f"Frame Time: {_exact(motion.frame_time)}")
    row_format = " ".join([f"%.{precision}f"] * values.shape[1])
    lines.extend(row_format % tuple(row) for row in values.tolist())
    return "\n".join(lines) + "\n"


def write_bvh(motion: Motion, path: str | os.PathLike[str], precision: int = 6) -> None:
    """Write `motion` to `path` atomically (temp file in the same folder, then rename); see `format_bvh`."""
    path = Path(path)
    atomic_write_bytes(path, format_bvh(motion, precision).encode("utf-8"))


def _parse_motion(text: str, position: int, motion_line: int, skeleton: Skeleton, source: str) -> Motion:
    """Parse `Frames:`, `Frame Time:` and the frame lines that follow the MOTION line."""
    frames_text, position, frames_line = _header_line(text, position, motion_line, "Frames:", source)
    if not frames_text.isdigit():
        raise BVHError(
            f"{source}: line {frames_line}: 'Frames:' needs a non-negative whole number, found {frames_text!r}"
        )
    time_text, position, time_line = _header_line(text, position, frames_line, "Frame Time:", source)
    frame_time = finite_number(time_text, time_line, source)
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
            finite_number(token, line_before + offset, source)
    raise BVHError(f"{source}: the frame values could not be read as numbers")


def _hierarchy_lines(skeleton: Skeleton) -> list[str]:
    """The HIERARCHY body: joints depth first in file order, each joint's End Sites after its children."""
    children: list[list[int]] = [[] for _ in skeleton.names]
    for joint, parent in enumerate(skeleton.parents):
        if parent >= 0:
            children[parent].append(joint)
    end_sites: list[list[EndSite]] = [[] for _ in skeleton.names]
    for site in skeleton.end_sites:
        end_sites[site.parent].append(site)
    lines: list[str] = []

    def emit(joint: int, depth: int) -> None:
        pad = "\t" * depth
        keyword = "ROOT" if skeleton.parents[joint] < 0 else "JOINT"
        channels = skeleton.channels[joint]
        lines.extend([f"{pad}{keyword} {skeleton.names[joint]}", f"{pad}{{"])
        lines.append(f"{pad}\tOFFSET {_exact_vector(skeleton.offsets[joint])}")
        lines.append(f"{pad}\tCHANNELS {len(channels)}" + "".join(f" {c}" for c in channels))
        for child in children[joint]:
            emit(child, depth + 1)
        for site in end_sites[joint]:
            lines.extend(
                [
                    f"{pad}\tEnd Site",
                    f"{pad}\t{{",
                    f"{pad}\t\tOFFSET {_exact_vector(site.offset)}",
                    f"{pad}\t}}",
                ]
            )
        lines.append(f"{pad}}}")

    for root in (j for j, p in enumerate(skeleton.parents) if p < 0):
        emit(root, 0)
    return lines


def _exact(value: float) -> str:
    """Shortest decimal that reads back as exactly `value`, never in exponent form."""
    return np.format_float_positional(float(value), unique=True, trim="-")


def _exact_vector(vector: np.ndarray) -> str:
    return " ".join(_exact(v) for v in vector)
