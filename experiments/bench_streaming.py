"""Benchmark: real-time streaming at paper size (+experiment=genea22_streaming, random weights), on CPU.

A checkpoint of the paper-size banded net is written the project's way, then speech-like audio is
pushed through `gesture.streaming` in 33 ms chunks (one frame of audio each), as fast as it goes,
with float32 and with int8 decoder weights, on one torch thread. One stream
(`StreamingGenerator`): the compute latency from a chunk's arrival (the `push` call) to its frames
coming back, as p50 / p95 / p99; the real-time factor is the compute time over the audio's
duration. Concurrent streams: N streams through the server's `Ticks` (its tick cadence and share
from conf/serve.yaml), their messages arriving at real-time pace with staggered phases; each
frame's lateness runs from its message's arrival to its reply. N streams are sustained when every
stream's p95 lateness stays within `LATENESS_BOUND_S` and does not grow over the run (by at most
`GROWTH_BOUND_S`), at every count up to N. Exactness: the largest difference between a stream's BVH values stepped with
N - 1 others and alone (float32: float rounding; int8: a rounding may cross a quantization step,
which free-running decoding carries on). The algorithmic latency (the features' and the encoder's
look-ahead, `StreamingModel.algorithmic_latency_s`) comes from the config.
Run as `python -m experiments.bench_streaming [--seconds S]`.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from experiments.checkpoints import random_checkpoint
from experiments.speech import speech_like
from experiments.targets import BenchReport, Target
from gesture.config import compose_config
from gesture.motion import Motion
from gesture.serve import Ticks
from gesture.streaming import StreamingGenerator, StreamScheduler, load_streaming_model
from gesture.synthetic.skeleton import demo_skeleton

EXPERIMENT, SECONDS, CONCURRENT_S, STREAM_COUNTS = "genea22_streaming", 10.0, 6.0, (1, 2, 4, 6, 8)
LATENCY_GOAL_S, STREAMS_GOAL, LATENESS_BOUND_S, GROWTH_BOUND_S = 0.4, 4, 0.1, 0.05
"""Goals: algorithmic latency at most 0.4 s; p95 compute per chunk within the chunk (33 ms);
at least 4 concurrent real-time streams on 2 cores. N streams are sustained when every stream's
p95 frame lateness is within LATENESS_BOUND_S (a tick's wait plus its compute, with room) and no
stream's lateness grew by more than GROWTH_BOUND_S over the run."""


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


def concurrent(
    model, audios: list[np.ndarray], chunk: int, tick_s: float, max_tick_audio_s: float
) -> tuple[np.ndarray, list[np.ndarray]]:
    """All `audios` streamed together the way `gesture.serve` runs them: through one `Ticks`, each
    stream's `chunk`-sample messages arriving at real-time pace with its own phase (stream k starts
    k / len(audios) of a chunk later), each sent once its previous reply came back (as a real-time
    client does). Returns each frame's lateness (seconds from its message's arrival, or its due time
    when the previous reply was later, to its reply), in message order `(streams, frames)` flattened
    per stream, and each stream's frames."""
    ticks = Ticks(StreamScheduler(model), tick_s, max_tick_audio_s)
    chunk_s = chunk / model.sample_rate

    async def one(k: int, audio: np.ndarray, began: float) -> tuple[list[float], np.ndarray]:
        stream_id = ticks.scheduler.open()
        lateness, frames = [], []
        for j, start in enumerate(range(0, audio.shape[0] - chunk + 1, chunk)):
            due = began + (k / len(audios) + j + 1) * chunk_s  # when the message's audio is complete
            await asyncio.sleep(due - time.perf_counter())
            arrived = max(due, time.perf_counter())
            values = await ticks.compute(stream_id, audio[start : start + chunk])
            lateness += [time.perf_counter() - arrived] * values.shape[0]
            frames.append(values)
        ticks.close(stream_id)
        return lateness, np.concatenate(frames)

    async def run() -> list[tuple[list[float], np.ndarray]]:
        began = time.perf_counter()
        return await asyncio.gather(*(one(k, audio, began) for k, audio in enumerate(audios)))

    results = asyncio.run(run())
    ticks.pool.shutdown()
    return [np.array(lateness) for lateness, _ in results], [frames for _, frames in results]


def growth(lateness: np.ndarray) -> float:
    """Seconds by which a stream's frame lateness grew from its first quarter of frames to its last."""
    quarter = max(1, lateness.shape[0] // 4)
    return float(lateness[-quarter:].mean() - lateness[:quarter].mean())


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
    serve = compose_config("serve", ["checkpoint=unused"])
    tick_s, share_s = float(serve.tick_ms) / 1000, float(serve.max_tick_audio_s)
    run_samples = round(min(CONCURRENT_S, seconds) * model.sample_rate)
    rows = ["| precision | p50 ms | p95 ms | p99 ms | RTF | " + " | ".join(
        f"p95 lateness / growth ms, {n} streams" for n in STREAM_COUNTS) + " | real-time streams | largest difference together vs alone | ms per frame by step, one stream |",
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
        lateness, growths, difference, sustained = {}, {}, 0.0, 0
        for n in STREAM_COUNTS:  # real time: each count takes CONCURRENT_S seconds
            each_lateness, frames = concurrent(
                each, [a[:run_samples] for a in audios[:n]], chunk, tick_s, share_s
            )
            lateness[n] = max(float(np.percentile(late, 95)) for late in each_lateness)
            growths[n] = max(growth(late) for late in each_lateness)
            shared = min(frames[0].shape[0], alone.shape[0])
            difference = max(difference, float(np.abs(frames[0][:shared] - alone[:shared]).max()))
            if lateness[n] > LATENESS_BOUND_S or growths[n] > GROWTH_BOUND_S:
                break  # more streams only fall further behind
            sustained = n
        rtf = latencies.sum() / (latencies.shape[0] * chunk_s)
        cells = " | ".join(
            f"{lateness[n] * 1e3:.0f} / {growths[n] * 1e3:+.0f}" if n in lateness else "not run"
            for n in STREAM_COUNTS
        )
        stages = stage_costs(each, audios[0], chunk)
        split = ", ".join(f"{name} {ms:.1f}" for name, ms in stages.items())
        rows.append(
            f"| {weights} | {p50:.1f} | {p95:.1f} | {p99:.1f} | {rtf:.3f} | {cells} | {sustained} | "
            f"{difference:.1e} | {split} |"
        )
        limit = (
            f"one stream per frame, ms: {split}; N streams stepped together share each decoder weight "
            f"read, worst stream's p95 frame lateness {' / '.join(f'{t * 1e3:.0f}' for t in lateness.values())} ms "
            f"at {' / '.join(str(n) for n in lateness)} streams, on 2 cores other jobs share "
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
        f"{date.today().isoformat()}. {seconds:.0f} s of audio per single-stream case, chunks of {chunk} samples ({chunk_s * 1e3:.1f} ms) at "
        f"{model.sample_rate} Hz; algorithmic latency {model.algorithmic_latency_s:.3f} s; machine load "
        f"average {load_before:.1f} before and {os.getloadavg()[0]:.1f} after, on {os.cpu_count()} cores "
        "that other jobs share. N streams: the server's ticks (`gesture.serve.Ticks`, tick "
        f"{tick_s * 1e3:.1f} ms, at most {share_s:g} s of each stream per tick), each stream's messages arriving "
        f"at real-time pace for {min(CONCURRENT_S, seconds):.0f} s, phases staggered by 1/N of a chunk; cells: "
        "the worst stream's p95 frame lateness (from its message's arrival to its reply) / how much its lateness "
        f"grew from the first quarter to the last; sustained: p95 within {LATENESS_BOUND_S * 1e3:.0f} ms and growth "
        f"within {GROWTH_BOUND_S * 1e3:.0f} ms at every count up to N (counts after the first failure not run)."
        "\n\n" + "\n".join(rows)
    )
    return BenchReport(markdown, targets)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=SECONDS)
    print(main(parser.parse_args().seconds))
