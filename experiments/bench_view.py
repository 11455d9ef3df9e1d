"""Benchmark: the browser pages (docs/viewer.md) in a real headless Chromium, against the streaming
server's own algorithmic latency.

Viewer: `gesture.view`'s server in this process on 4 BVH files of the demo skeleton (`SECONDS` of
every rotation swinging, the speech beside the first), opened `ROUNDS` times: the page load (the
navigation's start) to its first drawn frame, from the page's `performance.now()`; then, playing,
the frames drawn per second with the 4 figures over `DRAW_S` seconds (requestAnimationFrame paced:
at most the display's 60 Hz), with the renderer the page got (SwiftShader: software rendering, on
this machine's CPU cores). Live: a real `python -m gesture.serve` on the demo streaming net
(+experiment=demo_streaming, random weights, one torch thread) and the live page fed by Chromium's
fake microphone from a speech-like WAV for `LIVE_S` seconds: each drawn frame's latency from the
moment its speech sample reached the page to the frame's drawing, p50 / p95, beside the server's
algorithmic latency at the page's sample rate, which no client can beat.
Each beside the empty scene's (`?figures=none`: the floor grid only, the same files loaded) in the
same run and browser, as the baseline: the page's cost of drawing the figures, apart from the
machine's load. Run as `python -m experiments.bench_view`.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile

from experiments.bench_streaming import paper_checkpoint
from experiments.browser import AUTOPLAY, SOFTWARE_WEBGL, Browser, fake_microphone
from experiments.serve_process import ServerProcess
from experiments.speech import speech_like
from experiments.targets import BenchReport, Target
from gesture.motion import Motion, write_bvh
from gesture.synthetic.skeleton import demo_skeleton
from gesture.web.library import load_figures
from gesture.web.viewer_server import ViewerServer

SECONDS, ROUNDS, DRAW_S, LIVE_S = 30.0, 3, 10.0, 10.0
QUICK = {"seconds": 10.0, "rounds": 1, "draw_s": 3.0, "live_s": 4.0}
"""`main`'s sizes in `make bench-quick`."""
FIGURES, FPS, RATE, SWING_DEGREES, SWING_HZ = 4, 30, 24000, 20.0, 0.5
LOAD_GOAL_S, DRAW_GOAL_FPS, LIVE_OVERHEAD_GOAL_S = 2.0, 30.0, 0.2
"""Goals: the first frame within 2 s of the page's load; at least 30 frames drawn per second with 4
figures (the motion's own rate: no frame of it skipped); the live p95 latency at most 0.2 s beyond
the algorithmic latency (a message of audio, a server tick, its compute, a drawn frame's wait for
the display's next refresh)."""
LOAD_TIMEOUT_S = 60.0


def swinging_takes(folder: Path, seconds: float) -> list[Path]:
    """FIGURES BVH files of the demo skeleton, every rotation channel swinging (each file at another
    phase), and speech-like audio beside the first; their paths."""
    skeleton = demo_skeleton()
    t = np.arange(int(seconds * FPS))[:, None] / FPS
    paths = []
    for k in range(FIGURES):
        values = SWING_DEGREES * np.sin(2 * np.pi * SWING_HZ * t + k + np.arange(skeleton.num_channels))
        positions = [column for j in range(skeleton.num_joints) for column in skeleton.position_columns(j)[0]]
        values[:, positions] = 0.0
        path = folder / f"take_{k}.bvh"
        write_bvh(Motion(skeleton=skeleton, frame_time=1 / FPS, values=values), path)
        paths.append(path)
    soundfile.write(paths[0].with_suffix(".wav"), speech_like(seconds, RATE), RATE)
    return paths


def load_and_draw(browser: Browser, url: str, draw_s: float) -> tuple[float, float, float, float, float]:
    """`url`'s page load to first frame (s), its `(scene, fetched)` seconds, then frames drawn per
    second while playing for `draw_s` seconds and the page's own milliseconds per drawn frame."""
    browser.open(url)
    browser.wait_for("window.viewer && window.viewer.firstFrameMs !== null", LOAD_TIMEOUT_S)
    first, scene, fetched = browser.evaluate("[viewer.firstFrameMs, viewer.sceneMs, viewer.fetchedMs]")
    browser.evaluate("viewer.play()")
    before, before_ms = browser.evaluate("[viewer.drawn, viewer.drawMs]")
    time.sleep(draw_s)
    after, after_ms = browser.evaluate("[viewer.drawn, viewer.drawMs]")
    drawn = after - before
    return first / 1000, scene / 1000, fetched / 1000, drawn / draw_s, (after_ms - before_ms) / drawn


def viewer_figures(
    paths: list[Path], rounds: int, draw_s: float
) -> tuple[list[float], list[tuple[float, float]], float, float, str, tuple[float, float]]:
    """The page's load-to-first-frame seconds per round and, of them, `(scene, fetched)`: the
    seconds until its scripts ran and its canvas (the WebGL context) was made, and until its motion
    and speech were loaded too; frames drawn per second while playing, the page's own milliseconds
    per drawn frame (its script and WebGL calls, not the rasterising), the renderer it drew with,
    and the baseline of the same run and browser: the empty scene's (`?figures=none`: the floor
    grid only, the same files loaded) load to first frame and frames drawn per second."""
    server = ViewerServer(load_figures([str(path) for path in paths], FIGURES), "127.0.0.1", 0)
    server.start()
    loads, fetches = [], []
    try:
        with Browser(*SOFTWARE_WEBGL, AUTOPLAY) as browser:
            for _ in range(rounds):
                first, scene, fetched, fps, draw_ms = load_and_draw(browser, server.url, draw_s)
                loads.append(first)
                fetches.append((scene, fetched))
            renderer = browser.evaluate("viewer.state().renderer")
            empty_load, _, _, empty_fps, _ = load_and_draw(browser, server.url + "?figures=none", draw_s)
    finally:
        server.shutdown()
        server.server_close()
    return loads, fetches, fps, draw_ms, renderer, (empty_load, empty_fps)


