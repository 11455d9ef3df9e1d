"""Benchmark: real-time streaming at paper size (+experiment=genea22_streaming, random weights), on CPU.

A checkpoint of the paper-size banded net is written the project's way, then speech-like audio is
pushed through `gesture.streaming` in 33 ms chunks (one frame of audio each), as fast as it goes,
with float32 and with int8 decoder weights, on one torch thread. One stream
(`StreamingGenerator`): the compute latency from a chunk's arrival (the `push` call) to its frames
coming back, as p50 / p95 / p99; the real-time factor is the compute time over the audio's
duration. Concurrent streams, through real WebSocket connections on loopback: one server process
per precision (`python -m gesture.serve`, conf/serve.yaml's settings, one torch thread) and N
clients at once in this process (so on the same 2 cores), each sending CONCURRENT_S seconds of
audio as 33 ms messages at real-time pace, phases staggered by 1/N of a chunk, without waiting for
replies (as a microphone does), then the end message, while reading every reply. A frame's lag is
its arrival at the client minus the moment its speech was sent (the stream's start plus the
frame's time): the algorithmic latency, up to one chunk for the audio message that completes what
the frame needs, the server's wait for a tick and its compute, and the sockets (the frames of the
end's reply are left out: they are determined without look-ahead). N streams are sustained when,
for every stream, the p95 lag beyond the algorithmic latency is within one chunk plus
`LATENESS_BOUND_S` and the lag grew by at most `GROWTH_BOUND_S` from the first quarter of the
frames to the last (`gesture.streaming.lateness.lateness_growth`: a server that falls behind real
time grows with the run), at every count up to N; the counts run in `ROUNDS` rounds and the
best round is reported, with every round's count. Exactness: the largest difference between
stream 0's BVH values through the server (its ticks regroup the audio, beside N - 1 others) and
those of one `StreamingGenerator` push of all its audio (float32: float rounding; int8: a rounding
may cross a quantization step, which free-running decoding carries on, even for one stream).
The algorithmic latency (the features' and the encoder's look-ahead,
`StreamingModel.algorithmic_latency_s`) comes from the config.
Run as `python -m experiments.bench_streaming [--seconds S]`.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import queue
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import AsyncExitStack, contextmanager
from dataclasses import dataclass
from datetime import date
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from websockets.asyncio.client import ClientConnection, connect

from experiments.bench_generate import PROBE_PRODUCTS, bandwidth_probe
from experiments.checkpoints import random_checkpoint
from experiments.speech import speech_like
from experiments.targets import BenchReport, Target
from gesture.config import compose_config
from gesture.motion import Motion
from gesture.streaming import StreamingGenerator, load_streaming_model
from gesture.streaming.capacity import cpu_class
from gesture.streaming.lateness import lateness_growth
from gesture.streaming.protocol import StreamHeader
from gesture.synthetic.skeleton import demo_skeleton

EXPERIMENT, SECONDS, CONCURRENT_S, STREAM_COUNTS = "genea22_streaming", 10.0, 8.0, (1, 2, 4, 6, 8)
LATENCY_GOAL_S, STREAMS_GOAL, LATENESS_BOUND_S, GROWTH_BOUND_S = 0.4, 4, 0.1, 0.05
"""Goals: algorithmic latency at most 0.4 s; p95 compute per chunk within the chunk (33 ms);
at least 4 concurrent real-time streams on 2 cores. N streams are sustained when every stream's
p95 frame lag beyond the algorithmic latency is within a chunk (the wait for the message that
completes a frame's audio) plus LATENESS_BOUND_S (a tick's wait plus its compute, with room) and
no stream's lag grew by more than GROWTH_BOUND_S over its CONCURRENT_S seconds (long enough for
a server that drifts behind real time to show it)."""
ROUNDS = 2
"""Rounds of the whole count sequence per precision: on cores that other jobs share, one round can
meet a burst of theirs; the target reports the best round and every round's count."""
QUICK = {"seconds": 5.0, "rounds": 1, "counts": (1, 2, 4), "concurrent_s": 4.0}
"""`main`'s sizes in `make bench-quick`."""
SERVER_START_S, SERVER_STOP_S, DRAIN_S = 120.0, 10.0, 15.0
"""Seconds a server may take to start listening and to stop after Ctrl-C (then it is killed), and
that N streams may take past CONCURRENT_S to connect, catch up and end (then they count as not
sustained)."""
BANDWIDTH_ROUNDS = 3
"""Rounds of `bench_generate`'s bandwidth probe for the header line; the best one is reported."""
SERVING = re.compile(r"serving .* on (ws://\S+:\d+) ")
"""The server's log line once it listens (on its stdout, Hydra's console log)."""


