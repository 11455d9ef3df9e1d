"""Benchmark: a real `python -m gesture.serve` (paper-size streaming net, random weights, int8 decoder
weights, one torch thread) under the attacks of issue 28, on loopback.

- Header echo: ATTACKERS clients from SOURCES loopback addresses reconnect for ATTACK_S seconds,
  each sending a header whose `sample_rate` is a string of ECHO_BYTES; the log file and stdout
  together grow by the bytes per second reported (goal LOG_GOAL).
- Memory: STREAMS clients stream at real-time pace for WARM_S seconds (the allocator's warm-up),
  then STREAMS new ones for MEMORY_S seconds; the server's resident memory (`/proc/PID/status`
  VmRSS) over the second round, per connection and extrapolated to an hour (goal MEMORY_GOAL_MB;
  allocator noise included).
- Fresh-rate churn: one client streams CHURN_S seconds at real-time pace in one-frame messages,
  alone and then while CHURNERS clients in another process open CHURN_CONNECTIONS connections
  evenly over those seconds, each with a sample rate never asked for before (issue 28: 320 of them
  stalled every stream); its p95 wait from a message's sending to its reply, the ratio of the two
  in the same run (goal CHURN_GOAL).

Run as `python -m experiments.bench_serve_abuse`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import multiprocessing
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from datetime import date
from pathlib import Path

import numpy as np
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from experiments.bench_streaming import EXPERIMENT, paper_checkpoint
from experiments.serve_process import ServerProcess
from experiments.speech import speech_like
from experiments.targets import BenchReport, Target

ATTACK_S, ATTACKERS, SOURCES, ECHO_BYTES, LOG_GOAL = 5.0, 64, 16, 250_000, 10_000.0
STREAMS, MEMORY_S, WARM_S, MEMORY_GOAL_MB = 4, 30.0, 15.0, 1.0
CHURN_S, CHURNERS, CHURN_CONNECTIONS, CHURN_GOAL = 6.0, 8, 320, 1.5
QUICK = {"memory_s": 6.0, "warm_s": 3.0}
"""`main`'s sizes in `make bench-quick`."""
RATE, CHUNK = 24000, 800
"""The streams' sample rate (the features') and message size (one frame, 33.3 ms)."""


def header(rate: object = RATE) -> str:
    return json.dumps({"sample_rate": rate, "channels": 1, "format": "f32le"})


async def refused(url: str, first: str, source: str) -> None:
    """Send `first` from loopback address `source` and wait for the close."""
    with contextlib.suppress(ConnectionClosed, OSError, InvalidStatus):
        async with connect(url, max_size=None, local_addr=(source, 0)) as connection:
            await connection.send(first)
            async for _ in connection:
                pass


async def attack(url: str) -> int:
    """The header-echo attack: how many headers were sent."""
    deadline, huge = time.monotonic() + ATTACK_S, header("y" * ECHO_BYTES)

    async def attacker(k: int) -> int:
        sent = 0
        while time.monotonic() < deadline:
            await refused(url, huge, f"127.0.0.{2 + k % SOURCES}")
            sent += 1
        return sent

    return sum(await asyncio.gather(*(attacker(k) for k in range(ATTACKERS))))


