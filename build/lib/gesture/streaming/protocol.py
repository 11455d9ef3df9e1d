"""The streaming WebSocket protocol, shared by the server (gesture.serve) and the client (gesture.stream).

A JSON header (sample rate, channels, sample format), then binary PCM in; the BVH hierarchy, then
JSON pose frames out; `{"type": "end"}` closes a stream; bad input gets `{"type": "error"}` and a
close. docs/streaming.md ("Protocol") describes every message, unit and limit.
"""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass

import numpy as np

from gesture.errors import InputError
from gesture.motion import Motion, format_bvh

SAMPLE_FORMATS: dict[str, np.dtype] = {"s16le": np.dtype("<i2"), "f32le": np.dtype("<f4")}
"""PCM sample formats a stream may use, and their little-endian numpy types."""
FULL_SCALE = {"s16le": 32768.0, "f32le": 1.0}
FRAME_TIME_RANGE_S = (1e-3, 1.0)
"""The frame times (s) a client accepts from a server's hierarchy message: 1000 to 1 frames per second."""
LATENCY_RANGE_S = (0.0, 60.0)
"""The algorithmic latencies (s) a client accepts from a server's hierarchy message."""

# WebSocket close codes (RFC 6455) of a refusal: unsupported data, policy violation, message too big,
# internal error, try again later.
UNSUPPORTED, POLICY, TOO_BIG, INTERNAL_ERROR, TRY_LATER = 1003, 1008, 1009, 1011, 1013