def paper_checkpoint(path: Path, experiment: str) -> Path:
    """A checkpoint of `+experiment=experiment`'s net with random weights, on the demo skeleton at
    rest (all channels 0), audio std 50."""
    cfg = compose_config("train", [f"+experiment={experiment}", "paths.output_dir=unused"])
    config = {key: OmegaConf.to_container(cfg[key], resolve=True) for key in ("model", "data")}
    skeleton = demo_skeleton()
    template = Motion(
        skeleton=skeleton, frame_time=1 / cfg.data.fps, values=np.zeros((1, skeleton.num_channels))
    )
    return random_checkpoint(path, config, template, (0.0, 50.0))


def machine_header(weight_bytes: int) -> str:
    """The CPU class (`gesture.streaming.capacity.cpu_class`: model, AVX-512 or AVX2 only, VNNI or
    not) and cores, and the memory bandwidth measured as `bench_generate` does (float32 mat-vec
    products over `weight_bytes`, PROBE_PRODUCTS back to back, the best of BANDWIDTH_ROUNDS)."""
    products = bandwidth_probe(weight_bytes, "cpu", PROBE_PRODUCTS)
    products()  # warm-up: the first pass pages the matrix in
    seconds = []
    for _ in range(BANDWIDTH_ROUNDS):
        start = time.perf_counter()
        products()
        seconds.append(time.perf_counter() - start)
    return (
        f"CPU: {cpu_class()}, {os.cpu_count()} cores; measured memory bandwidth "
        f"{weight_bytes * PROBE_PRODUCTS / min(seconds) / 1e9:.1f} GB/s (float32 mat-vec over "
        f"{weight_bytes / 1e6:.1f} MB, {PROBE_PRODUCTS} back to back, best of {BANDWIDTH_ROUNDS})"
    )


def chunk_latencies(generator: StreamingGenerator, audio: np.ndarray, chunk: int) -> np.ndarray:
    """Seconds each `push` of `chunk` samples took, one stream as fast as it goes."""
    seconds = []
    for start in range(0, audio.shape[0] - chunk + 1, chunk):
        began = time.perf_counter()
        generator.push(audio[start : start + chunk])
        seconds.append(time.perf_counter() - began)
    return np.array(seconds)


def stage_costs(model, audio: np.ndarray, chunk: int) -> dict[str, float]:
    """Milliseconds per frame of each step of one stream (features, encoder, decoder, BVH values),
    timed around the scheduler's calls while one `StreamingGenerator` pushes `audio` in `chunk`s."""
    generator = StreamingGenerator(model)
    scheduler = generator.scheduler
    spent = dict.fromkeys(("features", "encoder", "decoder", "BVH values"), 0.0)

    def timed(name: str, function):
        def run(*args):
            began = time.perf_counter()
            result = function(*args)
            spent[name] += time.perf_counter() - began
            return result

        return run

    scheduler._push = timed("features", scheduler._push)
    scheduler.encoder.push = timed("encoder", scheduler.encoder.push)
    scheduler._decode = timed("decoder", scheduler._decode)
    scheduler.motion.convert = timed("BVH values", scheduler.motion.convert)
    chunk_latencies(generator, audio, chunk)
    return {name: seconds / generator.frames_out * 1e3 for name, seconds in spent.items()}


