"""`python -m gesture.export motion=x.bvh [output=x.glb]`: a BVH motion as glTF 2.0 binary, in metres
with +Y up (the scale it applied is printed and stored in the file); docs/character.md.

The settings are those of conf/export.yaml.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from gesture.character.gltf import GltfSettings, metres_per_unit
from gesture.character.outputs import MotionWriter, output_path, read_motion
from gesture.cli import command


def export(cfg: DictConfig) -> Path:
    """Write `cfg.motion` as a .glb file (`output`'s suffix .glb or none); returns its path. OS
    failures are InputErrors naming the output."""
    motion = read_motion(cfg.motion)
    settings = GltfSettings(**cfg.gltf)
    default = Path(cfg.motion).with_suffix(".glb")
    (output,) = MotionWriter(["glb"], settings)(motion, output_path(cfg.output, default, ["glb"]))
    print(
        f"wrote {output}: {motion.num_frames} frames at {motion.fps:g} fps, {motion.skeleton.num_joints} "
        f"joints, metres = file units x {metres_per_unit(motion.skeleton, settings):g}, +Y up"
    )
    return output


main = command("export")(export)


if __name__ == "__main__":
    main()
