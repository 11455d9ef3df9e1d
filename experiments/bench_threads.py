"""Benchmark: decoding with 1 and with 2 torch threads, on the machine as it is and with one core kept busy.

Run as `python -m experiments.bench_threads`. The paper-size net (random weights) generates from
`SECONDS` of input with float32 decoding (and int8 where its engine is available), batch 1 and a
batch of `FILES` files, each case with 1 and with 2 threads, in rounds that take turns. Then the
same again while a busy loop of this benchmark's own (a subprocess spinning for at most
`BUSY_LIMIT_S` seconds) occupies one core. The load average before each phase is reported: on a
machine shared with other jobs "idle" means "without our busy loop", not a quiet machine.
The verdict compares the thread count `gesture.generate`'s default (conf/generate.yaml `threads`)
picks at the start of each phase with the better of the two in every case.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable

import torch

from experiments.configs import paper_net
from experiments.targets import BenchReport, Target
from gesture.config import compose_config
from gesture.decoding import build_decoding
from gesture.decoding.int8_step import int8_engine_available
from gesture.generate import decoding_threads

FPS, SECONDS, FILES, ROUNDS = 30, 5, 4, 1
THREADS = (1, 2)
BUSY_LIMIT_S = 600
"""The busy loop ends by itself after this long, even if the benchmark dies."""
SLOWDOWN_TARGET = 1.25
"""The default thread count should be at most this much slower than the better count in every case."""
QUICK = {"seconds": 2}
"""`main`'s sizes in `make bench-quick`."""


def busy_core() -> subprocess.Popen:
    """Start a subprocess that spins one core for at most BUSY_LIMIT_S seconds."""
    spin = f"import time\nend = time.time() + {BUSY_LIMIT_S}\nwhile time.time() < end:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", spin])


def time_cases(cases: dict[str, Callable[[], torch.Tensor]]) -> dict[tuple[str, int], float]:
    """Best wall seconds of each case at each thread count, over ROUNDS rounds that take turns."""
    best: dict[tuple[str, int], float] = {}
    for _ in range(ROUNDS):
        for name, run in cases.items():
            for threads in THREADS:
                torch.set_num_threads(threads)
                start = time.perf_counter()
                run()
                seconds = time.perf_counter() - start
                best[name, threads] = min(seconds, best.get((name, threads), float("inf")))
                print(
                    f"bench_threads: {name}, {threads} thread(s): {seconds:.2f} s",
                    file=sys.stderr,
                    flush=True,
                )
    return best


def main(seconds: int = SECONDS) -> BenchReport:
    """Measure `seconds` of input without and with a busy core; a Markdown table and the default's
    worst slowdown."""
    previous = torch.get_num_threads()
    torch.manual_seed(0)
    net = paper_net().eval()
    frames = seconds * FPS
    one, many = (
        torch.randn(1, frames, net.encoder.audio_dim),
        torch.randn(FILES, frames, net.encoder.audio_dim),
    )
    weights = ["float32", *(["int8"] if int8_engine_available() else [])]

    def generate(decode, audio: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode():
            return decode(net.encode(audio), torch.zeros(audio.shape[0], net.decoder.pose_dim))

    cases: dict[str, Callable[[], torch.Tensor]] = {}
    for weight in weights:
        decode = build_decoding(net, weight)
        cases[f"{weight}, batch 1"] = lambda decode=decode: generate(decode, one)
        cases[f"{weight}, batch {FILES}"] = lambda decode=decode: generate(decode, many)
    generate(build_decoding(net, "float32"), one[:, :FPS])  # warm-up
    cfg = compose_config("generate", ["checkpoint=unused", "input=unused"])
    phases, loads, chosen = {}, {}, {}

    def phase(name: str) -> None:
        loads[name] = os.getloadavg()[0]
        picked = decoding_threads(cfg.threads, cfg.threads_idle_sample_s)
        chosen[name] = picked if picked is not None else os.cpu_count()
        phases[name] = time_cases(cases)

    phase("as it is")
    spinner = busy_core()
    try:
        time.sleep(1.0)
        phase("one core busy")
    finally:
        spinner.kill()
        spinner.wait()
    torch.set_num_threads(previous)
    lines = [
        f"{seconds} s of input per file, best of {ROUNDS} rounds; wall seconds per generation "
        f"(encoding + decoding). Machine: {os.cpu_count()} cores; 1-minute load average before each phase: "
        + ", ".join(f"{name} {load:.1f}" for name, load in loads.items())
        + ".",
        "",
        "| machine | case | 1 thread (s) | 2 threads (s) | 2 threads / 1 thread | default picks | default / better |",
        "|---|---|---|---|---|---|---|",
    ]
    slowdowns = []
    for name, best in phases.items():
        for case in cases:
            one_thread, two_threads = best[case, 1], best[case, 2]
            picked = min(max(chosen[name], THREADS[0]), THREADS[-1])
            slowdown = best[case, picked] / min(one_thread, two_threads)
            slowdowns.append(slowdown)
            lines.append(
                f"| {name} | {case} | {one_thread:.2f} | {two_threads:.2f} | {two_threads / one_thread:.2f} | "
                f"{chosen[name]} | {slowdown:.2f} |"
            )
    lines += ["", f"Default of `gesture.generate` (conf/generate.yaml): `threads={cfg.threads}`."]
    target = Target(
        f"decoding on the default threads={cfg.threads}, worst case / better thread count",
        max(slowdowns),
        SLOWDOWN_TARGET,
        "{:.2f}x",
        limit=f"load average up to {max(loads.values()):.1f} on {os.cpu_count()} cores",
    )
    return BenchReport("\n".join(lines), [target])


if __name__ == "__main__":
    print(main())
