"""The streaming WebSocket protocol, shared by the server (gesture.serve) and the client (gesture.stream).

1. The client sends a text message, a JSON header:
   `{"sample_rate": 16000, "channels": 1, "format": "s16le"}` (format: "s16le" 16-bit signed or
   "f32le" 32-bit float little-endian PCM, channels interleaved and averaged to mono).
2. The server answers `{"type": "hierarchy", "bvh": ..., "fps": ..., "frame_time": ...,
   "channels": [...], "algorithmic_latency_s": ...}`: the skeleton's BVH text up to and including
   `Frame Time`, with no frames, and the channel names (`JOINT.Xrotation`, ...) in BVH order.
3. The client sends binary messages of PCM; the server answers each with `{"type": "frames",
   "chunk": k, "frames": [{"index": i, "time": s, "values": [...]}, ...]}`: the k-th audio message
   (from 0) and the frames it determined (maybe none), values in BVH channel order.
4. The client sends the text message `{"type": "end"}`; the server sends the last frames (as one
   more "frames" message with the chunk number of the end message) and `{"type": "end", "frames": n}`,
   then closes the connection.
Any bad input gets `{"type": "error", "message": ...}` and a close; the server keeps serving others.
"""

from __future__ import annotations

import json

import numpy as np

from gesture.errors import InputError
from gesture.motion import Motion, format_bvh

SAMPLE_FORMATS: dict[str, np.dtype] = {"s16le": np.dtype("<i2"), "f32le": np.dtype("<f4")}
"""PCM sample formats a stream may use, and their little-endian numpy types."""
FULL_SCALE = {"s16le": 32768.0, "f32le": 1.0}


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

    def samples(self, message: bytes) -> np.ndarray:
        """A binary PCM message -> `(n,)` float32 mono samples (full scale 1.0); InputError unless
        it holds whole samples of every channel, all finite."""
        if len(message) % self.frame_bytes:
            raise InputError(
                f"an audio message of {len(message)} bytes is not whole {self.format} samples of "
                f"{self.channels} channel(s) ({self.frame_bytes} bytes each)"
            )
        pcm = np.frombuffer(message, dtype=SAMPLE_FORMATS[self.format]).reshape(-1, self.channels)
        samples = pcm.astype(np.float32).mean(axis=1, dtype=np.float32) / np.float32(FULL_SCALE[self.format])
        if not np.isfinite(samples).all():
            raise InputError("audio holds NaN or infinity")
        return samples


def parse_header(message: str | bytes, max_sample_rate: int) -> StreamHeader:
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
    if not isinstance(rate, int) or isinstance(rate, bool) or not 0 < rate <= max_sample_rate:
        raise InputError(
            f"header sample_rate must be a whole number of Hz in 1..{max_sample_rate}, got {rate!r}"
        )
    if not isinstance(channels, int) or isinstance(channels, bool) or not 1 <= channels <= 8:
        raise InputError(f"header channels must be 1 to 8, got {channels!r}")
    if sample_format not in SAMPLE_FORMATS:
        raise InputError(f"header format must be one of {sorted(SAMPLE_FORMATS)}, got {sample_format!r}")
    return StreamHeader(rate, channels, sample_format)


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
