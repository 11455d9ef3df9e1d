"""Benchmark: real-time streaming at paper size (+experiment=genea22_streaming, random weights), on CPU.

A checkpoint of the paper-size banded net is written the project's way, then speech-like audio is
pushed through `gesture.streaming` in 33 ms chunks (one frame of audio each), as fast as it goes,
with float32 and with int8 decoder weights, on one torch thread. One stream
(`StreamingGenerator`): the compute latency from a chunk's arrival (the `push` call) to its frames
coming back, as p50 / p95 / p99; the real-time factor is the compute time over the audio's
duration. Concurrent streams: N streams in one `StreamScheduler` (as `gesture.serve` runs them),
each getting its next chunk every tick and all stepped together in one batch; each stream's chunk
latency is its tick's wall time (every chunk of a tick arrives at its start), so the p95 of each
stream is the p95 of the ticks. Each count runs `ROUNDS` times on a part of the audio, the counts
interleaved, and the median of the rounds' p95 is reported; N streams are sustained in real time
when that p95 stays within the chunk (33 ms) at every count up to N. Exactness: the largest difference between a stream's BVH values stepped with
N - 1 others and alone (float32: float rounding; int8: a rounding may cross a quantization step,
which free-running decoding carries on). The algorithmic latency (the features' and the encoder's
look-ahead, `StreamingModel.algorithmic_latency_s`) comes from the config.
Run as `python -m experiments.bench_streaming [--seconds S]`.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from experiments.checkpoints import random_checkpoint
from experiments.speech import speech_like
from experiments.targets import BenchReport, Target
from gesture.config import compose_config
from gesture.motion import Motion
from gesture.streaming import StreamingGenerator, StreamScheduler, load_streaming_model
from gesture.synthetic.skeleton import demo_skeleton

EXPERIMENT, SECONDS, STREAM_COUNTS, ROUNDS = "genea22_streaming", 10.0, (1, 2, 4, 6, 8, 12, 16), 3
LATENCY_GOAL_S, STREAMS_GOAL = 0.4, 4
"""Goals: algorithmic latency at most 0.4 s; p95 compute per chunk within the chunk (33 ms);
at least 4 concurrent real-time streams on 2 cores."""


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


def concurrent(model, audios: list[np.ndarray], chunk: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """All `audios` streamed together through one scheduler, a chunk of each per tick: the wall
    seconds of each tick, and each stream's frames."""
    scheduler = StreamScheduler(model)
    ids = [scheduler.open() for _ in audios]
    ticks, frames = [], [[] for _ in audios]
    for start in range(0, audios[0].shape[0] - chunk + 1, chunk):
        began = time.perf_counter()
        out = scheduler.step({i: audio[start : start + chunk] for i, audio in zip(ids, audios, strict=True)})
        ticks.append(time.perf_counter() - began)
        for k, i in enumerate(ids):
            frames[k].append(out[i])
    return np.array(ticks), [np.concatenate(f) for f in frames]


def main(seconds: float = SECONDS) -> BenchReport:
    torch.set_num_threads(1)
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench-streaming-") as folder:
        path = paper_checkpoint(Path(folder) / "paper_streaming.ckpt", EXPERIMENT)
        models = {weights: load_streaming_model(path, weights) for weights in ("float32", "int8")}
    model = models["float32"]
    chunk = model.sample_rate // model.fps
    chunk_s = chunk / model.sample_rate
    audios = [speech_like(seconds, model.sample_rate, seed) for seed in range(max(STREAM_COUNTS))]
    warm = speech_like(2.0, model.sample_rate, seed=100)
    round_samples = audios[0].shape[0] // ROUNDS
    rows = ["| precision | p50 ms | p95 ms | p99 ms | RTF | " + " | ".join(
        f"p95 ms, {n} streams" for n in STREAM_COUNTS) + " | real-time streams | largest difference together vs alone | ms per frame by step, one stream |",
        "|---|---|---|---|---|" + "---|" * len(STREAM_COUNTS) + "---|---|---|"]  # fmt: skip
    targets = [
        Target(
            f"algorithmic latency, s ({EXPERIMENT})",
            model.algorithmic_latency_s,
            LATENCY_GOAL_S,
            limit="the features' look-ahead (4 delta frames, half an FFT window) plus num_blocks x future frames",
        )
    ]
    for weights, each in models.items():
        chunk_latencies(StreamingGenerator(each), warm, chunk)
        latencies = chunk_latencies(StreamingGenerator(each), audios[0], chunk)
        p50, p95, p99 = np.percentile(latencies, [50, 95, 99]) * 1e3
        alone = StreamingGenerator(each).push(audios[0])
        rounds, difference = {n: [] for n in STREAM_COUNTS}, 0.0
        for _ in range(ROUNDS):  # the counts interleaved, so that the machine's load drifts over all alike
            for n in STREAM_COUNTS:
                times, frames = concurrent(each, [a[:round_samples] for a in audios[:n]], chunk)
                rounds[n].append(np.percentile(times, 95))
                shared = min(frames[0].shape[0], alone.shape[0])
                if shared:
                    difference = max(difference, float(np.abs(frames[0][:shared] - alone[:shared]).max()))
        ticks = {n: float(np.median(p95s)) for n, p95s in rounds.items()}
        sustained = max(
            [n for n in STREAM_COUNTS if all(ticks[m] <= chunk_s for m in STREAM_COUNTS if m <= n)], default=0
        )
        rtf = latencies.sum() / (latencies.shape[0] * chunk_s)
        cells = " | ".join(f"{tick * 1e3:.1f}" for tick in ticks.values())
        stages = stage_costs(each, audios[0], chunk)
        split = ", ".join(f"{name} {ms:.1f}" for name, ms in stages.items())
        rows.append(
            f"| {weights} | {p50:.1f} | {p95:.1f} | {p99:.1f} | {rtf:.3f} | {cells} | {sustained} | "
            f"{difference:.1e} | {split} |"
        )
        limit = (
            f"one stream per frame, ms: {split}; N streams stepped together share each decoder weight "
            f"read, p95 tick {' / '.join(f'{t * 1e3:.0f}' for t in ticks.values())} ms at "
            f"{' / '.join(str(n) for n in STREAM_COUNTS)} streams, on 2 cores other jobs share "
            f"(load average {load_before:.1f})"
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
            )  # fmt: skip
        )
    markdown = (
        f"{seconds:.0f} s of audio per case, chunks of {chunk} samples ({chunk_s * 1e3:.1f} ms) at "
        f"{model.sample_rate} Hz; algorithmic latency {model.algorithmic_latency_s:.3f} s; machine load "
        f"average {load_before:.1f} before and {os.getloadavg()[0]:.1f} after, on {os.cpu_count()} cores "
        "that other jobs share. The p95 of N streams is each stream's p95 chunk latency (a tick's wall time), "
        f"the median of {ROUNDS} rounds of {seconds / ROUNDS:.1f} s.\n\n" + "\n".join(rows)
    )
    return BenchReport(markdown, targets)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=SECONDS)
    print(main(parser.parse_args().seconds))
