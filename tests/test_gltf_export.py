"""glTF export: the file's own forward kinematics equal ours, the Khronos validator finds no error
or warning, and Blender's importers read the GLB and a retargeted BVH as we wrote them."""

from __future__ import annotations

import json
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pygltflib
import pytest
from scipy.spatial.transform import Rotation

from gesture.export import main as export_main
from gesture.motion import Motion, joint_positions, read_bvh, write_bvh
from gesture.motion.skeleton import Skeleton
from gesture.retarget import main as retarget_main
from tests.real_programs import require_program
from tests.retarget_checks import ZEGGS_SAMPLE, demo_motion

VALIDATOR = Path(__file__).resolve().parent / "gltf_validator"
VALIDATOR_PRESENT = (VALIDATOR / "node_modules" / "gltf-validator").is_dir() and shutil.which(
    "node"
) is not None
BLENDER_SCRIPT = Path(__file__).resolve().parent / "blender_import.py"
METRES_PER_CM = 0.01
POSITION_TOLERANCE_M = 1e-5
"""float32 in the file: about 1e-7 relative, so well under this for a figure of 2 m."""
BLENDER_FPS = 30
BLENDER_FRAME = 100
BLENDER_TOLERANCE = 1e-3
"""A joint's world position in Blender within this fraction of the skeleton's height (issue 30)."""
SECONDS = 8.0


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> tuple[Motion, Path]:
    folder = tmp_path_factory.mktemp("gltf")
    path = folder / "generated.bvh"
    write_bvh(demo_motion(folder / "demo", SECONDS), path)
    return read_bvh(path), path


@pytest.fixture
def exported(generated, run_main, tmp_path) -> Path:
    """`python -m gesture.export` of the demo motion, run as a user runs it (in this process)."""
    output = tmp_path / "generated.glb"
    run_main(export_main, f"motion={generated[1]}", f"output={output}")
    return output


def retargeted(run_main, motion: Path, target: Path, output: Path, *settings: str) -> Path:
    """`python -m gesture.retarget` of `motion` onto `target`, written as `output`; returns it."""
    run_main(retarget_main, f"motion={motion}", f"target={target}", f"output={output}", *settings)
    return output


