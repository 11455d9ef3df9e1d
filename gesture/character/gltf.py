"""glTF 2.0 binary (.glb) of a Motion, for engines and the web (Blender, Unity glTFast, Unreal, three.js).

The file holds one node per BVH joint (file order, the skeleton's rest pose: each node translated by
its OFFSET, unrotated), a skinned mesh of one box per bone (so that every viewer shows a figure), and
one animation at the motion's frame rate: every joint's rotation at every frame, and the translation
of the joints whose translation moves. glTF is in metres with +Y up: BVH files are Y up already, so
positions are only scaled, by `metres_per_unit` (stated in the file's `asset.extras`). Written with
pygltflib (`pygltflib.GLTF2`), not hand-packed.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pygltflib
from scipy.spatial.transform import Rotation

from gesture.character.boxes import Boxes, bone_boxes
from gesture.errors import InputError, require_positive
from gesture.motion.kinematics import local_rotations, local_translations
from gesture.motion.retarget import rest_points, rest_positions
from gesture.motion.skeleton import Motion, Skeleton

log = logging.getLogger(__name__)

_COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_ALIGNMENT = 4


@dataclass(frozen=True)
class GltfSettings:
    """InputError (at construction) for a setting that is not a positive number (`still_tolerance_m`:
    0 or more; `metres_per_unit`: or None). `metres_per_unit`: the size of a file unit, None to
    detect it among `units` (name -> metres, in order of preference) by `plausible_height_m`
    (`metres_per_unit()`); `tall_warning_m`: a warning for a taller figure; `box_width_fraction`: a
    bone's box is this fraction of its length wide, within [`box_min_width_m`, `box_max_width_m`]; `still_tolerance_m`: a joint
    whose translation never leaves its rest OFFSET by more than this gets no translation channel;
    `frame_time_tolerance`: see `frame_time`."""

    metres_per_unit: float | None
    units: Mapping[str, float]
    plausible_height_m: Sequence[float]
    tall_warning_m: float
    box_width_fraction: float
    box_min_width_m: float
    box_max_width_m: float
    still_tolerance_m: float
    frame_time_tolerance: float
    generator: str

    def __post_init__(self) -> None:
        require_positive("gltf.metres_per_unit", self.metres_per_unit, optional=True)
        for name in ("tall_warning_m", "box_width_fraction", "box_min_width_m", "box_max_width_m"):
            require_positive(f"gltf.{name}", getattr(self, name))
        for name, size in self.units.items():
            require_positive(f"gltf.units.{name}", size)
        low, high = self.plausible_height_m
        require_positive("gltf.plausible_height_m[0]", low)
        require_positive("gltf.plausible_height_m[1]", high - low)
        require_positive("gltf.still_tolerance_m", self.still_tolerance_m, zero=True)
        require_positive("gltf.frame_time_tolerance", self.frame_time_tolerance, zero=True)


def metres_per_unit(skeleton: Skeleton, settings: GltfSettings) -> float:
    """The size in metres of one of `skeleton`'s file units: `settings.metres_per_unit`, or detected
    from the rest pose's height: the first of `settings.units` under which it lies within
    `plausible_height_m`, else the one nearest that range by ratio (m for a figure of no height)."""
    height = float(np.ptp(rest_points(skeleton)[:, 1]))
    scale = settings.metres_per_unit
    if scale is None and height > 0:
        low, high = settings.plausible_height_m

        def distance(size: float) -> float:
            return max(np.log(low / (height * size)), np.log(height * size / high), 0.0)

        scale = min(settings.units.values(), key=distance)  # min keeps the first of equals
    return 1.0 if scale is None else float(scale)


def frame_time(motion: Motion, settings: GltfSettings) -> float:
    """The keyframes' spacing in seconds: 1/round(fps) when the motion's frame time is within
    `settings.frame_time_tolerance` of it (relative: a BVH's 0.0333333 is 1/30, so keyframes land on
    whole frames in Blender), else the motion's own."""
    whole = 1.0 / max(1, round(motion.fps))
    close = abs(motion.frame_time - whole) <= settings.frame_time_tolerance * whole
    return whole if close else motion.frame_time