@contextmanager
def serving(checkpoint: Path, weights: str, folder: Path) -> Iterator[str]:
    """A `python -m gesture.serve` process on `checkpoint` with `weights` decoder weights and one
    torch thread, on a free loopback port, its Hydra run folder under `folder`: yields its URL once
    it listens, then stops it (Ctrl-C, a kill after SERVER_STOP_S), also when the caller fails."""
    command = [
        sys.executable, "-m", "gesture.serve", f"checkpoint={checkpoint}", "host=127.0.0.1", "port=0",
        f"decoder_weights={weights}", "threads=1", f"hydra.run.dir={folder}/serve-{weights}",
    ]  # fmt: skip
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    try:
        yield listening_url(process)
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(SERVER_STOP_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def listening_url(process: subprocess.Popen) -> str:
    """The URL a starting server's log line names (`SERVING`); its output is read on (and dropped)
    in a thread until it exits. RuntimeError with its output so far when the output ends first or
    the line does not come within SERVER_START_S."""
    found: queue.Queue[str | None] = queue.Queue()
    output: list[str] = []

    def read() -> None:
        for line in process.stdout:
            output.append(line)
            if match := SERVING.search(line):
                found.put(match[1])
        found.put(None)

    threading.Thread(target=read, daemon=True).start()
    try:
        url = found.get(timeout=SERVER_START_S)
    except queue.Empty:
        url, how = None, f"no serving line within {SERVER_START_S:g} s"
    else:
        how = "it exited" if url is None else ""
    if url is None:
        raise RuntimeError(
            f"`{' '.join(process.args)}` did not start serving ({how}); its output:\n" + "".join(output)
        )
    return url


def server_reply(message: str | bytes, kinds: tuple[str, ...]) -> dict:
    """A server message, parsed; RuntimeError with it when its type is not one of `kinds`."""
    reply = json.loads(message)
    if reply.get("type") not in kinds:
        raise RuntimeError(f"expected a {' or '.join(kinds)} message from the server, got {message[:500]!r}")
    return reply


async def one_stream(
    connection: ClientConnection, audio: np.ndarray, chunk: int, chunk_s: float, start: float
) -> tuple[np.ndarray, np.ndarray]:
    """One client after its header: `audio`'s `chunk`-sample messages, message j sent at `start +
    (j + 1) * chunk_s` (perf_counter s: when its audio is complete, had it been spoken from `start`)
    without waiting for replies, then the end, while every reply is read. Returns each frame's lag
    `(frames,)`, its arrival minus (`start` plus its time), s, and the frames' values `(frames,
    channels)`, for the replies to audio messages."""
    messages = audio.shape[0] // chunk

    async def send() -> None:
        for j in range(messages):
            await asyncio.sleep(start + (j + 1) * chunk_s - time.perf_counter())
            await connection.send(audio[j * chunk : (j + 1) * chunk].astype("<f4").tobytes())
        await connection.send(json.dumps({"type": "end"}))

    async def receive() -> tuple[np.ndarray, np.ndarray]:
        lag, values = [], []
        while True:
            message = await connection.recv()
            arrived = time.perf_counter()
            reply = server_reply(message, ("frames", "end"))
            if reply["type"] == "end":
                return np.array(lag), np.array(values)
            if reply["chunk"] < messages:
                lag += [arrived - start - frame["time"] for frame in reply["frames"]]
                values += [frame["values"] for frame in reply["frames"]]

    _, frames = await asyncio.gather(send(), receive())
    return frames


async def streams_through(
    url: str, audios: list[np.ndarray], chunk: int, rate: int
) -> list[tuple[np.ndarray, np.ndarray]]:
    """All `audios` (float32 mono at `rate` Hz) through the server at `url` at once, a connection
    each: every header answered first, then stream k starts k / len(audios) of a chunk after the
    first (`one_stream`). Returns `one_stream`'s lags and values of each."""
    chunk_s = chunk / rate
    async with AsyncExitStack() as stack:
        connections = [await stack.enter_async_context(connect(url, max_size=None)) for _ in audios]
        for connection in connections:
            await connection.send(StreamHeader(rate, 1, "f32le").to_json())
            server_reply(await connection.recv(), ("hierarchy",))
        began = time.perf_counter()
        return await asyncio.gather(
            *(
                one_stream(connection, audio, chunk, chunk_s, began + k / len(audios) * chunk_s)
                for k, (connection, audio) in enumerate(zip(connections, audios, strict=True))
            )
        )


@dataclass(frozen=True)
class Lags:
    """How N streams through the server kept up, each the largest over the streams: the p50 and p95
    of a frame's lag beyond the algorithmic latency, and the lag's growth over the run, s (all inf:
    the streams did not end within CONCURRENT_S + DRAIN_S)."""

    p50: float
    p95: float
    growth: float

    def sustained(self, chunk_s: float) -> bool:
        """Whether every stream kept real time (the bounds of the module docstring)."""
        return self.p95 <= chunk_s + LATENESS_BOUND_S and self.growth <= GROWTH_BOUND_S

    def cell(self) -> str:
        """p95 / growth in ms, for the table."""
        return f"{self.p95 * 1e3:.0f} / {self.growth * 1e3:+.0f}" if math.isfinite(self.p95) else "timed out"

    def summary(self) -> str:
        """p50, p95 and growth in ms, for a target's limit."""
        if not math.isfinite(self.p95):
            return "timed out"
        return f"p50 {self.p50 * 1e3:.0f} / p95 {self.p95 * 1e3:.0f}, growth {self.growth * 1e3:+.0f} ms"


def lags_through(
    url: str, audios: list[np.ndarray], chunk: int, rate: int, latency_s: float
) -> tuple[Lags, np.ndarray | None]:
    """`audios` streamed through the server at `url` together (`streams_through`), against the
    algorithmic latency `latency_s`: their `Lags` and stream 0's values `(frames, channels)` (None
    when they did not end in time)."""
    try:
        streams = asyncio.run(
            asyncio.wait_for(streams_through(url, audios, chunk, rate), CONCURRENT_S + DRAIN_S)
        )
    except asyncio.TimeoutError:
        return Lags(math.inf, math.inf, math.inf), None
    beyond = [lag - latency_s for lag, _ in streams]
    lags = Lags(
        p50=max(float(np.percentile(late, 50)) for late in beyond),
        p95=max(float(np.percentile(late, 95)) for late in beyond),
        growth=max(lateness_growth(lag) for lag, _ in streams),
    )
    return lags, streams[0][1]


def sustained_streams(
    url: str,
    streamed: list[np.ndarray],
    alone: np.ndarray,
    chunk: int,
    rate: int,
    latency_s: float,
    counts: tuple[int, ...],
) -> tuple[dict[int, Lags], int, float]:
    """One round: `counts` streams in turn through the server at `url`, up to the first count
    not sustained. Returns each count's lags, the most streams sustained at every count up to it,
    and the largest difference of stream 0's values from `alone` (its frames pushed at once)."""
    lags, sustained, difference = {}, 0, 0.0
    for n in counts:  # real time: each count takes as long as the streamed audio
        lags[n], values = lags_through(url, streamed[:n], chunk, rate, latency_s)
        if values is not None:
            shared = min(values.shape[0], alone.shape[0])
            difference = max(difference, float(np.abs(values[:shared] - alone[:shared]).max()))
        if not lags[n].sustained(chunk / rate):
            break  # more streams only fall further behind
        sustained = n
    return lags, sustained, difference


def main(
    seconds: float = SECONDS,
    rounds: int = ROUNDS,
    counts: tuple[int, ...] = STREAM_COUNTS,
    concurrent_s: float = CONCURRENT_S,
) -> BenchReport:
    """The benchmark: `seconds` of audio per single-stream case, `rounds` rounds of the stream
    `counts`, each stream sending `concurrent_s` seconds (at most CONCURRENT_S)."""
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="bench-streaming-") as folder:  # until the servers are done
        return measure(Path(folder), seconds, rounds, counts, min(concurrent_s, CONCURRENT_S))


