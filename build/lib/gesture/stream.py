"""`python -m gesture.stream checkpoint=PATH input=WAV output=BVH [url=ws://HOST:PORT] [realtime=true]`.

Streams a speech file in chunks of `chunk_ms` through a streaming checkpoint, in process (the
default) or through a running `gesture.serve` (`url`; then `checkpoint` is not needed), as fast as
it goes or at the pace of the speech (`realtime=true`); writes the motion that comes back as BVH
and prints the chunks' latency as percentiles, with the algorithmic latency of the checkpoint. In
process it is the compute latency of each `push`; through the server, chunks are sent without
waiting for the replies (as a live client does), and a chunk's latency runs from its sending to its
reply, so as fast as it goes it includes its wait behind the earlier chunks.
"""

from __future__ import annotations

import json
import ssl
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig

from gesture.audio import read_audio
from gesture.cli import command
from gesture.errors import InputError
from gesture.files import ensure_dir
from gesture.generation_files import write_motion
from gesture.generator import shorter_than_a_frame
from gesture.motion import Motion, parse_bvh
from gesture.streaming import StreamingGenerator, load_streaming_model
from gesture.streaming.protocol import StreamHeader, excerpt, frames_reply, hierarchy_reply, server_reply


@dataclass
class StreamResult:
    """What a stream gave back: the motion, each chunk's latency in seconds, what that latency
    measures, the algorithmic latency."""

    motion: Motion
    latencies: np.ndarray
    latency_kind: str
    algorithmic_latency_s: float

    def report(self) -> str:
        p50, p95, p99 = np.percentile(self.latencies * 1e3, [50, 95, 99])
        return (
            f"{self.motion.num_frames} frames; {self.latency_kind} p50 {p50:.1f} ms, p95 {p95:.1f} ms, "
            f"p99 {p99:.1f} ms over {self.latencies.shape[0]} chunks; algorithmic latency "
            f"{self.algorithmic_latency_s:.3f} s"
        )


def chunks(samples: np.ndarray, size: int, realtime_rate: int | None) -> Iterator[np.ndarray]:
    """`samples` in pieces of `size`; with `realtime_rate` (Hz) each piece only once the speech
    it holds would have been spoken."""
    began = time.perf_counter()
    for start in range(0, samples.shape[0], size):
        if realtime_rate is not None:
            time.sleep(max(0.0, began + (start + size) / realtime_rate - time.perf_counter()))
        yield samples[start : start + size]


def in_process(cfg: DictConfig, samples: np.ndarray, rate: int, pieces: Iterator[np.ndarray]) -> StreamResult:
    model = load_streaming_model(cfg.checkpoint, cfg.decoder_weights)
    generator = StreamingGenerator(model, rate)
    frames, latencies = [], []
    for piece in pieces:
        began = time.perf_counter()
        frames.append(generator.push(piece))
        latencies.append(time.perf_counter() - began)
    frames.append(generator.finish())
    motion = Motion(
        skeleton=model.template.skeleton, frame_time=1.0 / model.fps, values=np.concatenate(frames)
    )
    kind = "compute latency per chunk"
    return StreamResult(motion, np.array(latencies), kind, generator.algorithmic_latency_s)


def through_server(
    cfg: DictConfig, samples: np.ndarray, rate: int, pieces: Iterator[np.ndarray]
) -> StreamResult:
    """Stream `pieces` through the server at `cfg.url`: a thread sends them (at their pace) without
    waiting for replies, as a live client does, while this one reads the replies; a chunk's latency
    runs from its sending to its reply's arrival. InputError (one line) when the connection fails,
    the server refuses, closes or sends no reply for `cfg.timeout_s`, or a reply is over
    `cfg.max_reply_bytes` or not of the protocol's shape."""
    from websockets.exceptions import ConnectionClosed, InvalidStatus, WebSocketException
    from websockets.sync.client import connect

    header = StreamHeader(rate, 1, "f32le", cfg.token)
    try:
        with connect(
            cfg.url, max_size=cfg.max_reply_bytes, open_timeout=cfg.timeout_s, close_timeout=cfg.timeout_s,
            ssl=client_tls(cfg.url, cfg.cafile),
        ) as connection:  # fmt: skip
            connection.send(header.to_json())
            hierarchy = hierarchy_reply(_receive(connection, cfg.timeout_s, ("hierarchy",)))
            template = parse_bvh(hierarchy[0], source=f"{cfg.url}: hierarchy")
            channels = template.skeleton.num_channels
            sender = _Sender(connection, pieces)
            sender.start()
            frames, arrivals = [], []
            while (reply := _receive(connection, cfg.timeout_s, ("frames", "end")))["type"] != "end":
                frames.append(frames_reply(reply, len(arrivals), sum(map(len, frames)), channels))
                arrivals.append(time.perf_counter())
                sender.check_sent(len(arrivals) - 1)
            sender.raise_failure()
            _check_all_frames(sum(map(len, frames)), samples.shape[0] / rate, hierarchy[1])
    except TimeoutError:
        raise InputError(
            f"{cfg.url}: no answer from the server for {cfg.timeout_s:g} s (timeout_s)"
        ) from None
    except ConnectionClosed as closed:
        raise InputError(f"{cfg.url}: {_closed(closed, cfg.max_reply_bytes)}") from None
    except InvalidStatus as refused:
        raise InputError(
            f"{cfg.url}: the server refused the connection: HTTP {refused.response.status_code}"
        ) from None
    except InputError as error:
        raise InputError(f"{cfg.url}: {error}") from None
    except (OSError, WebSocketException) as error:
        raise InputError(f"{cfg.url}: streaming through the server failed: {error}") from None
    values = np.concatenate([np.zeros((0, channels)), *frames])
    motion = Motion(skeleton=template.skeleton, frame_time=hierarchy[1], values=values)
    latencies = [arrived - sent for arrived, sent in zip(arrivals, sender.sent, strict=False)]
    kind = "latency from a chunk's sending to its reply" + (
        "" if cfg.realtime else " (sent as fast as they go: a chunk's wait behind the earlier ones counts)"
    )
    return StreamResult(motion, np.array(latencies), kind, hierarchy[2])


