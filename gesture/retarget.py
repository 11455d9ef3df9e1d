"""`python -m gesture.retarget motion=gen.bvh target=avatar.bvh [output=out.bvh] [map=NAME]`: a motion
onto the user's own skeleton, as BVH and/or glTF (`format=bvh,glb`); docs/character.md.

The settings are those of conf/retarget.yaml.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from gesture.character.outputs import motion_writer, output_path, read_motion
from gesture.cli import command


def retarget(cfg: DictConfig) -> list[Path]:
    """Retarget `cfg.motion` onto `cfg.target` and write it; returns the files written."""
    motion = read_motion(cfg.motion)
    writer = motion_writer(cfg, motion.skeleton)
    retargeter = writer.retargeter
    source = Path(cfg.motion)
    default = source.with_name(f"{source.stem}_on_{Path(cfg.target).stem}.{writer.formats[0]}")
    written = writer(motion, output_path(cfg.output, default, writer.formats))
    print(
        f"wrote {', '.join(map(str, written))}: {motion.num_frames} frames on {cfg.target} "
        f"({len(retargeter.sources)} of {retargeter.target.num_joints} joints follow the motion, root "
        f"translation x {retargeter.scale:.4g})"
    )
    return written


main = command("retarget")(retarget)


if __name__ == "__main__":
    main()