def live_latencies(folder: Path, live_s: float) -> tuple[np.ndarray, float, int]:
    """Each drawn frame's latency (s) from its speech reaching the live page to its drawing, the
    server's algorithmic latency at the page's rate (s), and that rate (Hz)."""
    checkpoint = paper_checkpoint(folder / "demo_streaming.ckpt", "demo_streaming")
    microphone = folder / "speech.wav"
    soundfile.write(microphone, speech_like(live_s + 2, RATE), RATE, subtype="PCM_16")
    with (
        ServerProcess(checkpoint, folder, "capacity_probe_s=0") as server,
        Browser(*SOFTWARE_WEBGL, AUTOPLAY, *fake_microphone(microphone)) as browser,
    ):
        browser.open(server.url.replace("ws://", "http://") + "/?autostart=1")
        browser.wait_for("window.live && live.state === 'streaming'", LOAD_TIMEOUT_S)
        time.sleep(live_s)
        browser.evaluate("live.stop()")
        browser.wait_for("live.state === 'ended' || live.state === 'failed'", LOAD_TIMEOUT_S)
        error = browser.evaluate("live.error")
        if error:
            raise RuntimeError(f"the live page failed: {error}")
        latencies = np.array(browser.evaluate("live.latencies"))
        return latencies, browser.evaluate("live.algorithmicLatency"), browser.evaluate("live.sampleRate")


def main(
    seconds: float = SECONDS, rounds: int = ROUNDS, draw_s: float = DRAW_S, live_s: float = LIVE_S
) -> BenchReport:
    """Run both measurements; a Markdown table and the three targets."""
    with tempfile.TemporaryDirectory(prefix="bench_view_") as scratch:
        folder = Path(scratch)
        loads, fetches, fps, draw_ms, renderer, (empty_load, empty_fps) = viewer_figures(
            swinging_takes(folder, seconds), rounds, draw_s
        )
        latencies, algorithmic, rate = live_latencies(folder, live_s)
    software = "software rendering, " if "SwiftShader" in renderer else ""
    p50, p95 = np.percentile(latencies, [50, 95])
    load = float(np.median(loads))
    scene, fetched = np.median(fetches, axis=0)
    parts = f"{scene:.2f} s to the scripts and the canvas (WebGL context), {fetched:.2f} s to the motion and speech"
    lines = [
        f"Headless Chromium, renderer `{renderer}` ({software}{FIGURES} figures of "
        f"{demo_skeleton().num_joints} joints, {seconds:g} s at {FPS} fps; {rounds} page loads). Live: "
        f"demo streaming net (random weights), fake microphone at {rate} Hz for {live_s:g} s, "
        f"{latencies.size} frames drawn. Load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores.",
        "",
        "| measure | value | beside |",
        "|---|---|---|",
        f"| page load to first drawn frame | {load:.3f} s (median of {rounds}) | {parts}; the empty scene "
        f"(`?figures=none`, same run) {empty_load:.3f} s, {load / empty_load:.2f} x it |",
        f"| frames drawn per second, {FIGURES} figures ({software or 'GPU, '}requestAnimationFrame) | "
        f"{fps:.1f} | the motion's {FPS} fps; the page's own work {draw_ms:.1f} ms per frame; the empty "
        f"scene (same run) {empty_fps:.1f}, {fps / empty_fps:.2f} x it |",
        f"| live latency, speech to drawn frame, p50 | {p50:.3f} s | algorithmic latency {algorithmic:.3f} s |",
        f"| live latency, speech to drawn frame, p95 | {p95:.3f} s | {p95 - algorithmic:+.3f} s beyond it |",
    ]
    targets = [
        Target("viewer: page load to first drawn frame (s)", load, LOAD_GOAL_S, "{:.2f}", rounds=tuple(loads),
               limit=f"{parts}, then the first draw"),
        Target(f"viewer: frames drawn per second, {FIGURES} figures ({software}headless)", fps, DRAW_GOAL_FPS,
               "{:.1f}", higher_is_better=True,
               limit=f"the page's own work is {draw_ms:.1f} ms of a frame's {1000 / FPS:.1f} ms; the rest is the "
               f"rasteriser ({software or 'GPU, '}{renderer}) and the display's refresh"),
        Target("live page: p95 speech-to-drawn-frame latency beyond the algorithmic (s)", p95 - algorithmic,
               LIVE_OVERHEAD_GOAL_S, "{:.3f}", limit=f"algorithmic latency {algorithmic:.3f} s at {rate} Hz"),
    ]  # fmt: skip
    return BenchReport("\n".join(lines), targets)


if __name__ == "__main__":
    print(main())
