"""`python -m gesture.serve checkpoint=PATH [host=127.0.0.1] [port=8765]`: motion over a WebSocket, live.

Composes `conf/serve.yaml`, loads a streaming checkpoint once and serves it to any number of clients
(`gesture.streaming.server`), after a log line of how many streams this machine steps in real time
(`gesture.streaming.capacity`), and the live page at its root (docs/viewer.md), until SIGTERM or
SIGINT (Ctrl-C), which close every connection (1001). docs/streaming.md describes the protocol,
its limits and the access policy.
"""

from __future__ import annotations

import asyncio
import logging
import signal

import torch
from omegaconf import DictConfig

from gesture.character.outputs import build_retargeter
from gesture.cli import command
from gesture.streaming import load_streaming_model
from gesture.streaming.capacity import log_capacity
from gesture.streaming.server import StreamingServer
from gesture.streaming.settings import settings_from

log = logging.getLogger(__name__)
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


async def serve_until_stopped(cfg: DictConfig) -> None:
    """Serve `cfg.checkpoint` on `cfg.host:cfg.port` until a stop signal; InputError for a bad
    setting or checkpoint."""
    settings = settings_from(cfg)
    torch.set_num_threads(settings.threads)
    model = load_streaming_model(cfg.checkpoint, cfg.decoder_weights)
    if cfg.target is not None:  # frames on the user's skeleton (docs/character.md)
        model.retargeter = build_retargeter(
            cfg.target, cfg.map, cfg.retarget, model.generator.template.skeleton
        )
    server = StreamingServer(model, settings)
    log_capacity(model, settings)  # before listening: the probe has the cores to itself
    stopped = asyncio.get_running_loop().create_future()
    for stop in STOP_SIGNALS:
        asyncio.get_running_loop().add_signal_handler(
            stop, lambda s=stop: stopped.done() or stopped.set_result(s)
        )
    async with await server.start(cfg.host, cfg.port) as listening:
        port = listening.sockets[0].getsockname()[1]
        log.info(
            "serving %s on %s://%s:%d (algorithmic latency %.3f s at %d Hz, more at other rates)",
            cfg.checkpoint, server.scheme, cfg.host, port, model.algorithmic_latency_s, model.sample_rate,
        )  # fmt: skip
        log.info("live page (microphone to motion): %s://%s:%d/", server.page_scheme, cfg.host, port)
        received = await stopped
        await server.shut_down(listening, f"the server is stopping ({signal.Signals(received).name})")


def serve_until_interrupted(cfg: DictConfig) -> None:
    """Serve until a stop signal; a Ctrl-C before the server listens stops it with a log line
    instead of a traceback."""
    try:
        asyncio.run(serve_until_stopped(cfg))
    except KeyboardInterrupt:
        log.info("stopped (Ctrl-C)")


main = command("serve")(serve_until_interrupted)


if __name__ == "__main__":
    main()
