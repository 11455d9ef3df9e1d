"""The streaming WebSocket protocol, shared by the server (gesture.serve) and the client (gesture.stream).

A JSON header (sample rate, channels, sample format), then binary PCM in; the BVH hierarchy, then
JSON pose frames out; `{"type": "end"}` closes a stream; bad input gets `{"type": "error"}` and a
close. docs/streaming.md ("Protocol") describes every message, unit and limit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from gesture.errors import InputError
from gesture.motion import Motion, format_bvh

SAMPLE_FORMATS: dict[str, np.dtype] = {"s16le": np.dtype("<i2"), "f32le": np.dtype("<f4")}
"""PCM sample formats a stream may use, and their little-endian numpy types."""
FULL_SCALE = {"s16le": 32768.0, "f32le": 1.0}

# WebSocket close codes (RFC 6455) of a refusal: unsupported data, policy violation, message too big,
# internal error, try again later.
UNSUPPORTED, POLICY, TOO_BIG, INTERNAL_ERROR, TRY_LATER = 1003, 1008, 1009, 1011, 1013


class Refusal(Exception):
    """Bad input from a client: `message` goes to it as an error message, then the connection closes
    with `code`."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class StreamLimits:
    """What a client may ask for and send (conf/serve.yaml): header sample rates in Hz and channel
    counts, seconds of audio in one message, and the largest sample magnitude (full scale 1.0)."""

    min_sample_rate: int
    max_sample_rate: int
    max_channels: int
    max_message_s: float
    max_amplitude: float


class StreamHeader:
    """A parsed stream header: `sample_rate` Hz, `channels`, `format` (a key of SAMPLE_FORMATS)."""

    def __init__(self, sample_rate: int, channels: int, sample_format: str) -> None:
        self.sample_rate = sample_rate
        self.channels = channels
        self.format = sample_format

    def to_json(self) -> str:
        return json.dumps({"sample_rate": self.sample_rate, "channels": self.channels, "format": self.format})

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


def parse_header(message: str | bytes, limits: StreamLimits) -> StreamHeader:
    """The first message of a stream -> its header; InputError naming what is wrong."""
    if not isinstance(message, str):
        raise InputError(
            'the first message must be a JSON text header such as {"sample_rate": 16000, "channels": 1, '
            '"format": "s16le"}, got binary data'
        )
    try:
        header = json.loads(message)
    except json.JSONDecodeError as error:
        raise InputError(f"the header is not JSON: {error}") from None
    if not isinstance(header, dict):
        raise InputError(f"the header must be a JSON object, got {type(header).__name__}")
    rate, channels, sample_format = header.get("sample_rate"), header.get("channels", 1), header.get("format")
    if not _whole_in(rate, limits.min_sample_rate, limits.max_sample_rate):
        raise InputError(
            f"header sample_rate must be a whole number of Hz in {limits.min_sample_rate}..{limits.max_sample_rate} "
            f"(min_sample_rate, max_sample_rate), got {rate!r}"
        )
    if not _whole_in(channels, 1, limits.max_channels):
        raise InputError(
            f"header channels must be 1 to {limits.max_channels} (max_channels), got {channels!r}"
        )
    if sample_format not in SAMPLE_FORMATS:
        raise InputError(f"header format must be one of {sorted(SAMPLE_FORMATS)}, got {sample_format!r}")
    return StreamHeader(rate, channels, sample_format)


def _whole_in(value: object, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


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