def motion_to_glb(motion: Motion, settings: GltfSettings) -> bytes:
    """The .glb bytes of `motion` (see the module docstring); a skeleton with no bone long enough for
    a box (one joint, all OFFSETs zero) gets no mesh or skin, its joints alone. Logs a warning for
    a figure taller than `settings.tall_warning_m`. InputError for a motion without frames."""
    if motion.num_frames == 0:
        raise InputError("the motion has no frames; a glTF animation needs at least one")
    skeleton = motion.skeleton
    scale = metres_per_unit(skeleton, settings)
    if (height := float(np.ptp(rest_points(skeleton)[:, 1])) * scale) > settings.tall_warning_m:
        log.warning(
            "the exported figure is %.3g m tall (file units x %g); set gltf.metres_per_unit if that is wrong",
            height,
            scale,
        )
    packer = _Packer()
    rest = rest_positions(skeleton) * scale
    boxes = bone_boxes(skeleton, scale, settings)
    nodes = _joint_nodes(skeleton, scale)
    roots = [j for j, p in enumerate(skeleton.parents) if p < 0]
    gltf = pygltflib.GLTF2(
        asset=pygltflib.Asset(
            version="2.0",
            generator=settings.generator,
            extras={
                "metres_per_unit": scale,
                "up": "+Y",
                "frames_per_second": 1.0 / frame_time(motion, settings),
            },
        ),
        scene=0,
        nodes=nodes,
    )
    if len(boxes.indices):  # else no bone is long enough for a box: the joints alone, unskinned
        gltf.meshes, gltf.skins = [_mesh(boxes, packer)], [_skin(rest, packer)]
        nodes.append(pygltflib.Node(name="figure", mesh=0, skin=0))
    gltf.scenes = [pygltflib.Scene(nodes=[*roots, *range(skeleton.num_joints, len(nodes))])]
    gltf.animations = [_animation(motion, scale, settings, packer)]
    packer.attach(gltf)
    return b"".join(gltf.save_to_bytes())


def _mesh(boxes: Boxes, packer: _Packer) -> pygltflib.Mesh:
    """The boxes as one mesh primitive, skinned by JOINTS_0 and WEIGHTS_0."""
    attributes = pygltflib.Attributes(
        POSITION=packer.add(boxes.positions, "VEC3", pygltflib.ARRAY_BUFFER, bounds=True),
        NORMAL=packer.add(boxes.normals, "VEC3", pygltflib.ARRAY_BUFFER),
        JOINTS_0=packer.add(boxes.joints, "VEC4", pygltflib.ARRAY_BUFFER),
        WEIGHTS_0=packer.add(boxes.weights, "VEC4", pygltflib.ARRAY_BUFFER),
    )
    indices = packer.add(boxes.indices, "SCALAR", pygltflib.ELEMENT_ARRAY_BUFFER)
    return pygltflib.Mesh(primitives=[pygltflib.Primitive(attributes=attributes, indices=indices)])


def _skin(rest: np.ndarray, packer: _Packer) -> pygltflib.Skin:
    """The skin of every joint, bound at its rest position `rest` `(joints, 3)` (metres)."""
    inverse_bind = np.tile(np.eye(4), (len(rest), 1, 1))
    inverse_bind[:, 3, :3] = -rest  # column-major: the translation is the 4th column
    return pygltflib.Skin(
        inverseBindMatrices=packer.add(inverse_bind.reshape(-1, 16), "MAT4"),
        joints=list(range(len(rest))),
        skeleton=0,
    )


def _joint_nodes(skeleton: Skeleton, scale: float) -> list[pygltflib.Node]:
    """One node per joint, in file order, at its rest OFFSET (metres), with its children."""
    children: list[list[int]] = [[] for _ in skeleton.names]
    for joint, parent in enumerate(skeleton.parents):
        if parent >= 0:
            children[parent].append(joint)
    return [
        pygltflib.Node(name=name, translation=(skeleton.offsets[j] * scale).tolist(), children=children[j])
        for j, name in enumerate(skeleton.names)
    ]