def excerpt(value: object, limit: int) -> str:
    """`value` as an ASCII-escaped `repr` (control and non-ASCII characters as escapes), cut to at
    most `limit` characters plus a note of how many more it had: safe to put in a reply or a log."""
    text = ascii(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


class Refusal(Exception):
    """Bad input from a client: `message` goes to it as an error message, then the connection closes
    with `code`."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class StreamLimits:
    """What a client may ask for and send (conf/serve.yaml): the header sample rates in Hz and the
    channel counts, seconds of audio in one message, the largest sample magnitude (full scale 1.0),
    a text message's bytes, JSON nesting depth and characters of one number, and the characters of a
    client's value quoted back in a reply or a log line."""

    sample_rates: list[int]
    max_channels: int
    max_message_s: float
    max_amplitude: float
    max_text_bytes: int
    max_json_depth: int
    max_number_chars: int
    excerpt_chars: int


class StreamHeader:
    """A parsed stream header: `sample_rate` Hz, `channels`, `format` (a key of SAMPLE_FORMATS)."""

    def __init__(self, sample_rate: int, channels: int, sample_format: str, token: str | None = None) -> None:
        self.sample_rate = sample_rate
        self.channels = channels
        self.format = sample_format
        self.token = token

    def to_json(self) -> str:
        header = {"sample_rate": self.sample_rate, "channels": self.channels, "format": self.format}
        return json.dumps(header if self.token is None else {**header, "token": self.token})

    @property
    def frame_bytes(self) -> int:
        """Bytes of one sample of every channel."""
        return self.channels * SAMPLE_FORMATS[self.format].itemsize

    def duration_s(self, message: bytes) -> float:
        """Seconds of audio a binary PCM message holds."""
        return len(message) / self.frame_bytes / self.sample_rate

    def samples(self, message: bytes, max_amplitude: float) -> np.ndarray:
        """A binary PCM message -> `(n,)` float32 mono samples (full scale 1.0, channels averaged);
        InputError unless it holds whole samples of every channel, all finite and within
        +-`max_amplitude`."""
        if len(message) % self.frame_bytes:
            raise InputError(
                f"an audio message of {len(message)} bytes is not whole {self.format} samples of "
                f"{self.channels} channel(s) ({self.frame_bytes} bytes each)"
            )
        pcm = np.frombuffer(message, dtype=SAMPLE_FORMATS[self.format]).reshape(-1, self.channels)
        scaled = pcm.astype(np.float32) / np.float32(FULL_SCALE[self.format])
        if not np.isfinite(scaled).all():
            raise InputError("audio holds NaN or infinity")
        if np.abs(scaled).max(initial=0.0) > max_amplitude:
            raise InputError(
                f"audio holds samples beyond +-{max_amplitude:g} (max_amplitude; full scale is 1.0): "
                "send samples scaled to full scale 1.0"
            )
        return scaled.mean(axis=1, dtype=np.float32)


def parse_json(message: str, limits: StreamLimits) -> object:
    """A client's JSON text message, parsed once it is within `limits` (its bytes, its nesting depth
    and the characters of each number: Python's own parser fails deep inside on a very deep or a
    very long one); InputError naming the limit it is over, or the parser's complaint."""
    size = len(message.encode())
    if size > limits.max_text_bytes:
        raise InputError(
            f"a text message of {size} bytes is over the limit of {limits.max_text_bytes} (max_text_bytes)"
        )
    depth = longest = run = 0
    in_string = escaped = False
    for character in message:
        if in_string:
            escaped, in_string = (not escaped and character == "\\"), escaped or character != '"'
            continue
        run = run + 1 if character in NUMBER_CHARACTERS else 0
        longest = max(longest, run)
        in_string = character == '"'
        depth += (character in "[{") - (character in "]}")
        if depth > limits.max_json_depth:
            raise InputError(f"the JSON nests deeper than {limits.max_json_depth} (max_json_depth)")
    if longest > limits.max_number_chars:
        raise InputError(
            f"the JSON holds a number over {limits.max_number_chars} characters (max_number_chars)"
        )
    try:
        return json.loads(message)
    except json.JSONDecodeError as error:
        raise InputError(f"not JSON: {error}") from None


NUMBER_CHARACTERS = frozenset("0123456789+-.eE")
"""The characters a JSON number is made of, outside strings."""


def parse_header(message: str | bytes, limits: StreamLimits) -> StreamHeader:
    """The first message of a stream -> its header; InputError naming what is wrong (a client's
    value quoted as a short `excerpt`)."""
    if not isinstance(message, str):
        raise InputError(
            'the first message must be a JSON text header such as {"sample_rate": 16000, "channels": 1, '
            '"format": "s16le"}, got binary data'
        )
    try:
        header = parse_json(message, limits)
    except InputError as error:
        raise InputError(f"the header: {error}") from None
    if not isinstance(header, dict):
        raise InputError(f"the header must be a JSON object, got {type(header).__name__}")
    rate, channels, sample_format = header.get("sample_rate"), header.get("channels", 1), header.get("format")
    token = header.get("token")
    quote = lambda value: excerpt(value, limits.excerpt_chars)  # noqa: E731
    if not (_whole(rate) and rate in limits.sample_rates):
        raise InputError(
            f"header sample_rate must be one of {', '.join(map(str, limits.sample_rates))} Hz "
            f"(sample_rates), got {quote(rate)}"
        )
    if not (_whole(channels) and 1 <= channels <= limits.max_channels):
        raise InputError(
            f"header channels must be 1 to {limits.max_channels} (max_channels), got {quote(channels)}"
        )
    if not (isinstance(sample_format, str) and sample_format in SAMPLE_FORMATS):
        raise InputError(f"header format must be one of {sorted(SAMPLE_FORMATS)}, got {quote(sample_format)}")
    if token is not None and not isinstance(token, str):
        raise InputError(f"header token must be a string, got {type(token).__name__}")
    return StreamHeader(rate, channels, sample_format, token)


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def hierarchy_message(template: Motion, fps: int, latency_s: float) -> str:
    """The server's answer to a header: the skeleton (BVH without frames) and its channel names."""
    empty = Motion(
        skeleton=template.skeleton, frame_time=1.0 / fps, values=np.zeros((0, template.values.shape[1]))
    )
    skeleton = template.skeleton
    names = [
        f"{joint}.{channel}"
        for joint, channels in zip(skeleton.names, skeleton.channels, strict=True)
        for channel in channels
    ]
    return json.dumps(
        {
            "type": "hierarchy",
            "bvh": format_bvh(empty),
            "fps": fps,
            "frame_time": 1.0 / fps,
            "channels": names,
            "algorithmic_latency_s": latency_s,
        }
    )


def frames_message(chunk: int, first_index: int, fps: int, values: np.ndarray) -> str:
    """Frames `first_index..` of a stream, determined by its audio message `chunk`."""
    frames = [
        {"index": first_index + i, "time": (first_index + i) / fps, "values": row}
        for i, row in enumerate(values.tolist())
    ]
    return json.dumps({"type": "frames", "chunk": chunk, "frames": frames})


def error_message(message: str) -> str:
    return json.dumps({"type": "error", "message": message})


def server_reply(message: str | bytes, kinds: tuple[str, ...]) -> dict:
    """A server's message, parsed, when it is a JSON object of one of the types `kinds`; an error
    message raises InputError with its text, anything else InputError saying what came (a short
    `excerpt`)."""
    try:
        reply = json.loads(message) if isinstance(message, str) else None
    except (json.JSONDecodeError, RecursionError, ValueError):
        reply = None
    if isinstance(reply, dict) and reply.get("type") == "error":
        raise InputError(f"the server refused the stream: {excerpt(reply.get('message'), 300)}")
    if not (isinstance(reply, dict) and reply.get("type") in kinds):
        raise InputError(
            f"expected a {' or '.join(kinds)} message from the server, got {excerpt(message, 80)}"
        )
    return reply


def hierarchy_reply(reply: dict) -> tuple[str, float, float]:
    """A hierarchy message's BVH text, frame time (s) and algorithmic latency (s); InputError unless
    they are a string and numbers within FRAME_TIME_RANGE_S and LATENCY_RANGE_S."""
    bvh, frame_time, latency_s = (reply.get(key) for key in ("bvh", "frame_time", "algorithmic_latency_s"))
    if not (isinstance(bvh, str) and _number(frame_time) and _number(latency_s)):
        raise InputError(
            "the server's hierarchy message lacks its bvh text, frame_time or algorithmic_latency_s"
        )
    for name, value, (low, high) in (
        ("frame_time", frame_time, FRAME_TIME_RANGE_S),
        ("algorithmic_latency_s", latency_s, LATENCY_RANGE_S),
    ):
        if not low <= value <= high:
            raise InputError(
                f"the server's hierarchy message: {name} {value:g} is not within {low:g}..{high:g} s"
            )
    return bvh, float(frame_time), float(latency_s)


def frames_reply(reply: dict, chunk: int, first_index: int, channels: int) -> np.ndarray:
    """A frames message's values `(n, channels)` float64, when it answers audio message `chunk` with
    frames `first_index..` in order; InputError naming what is wrong."""
    if reply.get("chunk") != chunk:
        raise InputError(
            f"the server answered chunk {excerpt(reply.get('chunk'), 20)} where chunk {chunk} was due"
        )
    frames = reply.get("frames")
    if not isinstance(frames, list) or not all(isinstance(frame, dict) for frame in frames):
        raise InputError(f"the server's reply to chunk {chunk} holds no list of frames")
    if [frame.get("index") for frame in frames] != list(range(first_index, first_index + len(frames))):
        raise InputError(f"the server's reply to chunk {chunk} does not hold frames {first_index}.. in order")
    if not frames:
        return np.zeros((0, channels))
    rows = [frame.get("values") for frame in frames]
    values = None
    if all(isinstance(row, list) and all(type(value) in (int, float) for value in row) for row in rows):
        with contextlib.suppress(ValueError):  # rows of different lengths
            values = np.array(rows, dtype=np.float64)
    if values is None or values.shape != (len(frames), channels) or not np.isfinite(values).all():
        raise InputError(
            f"the server's reply to chunk {chunk} holds frames that are not {channels} finite values each"
        )
    return values


def _number(value: object) -> bool:
    """Whether a JSON value is a number (not a boolean)."""
    return type(value) in (int, float)
