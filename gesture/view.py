"""`python -m gesture.view input=PATH [open=true] [port=0]`: a local page that plays motion.

(`live=true checkpoint=PATH`: the live page instead, served by `gesture.serve`'s server.)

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
from gesture.config import compose_config
from gesture.errors import InputError
from gesture.serve import serve_until_interrupted
from gesture.streaming.access import beyond_loopback
from gesture.web.library import Bones, load_paths, select_files, units_note
from gesture.web.viewer_server import ViewerServer

log = logging.getLogger(__name__)
SERVE_SETTINGS = ("token", "token_file", "allowed_origins", "certfile", "keyfile")
"""conf/view.yaml's settings that `live=true` hands to gesture.serve (null: conf/serve.yaml's)."""


def view(cfg: DictConfig) -> None:
    """Serve the page of `cfg.input`'s motions (with `cfg.live`, the live page: `serve_live`) until a
    stop signal; InputError for bad or missing input or a port in use. Ctrl-C while the files load
    stops it with a log line, no traceback."""
    try:
        view_until_stopped(cfg)
    except KeyboardInterrupt:
        log.info("stopped (Ctrl-C)")


def open_page(url: str) -> None:
    """Open `url` in the default browser; a line saying to open it by hand when there is none."""
    if not webbrowser.open(url):
        print(f"no browser found: open {url}", flush=True)


def view_until_stopped(cfg: DictConfig) -> None:
    """`view`'s work: load, serve, wait for SIGTERM or SIGINT (a KeyboardInterrupt before then)."""
    if cfg.live:
        serve_live(cfg)
        return
    if cfg.input is None:
        raise InputError("pass input=FILE_OR_FOLDER (or input=[a,b]), or live=true checkpoint=PATH")
    inputs = list(cfg.input) if isinstance(cfg.input, ListConfig) else [str(cfg.input)]
    selection = select_files([str(given) for given in inputs], cfg.max_figures, cfg.take)
    for line in selection.notes:
        log.info("%s", line)
    figures = load_paths(selection.paths, Bones(tuple(cfg.unboned_joints), cfg.floor_root_share))
    if (units := units_note(figures, cfg.height_ratio_note)) is not None:
        log.warning("%s", units)
        selection.notes.append(units)
    server = ViewerServer(figures, cfg.host, cfg.port, selection.notes, cfg.request_timeout_s)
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
        open_page(server.url)
    stopped.wait()
    server.shutdown()
    server.server_close()
    log.info("stopped")


def serve_live(cfg: DictConfig) -> None:
    """`gesture.serve` on `cfg.checkpoint` at `cfg.host:cfg.port` (conf/serve.yaml's other settings,
    but SERVE_SETTINGS from `cfg` where not null), which serves the live page at its root, until a
    stop signal; InputError without a checkpoint."""
    if cfg.checkpoint is None:
        raise InputError("live=true needs checkpoint=PATH (a streaming checkpoint, docs/streaming.md)")
    overrides = [f"checkpoint={cfg.checkpoint}", f"host={cfg.host}", f"port={cfg.port}", f"debug={cfg.debug}"]
    serve_cfg = compose_config("serve", overrides)
    for key in SERVE_SETTINGS:
        if cfg[key] is not None:
            serve_cfg[key] = cfg[key]
    serve_until_interrupted(serve_cfg)


main = command("view")(view)


if __name__ == "__main__":
    main()