def accessor(gltf: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    """Accessor `index`'s data, `(count, components)`."""
    found = gltf.accessors[index]
    view = gltf.bufferViews[found.bufferView]
    dtype = {
        pygltflib.FLOAT: np.float32,
        pygltflib.UNSIGNED_SHORT: np.uint16,
        pygltflib.UNSIGNED_INT: np.uint32,
    }
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[found.type]
    start = view.byteOffset + (found.byteOffset or 0)
    return np.frombuffer(blob, dtype[found.componentType], found.count * width, start).reshape(
        found.count, width
    )


def gltf_positions(path: Path, frame: int) -> tuple[pygltflib.GLTF2, np.ndarray]:
    """The file, and every joint node's world position `(joints, 3)` in metres at keyframe `frame`,
    by the file's own hierarchy, rest translations and animation."""
    gltf = pygltflib.GLTF2().load(str(path))
    blob = gltf.binary_blob()
    joints = gltf.skins[0].joints
    local = {j: (np.array(gltf.nodes[j].translation), np.eye(3)) for j in joints}
    animation = gltf.animations[0]
    for channel in animation.channels:
        data = accessor(gltf, blob, animation.samplers[channel.sampler].output)[frame]
        translation, rotation = local[channel.target.node]
        if channel.target.path == "rotation":
            local[channel.target.node] = translation, Rotation.from_quat(data).as_matrix()
        else:
            local[channel.target.node] = data.astype(np.float64), rotation
    world: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def place(node: int, position: np.ndarray, rotation: np.ndarray) -> None:
        translation, turn = local[node]
        world[node] = position + rotation @ translation, rotation @ turn
        for child in gltf.nodes[node].children:
            place(child, *world[node])

    place(gltf.scenes[0].nodes[0], np.zeros(3), np.eye(3))
    return gltf, np.array([world[j][0] for j in joints])


def test_the_files_own_kinematics_equal_ours(generated, exported) -> None:
    motion, _ = generated
    gltf, positions = gltf_positions(exported, BLENDER_FRAME)
    assert gltf.asset.extras["metres_per_unit"] == METRES_PER_CM  # the demo skeleton is in cm
    assert [gltf.nodes[j].name for j in gltf.skins[0].joints] == list(motion.joint_names)
    ours = joint_positions(motion)[BLENDER_FRAME] * METRES_PER_CM
    assert np.abs(positions - ours).max() < POSITION_TOLERANCE_M
    blob = gltf.binary_blob()
    times = accessor(gltf, blob, gltf.animations[0].samplers[0].input)[:, 0]
    assert np.allclose(times, np.arange(motion.num_frames) * motion.frame_time, atol=1e-6)


def validate(path: Path) -> dict:
    """The Khronos glTF validator's report on `path` (tests/gltf_validator/validate.mjs)."""
    done = subprocess.run(
        ["node", str(VALIDATOR / "validate.mjs"), str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return json.loads(done.stdout)


@require_program(
    "gltf-validator", "apt-get install nodejs npm; cd tests/gltf_validator && npm ci", VALIDATOR_PRESENT
)
def test_the_khronos_validator_finds_nothing(exported, generated, shared_data, run_main, tmp_path) -> None:
    """No error and no warning, on the demo skeleton and on a retargeted ZEGGS one (as `format=glb`
    writes it); no info or hint either: the report is empty."""
    zeggs = shared_data / ZEGGS_SAMPLE
    on_zeggs = retargeted(run_main, generated[1], zeggs, tmp_path / "on_zeggs.glb", "format=glb")
    for path in (exported, on_zeggs):
        issues = validate(path)["issues"]
        assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"]
        assert (issues["numInfos"], issues["numHints"]) == (0, 0), issues["messages"]


@pytest.mark.real
@require_program("blender", "apt-get install blender python3-numpy")
def test_blender_imports_the_glb_and_the_retargeted_bvh(
    generated, exported, shared_data, run_main, tmp_path
) -> None:
    """One Blender process: the GLB through its glTF importer (scene at 30 fps) and the motion
    retargeted onto ZEGGS through its BVH importer."""
    motion, path = generated
    on_zeggs = retargeted(run_main, path, shared_data / ZEGGS_SAMPLE, tmp_path / "on_zeggs.bvh")
    joint = "b_r_wrist"
    job = {"fps": BLENDER_FPS, "glb": str(exported), "joint": joint, "frame": BLENDER_FRAME}
    job |= {"bvh": str(on_zeggs), "report": str(tmp_path / "report.json")}
    (tmp_path / "job.json").write_text(json.dumps(job))
    command = [
        "blender",
        "-b",
        "--factory-startup",
        "--python",
        str(BLENDER_SCRIPT),
        "--",
        str(tmp_path / "job.json"),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert (tmp_path / "report.json").is_file(), done.stdout[-3000:] + done.stderr[-3000:]
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["glb_bones"] == motion.skeleton.num_joints
    keyframes = np.array(report["keyframes"])
    assert np.allclose(keyframes / BLENDER_FPS, np.arange(motion.num_frames) * motion.frame_time, atol=1e-4)
    assert np.isclose(keyframes[-1] / BLENDER_FPS, (motion.num_frames - 1) * motion.frame_time, atol=1e-4)
    x, y, z = joint_positions(motion, joints=[joint])[BLENDER_FRAME, 0] * METRES_PER_CM
    height = np.ptp(joint_positions(motion)[0, :, 1]) * METRES_PER_CM
    assert np.abs(np.array(report["position"]) - [x, -z, y]).max() < BLENDER_TOLERANCE * height  # Z up
    assert report["bvh_bones"] == read_bvh(shared_data / ZEGGS_SAMPLE).skeleton.num_joints


def test_an_output_folder_that_is_a_file_is_one_line(generated, run_main, tmp_path, capsys) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    with pytest.raises(SystemExit) as stopped:
        run_main(export_main, f"motion={generated[1]}", f"output={a_file}/x.glb")
    assert stopped.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(a_file) in lines[0] and "a file is in the way" in lines[0], lines


def test_the_scale_is_detected_or_set(generated, run_main, tmp_path) -> None:
    """A figure in metres is exported as it is, one in cm at 0.01; `gltf.metres_per_unit` sets it."""
    motion, _ = generated
    sites = tuple(replace(site, offset=site.offset * METRES_PER_CM) for site in motion.skeleton.end_sites)
    skeleton = replace(motion.skeleton, offsets=motion.skeleton.offsets * METRES_PER_CM, end_sites=sites)
    positions = [c for j in range(skeleton.num_joints) for c in skeleton.position_columns(j)[0]]
    values = motion.values.copy()
    values[:, positions] *= METRES_PER_CM
    in_metres = tmp_path / "metres.bvh"
    write_bvh(Motion(skeleton, motion.frame_time, values), in_metres)
    for settings, scale in (([], 1.0), (["gltf.metres_per_unit=0.5"], 0.5)):
        run_main(export_main, f"motion={in_metres}", f"output={tmp_path / 'metres.glb'}", *settings)
        gltf, found = gltf_positions(tmp_path / "metres.glb", BLENDER_FRAME)
        assert gltf.asset.extras["metres_per_unit"] == scale
        ours = joint_positions(motion)[BLENDER_FRAME] * METRES_PER_CM * scale
        assert np.abs(found - ours).max() < POSITION_TOLERANCE_M


@pytest.mark.parametrize("case", ["one joint", "zero offsets"])
def test_a_skeleton_without_bones_exports_its_joints_unskinned(generated, run_main, tmp_path, case) -> None:
    """No bone long enough for a box: the file holds the joints and their animation, no mesh or skin,
    and (where the validator is installed) the validator finds nothing."""
    motion, _ = generated
    skeleton = motion.skeleton
    if case == "one joint":
        skeleton = Skeleton(("root",), (-1,), np.zeros((1, 3)), (skeleton.channels[0],))
        values = motion.values[:, : skeleton.num_channels]
    else:
        skeleton, values = (
            replace(skeleton, offsets=np.zeros_like(skeleton.offsets), end_sites=()),
            motion.values,
        )
    source = tmp_path / "boneless.bvh"
    write_bvh(Motion(skeleton, motion.frame_time, values), source)
    output = tmp_path / "boneless.glb"
    run_main(export_main, f"motion={source}", f"output={output}")
    gltf = pygltflib.GLTF2().load(str(output))
    assert not gltf.meshes and not gltf.skins and len(gltf.nodes) == skeleton.num_joints
    assert len(gltf.animations[0].channels) >= skeleton.num_joints
    if VALIDATOR_PRESENT:
        issues = validate(output)["issues"]
        assert (issues["numErrors"], issues["numWarnings"]) == (0, 0), issues["messages"]


@pytest.mark.parametrize(
    ("command", "setting"),
    [
        ("export", "gltf.metres_per_unit=abc"),
        ("export", "gltf.metres_per_unit=0"),
        ("export", "gltf.box_width_fraction=-1"),
        ("retarget", "retarget.scale=-1"),
        ("retarget", "retarget.scale=0"),
        ("retarget", "retarget.scale=abc"),
    ],
)
def test_a_setting_that_is_no_positive_number_is_one_line(
    generated, shared_data, run_main, tmp_path, capsys, command, setting
) -> None:
    """A non-number, 0 or below (a negative root scale would mirror the figure, 0 freeze it)."""
    arguments = [f"motion={generated[1]}", f"output={tmp_path / 'x.glb'}", setting]
    if command == "retarget":
        arguments += [f"target={shared_data / ZEGGS_SAMPLE}", "format=glb"]
    with pytest.raises(SystemExit) as stopped:
        run_main(export_main if command == "export" else retarget_main, *arguments)
    assert stopped.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: {setting}: a positive number"), line


def test_output_and_target_errors_name_them(generated, run_main, tmp_path, capsys) -> None:
    """A folder or an unwritable place as the output, a wrong suffix, a target that is missing or a
    folder: one line naming the output or `target=`, not a temporary file."""
    folder = tmp_path / "adir"
    folder.mkdir()
    motion = f"motion={generated[1]}"
    cases = [
        (export_main, [f"output={folder}"], f"output={folder}: is a folder"),
        (export_main, ["output=/proc/x.glb"], "/proc/x.glb: cannot write the GLB file"),
        (export_main, [f"output={tmp_path}/x.bvh"], "the suffix .bvh is none of the formats (glb)"),
        (retarget_main, [f"target={folder}", f"output={tmp_path}/r.bvh"], f"target={folder}: cannot read"),
        (retarget_main, [f"target={tmp_path}/none.bvh"], f"target={tmp_path}/none.bvh: cannot read"),
        (retarget_main, [f"target={generated[1]}", f"output={tmp_path}/r.txt"], "the suffix .txt is none"),
    ]
    for main, settings, expected in cases:
        with pytest.raises(SystemExit) as stopped:
            run_main(main, motion, *settings)
        assert stopped.value.code == 2, settings
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert expected in line and ".tmp" not in line, line


@pytest.mark.parametrize(("unit", "size"), [("mm", 0.001), ("inch", 0.0254), ("m", 1.0)])
def test_the_unit_is_the_one_giving_a_plausible_height(generated, run_main, tmp_path, unit, size) -> None:
    """The demo figure (cm) rewritten in mm, inches or m exports at its real height."""
    motion, _ = generated
    factor = METRES_PER_CM / size
    sites = tuple(replace(site, offset=site.offset * factor) for site in motion.skeleton.end_sites)
    skeleton = replace(motion.skeleton, offsets=motion.skeleton.offsets * factor, end_sites=sites)
    source = tmp_path / f"in_{unit}.bvh"
    write_bvh(Motion(skeleton, motion.frame_time, motion.values[:2]), source)
    run_main(export_main, f"motion={source}", f"output={tmp_path / 'x.glb'}")
    assert pygltflib.GLTF2().load(str(tmp_path / "x.glb")).asset.extras["metres_per_unit"] == size


def test_a_figure_taller_than_the_bound_is_warned_of(generated, run_main, tmp_path, capsys) -> None:
    run_main(export_main, f"motion={generated[1]}", f"output={tmp_path / 'x.glb'}", "gltf.metres_per_unit=1")
    assert "the exported figure is" in capsys.readouterr().err


def test_a_rounded_frame_time_is_snapped_to_whole_frames(generated, run_main, tmp_path) -> None:
    """A BVH's `Frame Time: 0.0333333` exports as 1/30 s, so that keyframe 239 lands on frame 239."""
    motion, _ = generated
    source = tmp_path / "rounded.bvh"
    write_bvh(Motion(motion.skeleton, 0.0333333, motion.values), source)
    run_main(export_main, f"motion={source}", f"output={tmp_path / 'x.glb'}")
    gltf = pygltflib.GLTF2().load(str(tmp_path / "x.glb"))
    times = accessor(gltf, gltf.binary_blob(), gltf.animations[0].samplers[0].input)[:, 0]
    assert np.array_equal(times, (np.arange(motion.num_frames) / 30).astype(np.float32))
    assert gltf.asset.extras["frames_per_second"] == 30