SHORT_FRAMES = 2
"""The fewest frames a stream may end with is its audio's length in frames less this many (the
server's resampler and the frame boundaries may round either way)."""


def _check_all_frames(frames: int, seconds: float, frame_time: float) -> None:
    """InputError when a stream that sent `seconds` of audio ended with far fewer `frames` (of
    `frame_time` s) than that: motion cut short, out of step with the speech."""
    expected = int(seconds / frame_time)
    if frames < expected - SHORT_FRAMES:
        raise InputError(
            f"the server ended the stream after {frames} frames, where {seconds:.2f} s of audio makes "
            f"{expected} (motion cut short)"
        )


def client_tls(url: str, cafile: str | None) -> ssl.SSLContext | None:
    """The TLS context of a `wss://` URL: the system's certificate authorities, or only `cafile`'s
    (e.g. a server's self-signed certificate); None for `ws://`. InputError for `cafile` with
    `ws://` or a `cafile` that cannot be read."""
    if not url.startswith("wss://"):
        if cafile is not None:
            raise InputError(f"cafile is for wss:// URLs, but url={url}")
        return None
    try:
        return ssl.create_default_context(cafile=cafile)
    except (OSError, ssl.SSLError) as error:
        raise InputError(f"{cafile}: cannot read the certificate authorities: {error}") from None


def _receive(connection, timeout_s: float, kinds: tuple[str, ...]) -> dict:
    """The server's next message, of a type in `kinds` (`server_reply`); TimeoutError after
    `timeout_s` without one."""
    return server_reply(connection.recv(timeout=timeout_s), kinds)


def _closed(closed, max_reply_bytes: int) -> str:
    """What a connection that closed before the end of the stream says, for the error line."""
    if closed.sent is not None and closed.sent.code == 1009:
        return f"a reply over {max_reply_bytes} bytes (max_reply_bytes): not a gesture.serve reply"
    if closed.rcvd is not None:
        reason = f" ({excerpt(closed.rcvd.reason, 125)})" if closed.rcvd.reason else ""
        return f"the server closed the connection before the stream's end: {closed.rcvd.code}{reason}"
    return "the connection was lost before the stream's end"


class _Sender(threading.Thread):
    """Sends a stream's audio pieces, then its end, on its own thread: `sent` holds each piece's
    sending time (perf_counter seconds); a closed connection stops it (the reader reports why)."""

    def __init__(self, connection, pieces: Iterator[np.ndarray]) -> None:
        super().__init__(name="gesture-stream-sender", daemon=True)
        self.connection = connection
        self.pieces = pieces
        self.sent: list[float] = []
        self.ended = False  # the end message is being sent
        self.failure: BaseException | None = None

    def run(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            for piece in self.pieces:
                self.sent.append(time.perf_counter())
                self.connection.send(piece.astype("<f4").tobytes())
            self.ended = True
            self.connection.send(json.dumps({"type": "end"}))
        except ConnectionClosed:
            pass
        except BaseException as error:  # reported by the reading thread
            self.failure = error

    def check_sent(self, chunk: int) -> None:
        """InputError unless message `chunk` (the audio's, then the end's) has been sent: a reply to
        one not sent yet is not the server's."""
        if chunk > len(self.sent) or (chunk == len(self.sent) and not self.ended):
            raise InputError(f"the server answered chunk {chunk} before it was sent")

    def raise_failure(self) -> None:
        """Once the end reply is in: raise what stopped the sending, if anything did."""
        self.join()
        if self.failure is not None:
            raise self.failure


def stream(cfg: DictConfig) -> StreamResult:
    torch.set_num_threads(int(cfg.threads))
    samples, rate = read_audio(cfg.input)
    size = round(rate * cfg.chunk_ms / 1000) if cfg.chunk_ms > 0 else 0
    if size < 1:
        raise InputError(
            f"chunk_ms must be at least one sample of {cfg.input} ({1000 / rate:.3g} ms at {rate} Hz), "
            f"got {cfg.chunk_ms}"
        )
    pieces = chunks(samples, size, rate if cfg.realtime else None)
    if cfg.url is None and cfg.checkpoint is None:
        raise InputError(
            "give checkpoint=PATH (stream in process) or url=ws://HOST:PORT (through gesture.serve)"
        )
    result = (through_server if cfg.url else in_process)(cfg, samples, rate, pieces)
    if result.motion.num_frames == 0:
        raise shorter_than_a_frame(cfg.input, round(1 / result.motion.frame_time))
    ensure_dir(Path(cfg.output).parent)
    write_motion(result.motion, Path(cfg.output))
    print(f"wrote {cfg.output}: {result.report()}")
    return result


main = command("stream")(stream)


if __name__ == "__main__":
    main()
