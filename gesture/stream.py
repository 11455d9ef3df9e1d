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
import threading
import time
from collections.abc import Callable, Iterator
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
from gesture.streaming.protocol import StreamHeader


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
    runs from its sending to its reply's arrival."""
    from websockets.exceptions import WebSocketException
    from websockets.sync.client import connect

    header = StreamHeader(rate, 1, "f32le")
    try:
        with connect(cfg.url, max_size=None, open_timeout=cfg.timeout_s) as connection:
            receive: Callable[[], dict] = lambda: _reply(connection.recv(timeout=cfg.timeout_s), cfg.url)  # noqa: E731
            connection.send(header.to_json())
            hierarchy = receive()
            sender = _Sender(connection, pieces)
            sender.start()
            frames, arrivals = [], []
            while (reply := receive())["type"] != "end":
                frames += reply["frames"]
                arrivals.append((reply["chunk"], time.perf_counter()))
            sender.join()
            sender.raise_failure()
    except (OSError, TimeoutError, WebSocketException) as error:
        raise InputError(f"{cfg.url}: streaming through the server failed: {error}") from None
    template = parse_bvh(hierarchy["bvh"], source=f"{cfg.url}: hierarchy")
    values = np.array([frame["values"] for frame in frames]).reshape(-1, template.skeleton.num_channels)
    motion = Motion(skeleton=template.skeleton, frame_time=hierarchy["frame_time"], values=values)
    latencies = [arrived - sender.sent[chunk] for chunk, arrived in arrivals if chunk < len(sender.sent)]
    kind = "latency from a chunk's sending to its reply" + (
        "" if cfg.realtime else " (sent as fast as they go: a chunk's wait behind the earlier ones counts)"
    )
    return StreamResult(motion, np.array(latencies), kind, hierarchy["algorithmic_latency_s"])


class _Sender(threading.Thread):
    """Sends a stream's audio pieces, then its end, on its own thread: `sent` holds each piece's
    sending time (perf_counter seconds); a closed connection stops it (the reader reports why)."""

    def __init__(self, connection, pieces: Iterator[np.ndarray]) -> None:
        super().__init__(name="gesture-stream-sender", daemon=True)
        self.connection = connection
        self.pieces = pieces
        self.sent: list[float] = []
        self.failure: BaseException | None = None

    def run(self) -> None:
        from websockets.exceptions import ConnectionClosed

        try:
            for piece in self.pieces:
                self.sent.append(time.perf_counter())
                self.connection.send(piece.astype("<f4").tobytes())
            self.connection.send(json.dumps({"type": "end"}))
        except ConnectionClosed:
            pass
        except BaseException as error:  # reported by the reading thread
            self.failure = error

    def raise_failure(self) -> None:
        if self.failure is not None:
            raise self.failure


def _reply(message: str | bytes, url: str) -> dict:
    reply = json.loads(message)
    if reply.get("type") == "error":
        raise InputError(f"{url}: the server refused the stream: {reply.get('message')}")
    return reply


def stream(cfg: DictConfig) -> StreamResult:
    torch.set_num_threads(int(cfg.threads))
    samples, rate = read_audio(cfg.input)
    size = round(rate * cfg.chunk_ms / 1000)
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