async def paced(url: str, seconds: float, source: str = "127.0.0.1") -> list[float]:
    """One client streaming `seconds` of speech at real-time pace without waiting for replies: each
    reply's wait after its message's sending, s."""
    audio = speech_like(seconds, RATE, seed=1)
    async with connect(url, local_addr=(source, 0)) as connection:
        await connection.send(header())
        await connection.recv()
        sent: list[float] = []

        async def send() -> None:
            began = time.perf_counter()
            for k in range(audio.shape[0] // CHUNK):
                await asyncio.sleep(began + (k + 1) * CHUNK / RATE - time.perf_counter())
                sent.append(time.perf_counter())
                await connection.send(audio[k * CHUNK : (k + 1) * CHUNK].astype("<f4").tobytes())
            await connection.send(json.dumps({"type": "end"}))

        sending, waits = asyncio.create_task(send()), []
        while (reply := json.loads(await connection.recv()))["type"] == "frames":
            if reply["chunk"] < len(sent):
                waits.append(time.perf_counter() - sent[reply["chunk"]])
        await sending
        return waits


async def churn(url: str) -> int:
    """CHURNERS clients opening CHURN_CONNECTIONS connections in all, evenly over CHURN_S seconds,
    each with a sample rate never asked for before: how many were opened."""
    began, interval = time.monotonic(), CHURN_S / CHURN_CONNECTIONS

    async def churner(k: int) -> int:
        opened = 0
        for n in range(k, CHURN_CONNECTIONS, CHURNERS):
            await asyncio.sleep(began + n * interval - time.monotonic())
            await refused(url, header(8001 + n), f"127.0.1.{k + 1}")
            opened += 1
        return opened

    return sum(await asyncio.gather(*(churner(k) for k in range(CHURNERS))))


def churn_in_a_process(url: str) -> int:
    """`churn` in this (worker) process, so that its clients do not delay the paced client's."""
    return asyncio.run(churn(url))


def with_churn(url: str) -> tuple[list[float], int]:
    """The paced client's waits while another process churns, and how many connections it opened."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        pool.submit(int).result()  # the worker is up before the paced client starts
        churning = pool.submit(churn_in_a_process, url)
        waits = asyncio.run(paced(url, CHURN_S))
        return waits, churning.result()


def resident_mb(pid: int) -> float:
    """A process's resident memory, MB (`/proc/PID/status` VmRSS)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for process {pid}")


async def memory_growth(url: str, pid: int, memory_s: float, warm_s: float) -> float:
    """MB per connection-hour: STREAMS paced streams for `warm_s` (the allocator's warm-up, not
    measured), then STREAMS new ones for `memory_s`, RSS from 1 s into them to 1 s before their end."""

    async def measure() -> tuple[float, float]:
        await asyncio.sleep(1.0)
        warm, began = resident_mb(pid), time.monotonic()
        await asyncio.sleep(memory_s - 2.0)
        return resident_mb(pid) - warm, time.monotonic() - began

    await asyncio.gather(*(paced(url, warm_s, f"127.0.2.{k + 1}") for k in range(STREAMS)))
    streams = [paced(url, memory_s, f"127.0.2.{k + 1}") for k in range(STREAMS)]
    (grown, seconds), *_ = await asyncio.gather(measure(), *streams)
    return grown / (STREAMS * seconds / 3600)


def main(memory_s: float = MEMORY_S, warm_s: float = WARM_S) -> BenchReport:
    """The three attacks on one server (memory: streams of `memory_s` after a `warm_s` warm-up)."""
    with tempfile.TemporaryDirectory(prefix="bench-serve-abuse-") as folder:
        checkpoint = paper_checkpoint(Path(folder) / "paper_streaming.ckpt", EXPERIMENT)
        load = os.getloadavg()[0]
        with ServerProcess(checkpoint, Path(folder) / "serve", "decoder_weights=int8") as server:
            before, began = server.log_bytes(), time.monotonic()
            attempts = asyncio.run(attack(server.url))
            log_rate = (server.log_bytes() - before) / (time.monotonic() - began)
            per_hour = asyncio.run(memory_growth(server.url, server.process.pid, memory_s, warm_s))
            quiet = float(np.percentile(asyncio.run(paced(server.url, CHURN_S)), 95))
            waits, opened = with_churn(server.url)
            churned = float(np.percentile(waits, 95))
    attack_text = f"{ATTACKERS} clients from {SOURCES} addresses, {ATTACK_S:g} s, {attempts} headers of {ECHO_BYTES} bytes"
    targets = [
        Target("log bytes per second under the header-echo attack", log_rate, LOG_GOAL, fmt="{:.0f}", limit=attack_text),
        Target(
            "server RSS growth per connection-hour, MB (extrapolated)", per_hour, MEMORY_GOAL_MB, fmt="{:.2f}",
            limit=f"{STREAMS} real-time streams for {memory_s - 2:g} s after a {warm_s:g} s warm-up; allocator noise included",
        ),
        Target(
            "paced client's p95 reply wait, fresh-rate churn / none", churned / quiet, CHURN_GOAL, fmt="{:.2f}",
            limit=f"p95 {quiet * 1e3:.0f} ms alone, {churned * 1e3:.0f} ms beside {CHURNERS} clients opening "
            f"{opened} connections with fresh rates in {CHURN_S:g} s",
        ),
    ]  # fmt: skip
    markdown = (
        f"{date.today().isoformat()}. `python -m gesture.serve` on +experiment={EXPERIMENT} (random weights, "
        f"int8 decoder weights, one torch thread), clients in this process on the same {os.cpu_count()} cores "
        f"(load average {load:.1f} before). Header echo: {attack_text}. Memory: {STREAMS} streams for "
        f"{memory_s:g} s. Churn: one real-time client for {CHURN_S:g} s, alone then beside {CHURNERS} "
        f"clients in another process opening {CHURN_CONNECTIONS} connections with fresh sample rates.\n\n"
        "| log bytes/s (attack) | RSS MB per connection-hour | p95 wait alone ms | p95 wait with churn ms | ratio |\n"
        "|---|---|---|---|---|\n"
        f"| {log_rate:.0f} | {per_hour:.2f} | {quiet * 1e3:.0f} | {churned * 1e3:.0f} | {churned / quiet:.2f} |"
    )
    return BenchReport(markdown, targets)


if __name__ == "__main__":
    print(main())
