"""Benchmark: real-time factor of free-running generation at paper size (random weights, CPU).

RTF = wall time / audio duration, per file. Measured in the same run: the naive per-frame loop
(`decoder.step`'s LSTM call with oneDNN left on, 5 s of input, as oneDNN makes it slow), the net's
own `generate` (what `gesture.generate` runs: one-frame steps on transposed weight copies, the
encoder's share of the first layer's gates precomputed, oneDNN off), for one 60 s input and for 16
one-minute inputs in one batch. Each time
includes encoding; each is the best of two rounds in which all cases take turns. The last row is one matrix-vector product over as many bytes as the decoder
reads per frame: the memory-bandwidth floor of batch-1 decoding, which no exact fp32 method beats.
Run as `python -m experiments.bench_generate [--threads N]` (default: torch's thread count). On a
machine shared with other jobs use --threads 1: threads that wait for each other at every one of
the per-frame products make multi-threaded stepping many times slower when a core is busy.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch

from experiments.profiling import operator_profile
from gesture.config import paper_net
from gesture.model.decoder import FrameStepper
from gesture.model.seq2seq import HybridSeq2Seq

FPS, SECONDS, FILES, NAIVE_SECONDS, ROUNDS = 30, 60, 16, 5, 2


def naive_generate(net: HybridSeq2Seq, audio: torch.Tensor, start_pose: torch.Tensor) -> torch.Tensor:
    """The per-frame loop with oneDNN on: `audio (B, T, A)`, `start_pose (B, P)` -> `(B, T, P)`."""
    with torch.inference_mode():
        encoding = net.encode(audio)
        decoder = net.decoder
        state = decoder.initial_state(audio.shape[0], audio)
        pose, poses = start_pose, []
        for t in range(audio.shape[1]):
            hidden, state = decoder.lstm(decoder.lstm_input(pose, encoding[:, t])[:, None], state)
            pose = decoder.output(hidden[:, 0])
            poses.append(pose)
    return torch.stack(poses, dim=1)


def best_times(runs: dict[str, Callable[[], torch.Tensor]], rounds: int) -> tuple[dict[str, float], dict]:
    """Best wall seconds of each run over `rounds` rounds that take turns (so that every run gets
    the quiet moments of a shared machine alike), and each run's last result."""
    best = dict.fromkeys(runs, float("inf"))
    results = {}
    for _ in range(rounds):
        for name, run in runs.items():
            start = time.perf_counter()
            results[name] = run()
            if results[name].is_cuda:
                torch.cuda.synchronize()
            best[name] = min(best[name], time.perf_counter() - start)
    return best, results


def bandwidth_floor(weight_bytes: int, repeats: int = 20) -> float:
    """Best seconds of one float32 matrix-vector product reading `weight_bytes` of matrix."""
    matrix = torch.randn(weight_bytes // 4 // 1024, 1024)
    vector = torch.randn(1024)
    return best_times({"mat-vec": lambda: matrix @ vector}, repeats)[0]["mat-vec"]


def main(threads: int | None = None, device: str = "cpu") -> str:
    """Run the measurement (on `threads` torch threads, None: the default; on `device`); a
    Markdown table of wall times, RTF per file and speed-ups."""
    if device == "cuda" and not torch.cuda.is_available():
        return "bench_generate: SKIPPED, --device cuda asked for but no CUDA device is available"
    if threads is not None:
        torch.set_num_threads(threads)
    torch.manual_seed(0)
    net = paper_net().eval().to(device)
    stepper = FrameStepper(net.decoder)
    frames = SECONDS * FPS
    one = torch.randn(1, frames, net.encoder.audio_dim, device=device)
    many = torch.randn(FILES, frames, net.encoder.audio_dim, device=device)
    start_one = torch.zeros(1, net.decoder.pose_dim, device=device)
    start_many = torch.zeros(FILES, net.decoder.pose_dim, device=device)
    naive_frames = NAIVE_SECONDS * FPS

    times, results = best_times(
        {
            "naive": lambda: naive_generate(net, one[:, :naive_frames], start_one),
            "reference": lambda: net.generate(one, start_one),
            "batched reference": lambda: net.generate(many, start_many),
        },
        ROUNDS,
    )
    difference = float((results["naive"] - results["reference"][:, :naive_frames]).abs().max())
    floor_s = bandwidth_floor(stepper.weight_bytes_per_frame())

    def rtf(seconds: float, audio_seconds: float, files: int = 1) -> float:
        return seconds / (audio_seconds * files)

    baseline = rtf(times["naive"], NAIVE_SECONDS)
    rows = [
        ("naive loop, oneDNN on (baseline)", 1, NAIVE_SECONDS, times["naive"], baseline),
        ("net.generate", 1, SECONDS, times["reference"], rtf(times["reference"], SECONDS)),
        ("net.generate, batched", FILES, SECONDS, times["batched reference"],
         rtf(times["batched reference"], SECONDS, FILES)),
    ]  # fmt: skip
    lines = [
        "| decoding | files | audio per file (s) | wall (s) | RTF per file | speed-up vs naive loop |",
        "|---|---|---|---|---|---|",
    ]
    lines += [f"| {n} | {f} | {a} | {w:.2f} | {r:.4f} | {baseline / r:.2f}x |" for n, f, a, w, r in rows]
    weight_mb = stepper.weight_bytes_per_frame() / 1e6
    lines += [
        f"| bandwidth floor: {weight_mb:.1f} MB mat-vec per frame | 1 | {SECONDS} | {floor_s * frames:.2f} | "
        f"{rtf(floor_s * frames, SECONDS):.4f} | {baseline / rtf(floor_s * frames, SECONDS):.2f}x |",
        "",
        f"Decoder weights read per frame: {weight_mb:.1f} MB; at batch 1 that is "
        f"{weight_mb / 1e3 / (times['reference'] / frames):.1f} GB/s (the floor's mat-vec reaches "
        f"{weight_mb / 1e3 / floor_s:.1f} GB/s). Largest difference net.generate vs the naive loop "
        f"over {naive_frames} frames: {difference:.1e} (random weights, and each frame feeds the next, "
        f"so float rounding compounds; tests/test_model_seq2seq.py checks equality within 1e-5 on small nets). Torch threads: {torch.get_num_threads()}.",
    ]
    lines += [
        "",
        f"Where batch-1 generation of {NAIVE_SECONDS} s spends its time (torch.profiler): the per-frame "
        "matrix products, each reading a weight matrix from memory.",
        "",
        operator_profile(lambda: net.generate(one[:, :naive_frames], start_one)),
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="generation speed at paper size")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's own)")
    parser.add_argument("--device", default="cpu", help="cpu or cuda (skipped when no GPU is present)")
    args = parser.parse_args()
    print(main(args.threads, args.device))
