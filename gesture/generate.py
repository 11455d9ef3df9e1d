"""`python -m gesture.generate checkpoint=PATH input=WAV_OR_DIR output=DIR`: speech -> BVH files.

Composes `conf/generate.yaml`, loads the checkpoint, writes one BVH per audio file and, with
`render=true`, a stick-figure video and contact sheet beside the first (or every) BVH.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig

from gesture.cli import run_reporting_input_errors
from gesture.inference import GenerationFailures, audio_inputs, load_generator

log = logging.getLogger(__name__)


def generate(cfg: DictConfig) -> list[Path]:
    """Generate the BVH files `cfg` describes; returns their paths (input order).

    Files that cannot be read are skipped: the others are written (and rendered), then the
    `GenerationFailures` error naming the skipped ones is raised.
    """
    torch.manual_seed(cfg.seed)
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    generator = load_generator(
        cfg.checkpoint,
        device=cfg.device,
        smoothing_sigma=cfg.smoothing_sigma,
        decoder_weights=cfg.decoder_weights,
        cuda_graph_frames=cfg.cuda_graph_frames,
    )
    inputs = audio_inputs(cfg.input, cfg.extensions)
    try:
        written = generator.generate_files(inputs, Path(cfg.output), cfg.batch_size, progress=cfg.progress)
    except GenerationFailures as failures:
        render_outputs(cfg, failures.written, inputs)
        raise
    render_outputs(cfg, written, inputs)
    print(f"wrote {len(written)} BVH file(s) to {cfg.output}")
    return written


def render_outputs(cfg: DictConfig, written: list[Path], inputs: list[Path]) -> None:
    """With `cfg.render`, write NAME.mp4 (with its speech) and NAME.png beside the first written
    NAME.bvh, or beside each with `cfg.render_all`; natural motion from `cfg.natural` when present."""
    if not cfg.render or not written:
        return
    from gesture.motion import read_bvh
    from gesture.render import render_contact_sheet, render_video  # matplotlib only when rendering

    audio = {path.stem: path for path in inputs}
    for bvh in written if cfg.render_all else written[:1]:
        natural_path = Path(cfg.natural) / bvh.name if cfg.natural else None
        natural = read_bvh(natural_path) if natural_path is not None and natural_path.is_file() else None
        motion = read_bvh(bvh)
        render_video(motion, audio[bvh.stem], bvh.with_suffix(".mp4"), natural)
        render_contact_sheet(motion, bvh.with_suffix(".png"))
        log.info("rendered %s", bvh.with_suffix(".mp4"))


@hydra.main(version_base="1.3", config_path="../conf", config_name="generate")
def main(cfg: DictConfig) -> None:
    run_reporting_input_errors(lambda: generate(cfg), debug=cfg.debug)


if __name__ == "__main__":
    main()