def measure(
    folder: Path, seconds: float, rounds: int, counts: tuple[int, ...], concurrent_s: float
) -> BenchReport:
    """The benchmark (see `main`), its checkpoint and the servers' run folders in `folder`."""
    load_before = os.getloadavg()[0]
    path = paper_checkpoint(folder / "paper_streaming.ckpt", EXPERIMENT)
    models = {weights: load_streaming_model(path, weights) for weights in ("float32", "int8")}
    model = models["float32"]
    chunk = model.sample_rate // model.fps
    chunk_s = chunk / model.sample_rate
    latency_s = model.algorithmic_latency_s
    audio = speech_like(seconds, model.sample_rate, seed=0)
    streamed = [speech_like(concurrent_s, model.sample_rate, seed) for seed in range(max(counts))]
    warm = speech_like(2.0, model.sample_rate, seed=100)
    columns = [f"p95 lag beyond latency / growth ms, {n} streams" for n in counts]
    columns += [
        "real-time streams (rounds)",
        "largest difference from one push",
        "ms per frame by step, one stream",
    ]
    rows = ["| precision | p50 ms | p95 ms | p99 ms | RTF | " + " | ".join(columns) + " |",
            "|---|---|---|---|---|" + "---|" * len(columns)]  # fmt: skip
    targets = [
        Target(
            f"algorithmic latency, s ({EXPERIMENT})",
            latency_s,
            LATENCY_GOAL_S,
            limit="the features' look-ahead (4 delta frames, half an FFT window) plus num_blocks x future frames",
        )
    ]
    for weights, each in models.items():
        chunk_latencies(StreamingGenerator(each), warm, chunk)
        latencies = chunk_latencies(StreamingGenerator(each), audio, chunk)
        p50, p95, p99 = np.percentile(latencies, [50, 95, 99]) * 1e3
        alone = StreamingGenerator(each).push(streamed[0])
        with serving(path, weights, folder) as url:
            measured = [
                sustained_streams(url, streamed, alone, chunk, model.sample_rate, latency_s, counts)
                for _ in range(rounds)
            ]
        lags, sustained, difference = max(measured, key=lambda round_: round_[1])
        difference = max(round_[2] for round_ in measured)
        rtf = latencies.sum() / (latencies.shape[0] * chunk_s)
        each_round = ", ".join(str(round_[1]) for round_ in measured)
        cells = " | ".join(lags[n].cell() if n in lags else "not run" for n in counts)
        stages = stage_costs(each, audio, chunk)
        split = ", ".join(f"{name} {ms:.1f}" for name, ms in stages.items())
        rows.append(
            f"| {weights} | {p50:.1f} | {p95:.1f} | {p99:.1f} | {rtf:.3f} | {cells} | {sustained} ({each_round}) | "
            f"{difference:.1e} | {split} |"
        )
        limit = (
            f"one stream per frame, ms: {split}; N streams stepped together share each decoder weight "
            "read; through the server (real sockets, clients not waiting for replies), the worst "
            "stream's frame lag beyond the algorithmic latency: "
            + "; ".join(f"{n} streams {lag.summary()}" for n, lag in lags.items())
            + f" (bounds: p95 {(chunk_s + LATENESS_BOUND_S) * 1e3:.1f} ms, growth {GROWTH_BOUND_S * 1e3:.0f} ms), "
            f"on 2 cores other jobs share (load average {load_before:.1f})"
        )
        targets.append(
            Target(
                f"p95 compute per 33 ms chunk, ms, one stream ({weights})",
                p95,
                chunk_s * 1e3,
                fmt="{:.1f}",
                limit=limit,
            )  # fmt: skip
        )
        targets.append(
            Target(
                f"concurrent real-time streams, 2 cores ({weights})",
                sustained,
                STREAMS_GOAL,
                fmt="{:.0f}",
                higher_is_better=True,
                limit=limit,
                rounds=tuple(round_[1] for round_ in measured),
            )  # fmt: skip
        )
    decoder_bytes = sum(p.numel() * p.element_size() for p in model.generator.net.decoder.parameters())
    markdown = (
        f"{date.today().isoformat()}. {machine_header(decoder_bytes)}. {seconds:.0f} s of audio per single-stream case, chunks of {chunk} samples ({chunk_s * 1e3:.1f} ms) at "
        f"{model.sample_rate} Hz; algorithmic latency {latency_s:.3f} s; machine load "
        f"average {load_before:.1f} before and {os.getloadavg()[0]:.1f} after, on {os.cpu_count()} cores "
        "that other jobs share. N streams: real WebSocket connections on loopback to a `python -m "
        "gesture.serve` process per precision (conf/serve.yaml's settings, one torch thread), from N "
        f"clients in the benchmark's process (on the same cores), each sending {concurrent_s:.0f} s of audio "
        "as one-chunk messages at real-time pace, phases staggered by 1/N of a chunk, without waiting for "
        "replies; a frame's lag runs from when its speech was sent (the stream's start plus the frame's "
        "time) to its arrival at the client (the frames of the end's reply, determined without "
        "look-ahead, left out). Cells: the largest over the streams of the p95 lag beyond the algorithmic "
        "latency / of the lag's growth from the first quarter of the frames to the last; sustained: for "
        f"every stream p95 beyond the latency within a chunk plus {LATENESS_BOUND_S * 1e3:.0f} ms "
        f"({(chunk_s + LATENESS_BOUND_S) * 1e3:.1f} ms) and growth within {GROWTH_BOUND_S * 1e3:.0f} ms, "
        f"at every count up to N (counts after the first failure not run); {rounds} rounds, cells from "
        "the best."
        "\n\n" + "\n".join(rows)
    )
    return BenchReport(markdown, targets)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--seconds", type=float, default=SECONDS, help="seconds of audio per single-stream case"
    )
    print(main(parser.parse_args().seconds))
