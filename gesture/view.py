"""`python -m gesture.view input=PATH [open=true] [port=0]`: a local page that plays motion.

Composes `conf/view.yaml`, reads every BVH of `input` (a file, a folder, a list) with its speech,
computes their joint positions by our forward kinematics, and serves one page on loopback that
draws them side by side in sync with the speech (`gesture.web`, docs/viewer.md). Prints the page's
URL and serves until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import logging
import signal
import threading
import webbrowser

from omegaconf import DictConfig, ListConfig

from gesture.cli import command
from gesture.streaming.access import beyond_loopback
from gesture.web.library import load_figures
from gesture.web.viewer_server import ViewerServer

log = logging.getLogger(__name__)


def view(cfg: DictConfig) -> None:
    """Serve the page of `cfg.input`'s motions until a stop signal; InputError for bad input or a
    port in use."""
    inputs = list(cfg.input) if isinstance(cfg.input, ListConfig) else [str(cfg.input)]
    figures = load_figures([str(given) for given in inputs], cfg.max_figures)
    server = ViewerServer(figures, cfg.host, cfg.port)
    if beyond_loopback(cfg.host):
        log.warning(
            "host=%s: the page and its motion and speech files are served to anyone who reaches it", cfg.host
        )
    for figure in figures:
        if figure.audio is None:
            log.warning("%s: no speech beside it or in a sibling wav/: it plays silent", figure.bvh)
    stopped = threading.Event()
    for stop in (signal.SIGTERM, signal.SIGINT):
        signal.signal(stop, lambda *_: stopped.set())
    server.start()
    print(f"viewer: {server.url}  ({len(figures)} figures; Ctrl-C stops)", flush=True)
    if cfg.open:
        webbrowser.open(server.url)
    stopped.wait()
    server.shutdown()
    server.server_close()
    log.info("stopped")


main = command("view")(view)


if __name__ == "__main__":
    main()