def _animation(motion: Motion, scale: float, settings: GltfSettings, packer: _Packer) -> pygltflib.Animation:
    """Rotation channels of every joint with rotation channels, translation channels of the joints
    whose translation moves, sampled linearly at every frame."""
    skeleton = motion.skeleton
    seconds = np.arange(motion.num_frames) * frame_time(motion, settings)
    times = packer.add(seconds[:, None], "SCALAR", bounds=True)
    quaternions = Rotation.from_matrix(local_rotations(motion).reshape(-1, 3, 3)).as_quat()
    quaternions = quaternions.reshape(motion.num_frames, skeleton.num_joints, 4)
    # Linear interpolation runs between neighbouring keys: keep each on the same side as the one before.
    flips = np.sum(quaternions[1:] * quaternions[:-1], axis=-1) < 0
    signs = np.concatenate(
        [np.ones((1, skeleton.num_joints)), np.cumprod(np.where(flips, -1.0, 1.0), axis=0)]
    )
    quaternions *= signs[..., None]
    translations = local_translations(motion) * scale
    samplers, channels = [], []
    for joint in range(skeleton.num_joints):
        tracks = []
        if skeleton.rotation_columns(joint)[1]:
            tracks.append(("rotation", quaternions[:, joint], "VEC4"))
        moved = np.abs(translations[:, joint] - skeleton.offsets[joint] * scale).max()
        if moved > settings.still_tolerance_m:
            tracks.append(("translation", translations[:, joint], "VEC3"))
        for path, data, kind in tracks:
            samplers.append(pygltflib.AnimationSampler(input=times, output=packer.add(data, kind)))
            target = pygltflib.AnimationChannelTarget(node=joint, path=path)
            channels.append(pygltflib.AnimationChannel(sampler=len(samplers) - 1, target=target))
    return pygltflib.Animation(name="motion", samplers=samplers, channels=channels)


class _Packer:
    """The binary buffer being built: `add` appends an array as a buffer view and an accessor."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        self.length = 0
        self.views: list[pygltflib.BufferView] = []
        self.accessors: list[pygltflib.Accessor] = []

    def add(self, data: np.ndarray, kind: str, target: int | None = None, bounds: bool = False) -> int:
        """Append `data` `(count, components)` (float as float32, integers as they are: uint16 or
        uint32) as accessor `kind`; `bounds`: store its min and max. Returns the accessor's index."""
        data = np.ascontiguousarray(data.reshape(len(data), _COMPONENTS[kind]))
        data = data.astype(np.float32) if data.dtype.kind == "f" else data
        component = {
            np.dtype(np.float32): pygltflib.FLOAT,
            np.dtype(np.uint16): pygltflib.UNSIGNED_SHORT,
            np.dtype(np.uint32): pygltflib.UNSIGNED_INT,
        }[data.dtype]
        raw = data.tobytes()
        self.views.append(
            pygltflib.BufferView(buffer=0, byteOffset=self.length, byteLength=len(raw), target=target)
        )
        self.chunks.append(raw + b"\0" * (-len(raw) % _ALIGNMENT))
        self.length += len(self.chunks[-1])
        self.accessors.append(
            pygltflib.Accessor(
                bufferView=len(self.views) - 1,
                componentType=component,
                count=len(data),
                type=kind,
                min=data.min(axis=0).tolist() if bounds else None,
                max=data.max(axis=0).tolist() if bounds else None,
            )
        )
        return len(self.accessors) - 1

    def attach(self, gltf: pygltflib.GLTF2) -> None:
        """Give `gltf` the buffer, its views and accessors."""
        gltf.accessors, gltf.bufferViews = self.accessors, self.views
        gltf.buffers = [pygltflib.Buffer(byteLength=self.length)]
        gltf.set_binary_blob(b"".join(self.chunks))
