"""Screenshots of the viewer and the live page in a real headless Chromium, for docs/viewer.md.

`python -m experiments.screenshots [--output docs/img]` writes `viewer.png`: `gesture.view` on the
demo dataset's natural motion of one validation recording beside a demo streaming net's (random
weights, the natural motion's first frame as its mean pose) motion of the same speech, 10 s in; and
`live.png`: the live page streaming Chromium's fake microphone (speech-like audio) to a real
`gesture.serve` on that net, latency on screen. Each
PNG is reduced to a palette of PALETTE colours, so that it stays a few tens of kB.
"""

from __future__ import annotations

import argparse
import io
import tempfile
import time
from pathlib import Path

import soundfile
from omegaconf import OmegaConf
from PIL import Image

from experiments.browser import AUTOPLAY, SOFTWARE_WEBGL, Browser, fake_microphone
from experiments.checkpoints import random_checkpoint
from experiments.configs import build_demo_dataset
from experiments.serve_process import ServerProcess
from experiments.speech import speech_like
from gesture.config import compose_config
from gesture.generator import generate_motion
from gesture.motion import Motion, read_bvh, write_bvh
from gesture.web.library import load_figures
from gesture.web.viewer_server import ViewerServer

OUTPUT = Path(__file__).resolve().parents[1] / "docs" / "img"
WINDOW = (1200, 600)
PALETTE = 64
DEMO_MINUTES, AT_S, FRAME_AT, LIVE_S, RATE = 1.0, 10.0, 300, 3.0, 24000
TIMEOUT_S = 60.0


def small_png(png: bytes, path: Path) -> None:
    """`png` written to `path` with a palette of PALETTE colours."""
    image = Image.open(io.BytesIO(png)).convert("RGB").quantize(PALETTE)
    image.save(path, optimize=True)


def demo_net(path: Path, natural: Path) -> Path:
    """A checkpoint of +experiment=demo_streaming's net with random weights whose mean pose is the
    first frame of `natural` (audio std 50)."""
    cfg = compose_config("train", ["+experiment=demo_streaming", "paths.output_dir=unused"])
    config = {key: OmegaConf.to_container(cfg[key], resolve=True) for key in ("model", "data")}
    motion = read_bvh(natural)
    template = Motion(skeleton=motion.skeleton, frame_time=motion.frame_time, values=motion.values[:1])
    return random_checkpoint(path, config, template, (0.0, 50.0))


def viewer_shot(folder: Path, natural: Path, checkpoint: Path, output: Path) -> None:
    demo = natural.parents[2]
    generated = folder / "generated" / natural.name
    generated.parent.mkdir()
    write_bvh(generate_motion(checkpoint, demo / "val" / "wav" / f"{natural.stem}.wav"), generated)
    server = ViewerServer(load_figures([str(natural), str(generated)], 4), "127.0.0.1", 0)
    server.start()
    try:
        with Browser(*SOFTWARE_WEBGL, AUTOPLAY, window=WINDOW) as browser:
            browser.open(server.url)
            browser.wait_for("window.viewer && viewer.ready", TIMEOUT_S)
            browser.evaluate(f"viewer.seek({AT_S})")
            browser.wait_for(f"viewer.frame === {FRAME_AT}", TIMEOUT_S)
            small_png(browser.png(), output / "viewer.png")
    finally:
        server.shutdown()
        server.server_close()


def live_shot(folder: Path, checkpoint: Path, output: Path) -> None:
    microphone = folder / "speech.wav"
    soundfile.write(microphone, speech_like(LIVE_S * 3, RATE), RATE, subtype="PCM_16")
    with (
        ServerProcess(checkpoint, folder, "capacity_probe_s=0") as server,
        Browser(*SOFTWARE_WEBGL, AUTOPLAY, *fake_microphone(microphone), window=WINDOW) as browser,
    ):
        browser.open(server.url.replace("ws://", "http://") + "/?autostart=1")
        browser.wait_for("window.live && live.state === 'streaming'", TIMEOUT_S)
        time.sleep(LIVE_S)
        small_png(browser.png(), output / "live.png")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=OUTPUT)
    output = parser.parse_args().output
    output.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="screenshots_") as scratch:
        folder = Path(scratch)
        demo = build_demo_dataset(folder / "demo", DEMO_MINUTES)
        natural = sorted((demo / "val" / "bvh").glob("*.bvh"))[0]
        checkpoint = demo_net(folder / "demo_streaming.ckpt", natural)
        viewer_shot(folder, natural, checkpoint, output)
        live_shot(folder, checkpoint, output)
    for name in ("viewer.png", "live.png"):
        print(f"{output / name}: {(output / name).stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
