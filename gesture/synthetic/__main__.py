"""`python -m gesture.synthetic output=DIR [minutes=M] [seed=S] [recording_minutes=R] [eval_recordings=N]
[layout=L] [motion_skeleton=zeggs] [motion_fps=F]`: build the demo dataset (synthetic speech,
transcripts and motion in the GENEA layout, or in layout L: `gesture.synthetic.layouts`; the motion
on the demo skeleton at 30 fps, or on the ZEGGS/BEAT-named one and/or at F fps:
`gesture.synthetic.demo_motion`) in DIR, unless it is there already for these settings (defaults:
conf/synthetic.yaml); `debug=true` shows tracebacks.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from gesture.cli import command
from gesture.synthetic.dataset import ensure_demo_dataset


def build(cfg: DictConfig) -> Path:
    """Make sure `cfg.output` holds the demo dataset of `cfg`'s settings and print the folder."""
    root = ensure_demo_dataset(
        Path(str(cfg.output)),
        minutes=cfg.minutes,
        seed=cfg.seed,
        recording_minutes=cfg.recording_minutes,
        eval_recordings=cfg.eval_recordings,
        layout=cfg.layout,
        motion_skeleton=cfg.motion_skeleton,
        motion_fps=cfg.motion_fps,
    )
    print(root)
    return root


main = command("synthetic")(build)

if __name__ == "__main__":
    main()
