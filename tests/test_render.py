"""Stick-figure rendering: MP4 with the speech muxed in, side by side with natural motion, contact sheet."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import imageio_ffmpeg
import matplotlib.image
import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from gesture.audio import feature_frame_count, read_audio
from gesture.config import compose_config
from gesture.errors import InputError
from gesture.motion import Motion, joint_positions, write_bvh
from gesture.render import main, render_contact_sheet, render_video, skeleton_bones
from gesture.synthetic.skeleton import demo_skeleton
from tests.rest_motion import rest_pose

TTS = "diffusestylegesture_tts/tts.wav"


def waving(frames: int) -> Motion:
    """The rest pose with both arms swinging up and down (Z rotation of the shoulders)."""
    motion = rest_pose(frames)
    angle = 50 * np.sin(np.linspace(0, 4 * np.pi, frames))
    for name, sign in (("b_l_arm", 1), ("b_r_arm", -1)):
        columns, order = motion.skeleton.rotation_columns(motion.skeleton.index(name))
        motion.values[:, columns[order.index("Z")]] = sign * angle
    return motion


def streams(video: Path) -> str:
    """ffmpeg's description of the file's streams."""
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(video)], capture_output=True, text=True
    )
    return "\n".join(line for line in probe.stderr.splitlines() if "Stream #" in line)


def audio_seconds(path: Path) -> float:
    samples, rate = read_audio(path)
    return len(samples) / rate


def test_video_lasts_as_long_as_the_speech_and_carries_it(shared_data, tmp_path):
    speech = shared_data / TTS
    samples, rate = read_audio(speech)
    motion = waving(feature_frame_count(len(samples), rate, 30))
    video = render_video(motion, speech, tmp_path / "clip.mp4")
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == motion.num_frames
    assert abs(seconds - audio_seconds(speech)) <= 1 / 30 + 0.005  # ffmpeg reports centiseconds
    description = streams(video)
    assert "Video: h264" in description and "480x480" in description and "Audio: aac" in description
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]


def test_video_beside_natural_motion(tmp_path):
    motion = waving(45)
    video = render_video(motion, None, tmp_path / "pair.mp4", natural=rest_pose(20))
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == 45
    description = streams(video)
    assert "960x480" in description and "Audio" not in description


def test_contact_sheet_of_the_rest_pose_looks_like_a_person(tmp_path):
    sheet = render_contact_sheet(rest_pose(), tmp_path / "rest.png", frames=3)
    image = matplotlib.image.imread(sheet)[..., :3]
    assert image.shape[:2] == (480, 3 * 480)
    for panel in np.split(image, 3, axis=1):
        ink = panel.mean(axis=2) < 0.8
        ink[:45] = False  # the time label above the figure
        rows, columns = np.nonzero(ink)
        height, width = np.ptp(rows) + 1, np.ptp(columns) + 1
        assert height > 0.75 * 480  # the figure fills the frame
        assert 0.7 < width / height < 1.1  # a T-pose: arm span about the body's height
        mirrored = ink[:, ::-1]
        shift = (columns.min() + columns.max()) - (panel.shape[1] - 1)  # mirror about the figure's centre
        mirrored = np.roll(mirrored, shift, axis=1)
        near = binary_dilation(mirrored, iterations=2)
        assert ink[near].sum() > 0.95 * ink.sum()  # left and right mirror each other (to 2 px)
        head = ink[45 : rows.min() + int(0.1 * height)]
        assert head.any(axis=0).sum() < 0.15 * width  # the head is narrow and on top


def test_bones_skip_the_world_node_and_thin_the_hands():
    skeleton = demo_skeleton()
    bones = skeleton_bones(skeleton, ("b_l_wrist", "b_r_wrist", "b_head"), ("b_head", "b_head_null"))
    names = {
        (skeleton.names[p], skeleton.names[c]): thin
        for p, c, thin in zip(bones.parent, bones.child, bones.thin, strict=True)
    }
    assert ("body_world", "b_root") not in names
    assert len(names) == skeleton.num_joints - 2
    assert names[("b_l_wrist", "b_l_index1")] and names[("b_r_index1", "b_r_index2")]
    assert not names[("b_l_arm_twist", "b_l_forearm")] and not names[("b_root", "b_l_upleg")]
    assert bones.head == (skeleton.index("b_head"), skeleton.index("b_head_null"))


def test_unreadable_audio_fails_cleanly(tmp_path):
    not_audio = tmp_path / "speech.wav"
    not_audio.write_text("not audio")
    with pytest.raises(InputError, match="speech.wav"):
        render_video(waving(10), not_audio, tmp_path / "clip.mp4")
    assert [p.name for p in tmp_path.iterdir()] == ["speech.wav"]


def test_outputs_go_into_new_folders_but_not_under_a_file(tmp_path):
    sheet = render_contact_sheet(rest_pose(), tmp_path / "new" / "sheet.png", frames=2)
    assert sheet.is_file() and sheet.stat().st_mode & 0o777 == 0o644
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(InputError, match="a_file: cannot create the folder: a file is in the way"):
        render_video(waving(5), None, blocker / "clip.mp4")


def test_command_line_writes_video_and_sheet_beside_the_bvh(shared_data, tmp_path, run_main, capsys):
    bvh = tmp_path / "take.bvh"
    write_bvh(waving(60), bvh)
    run_main(main, f"motion={bvh}", f"audio={shared_data / TTS}", "frames=4")
    assert imageio_ffmpeg.count_frames_and_secs(str(bvh.with_suffix(".mp4")))[0] == 60
    assert matplotlib.image.imread(bvh.with_suffix(".png")).shape[:2] == (480, 4 * 480)
    assert "take.mp4" in capsys.readouterr().out


def test_real_genea_motion_faces_the_front_view(shared_data):
    """The front view looks from +z with x to the right. The organisers' mean 3D positions of the
    natural GENEA 2022 test motion put the person's left joints at +x and the wrists in front of the
    shoulders (+z): a person facing +z, seen from the front, left hand on the viewer's right."""
    stats = json.loads(
        (shared_data / "genea2022_skeleton/genea2022_eval_positions_mean_std.json").read_text()
    )
    order, mean = stats["fullbody"]["joint_order"], np.reshape(stats["fullbody"]["mean"], (-1, 3))

    def at(name: str) -> np.ndarray:
        return mean[order.index(name)]

    for left, right in (
        ("b_l_shoulder", "b_r_shoulder"),
        ("b_l_upleg", "b_r_upleg"),
        ("b_l_wrist", "b_r_wrist"),
    ):
        assert at(left)[0] > at(right)[0]
    for wrist, shoulder in (("b_l_wrist", "b_l_shoulder"), ("b_r_wrist", "b_r_shoulder")):
        assert at(wrist)[2] > at(shoulder)[2] + 10  # cm in front of the body
    demo = rest_pose()
    positions = joint_positions(demo)[0]
    names = demo.skeleton.names
    assert positions[names.index("b_l_shoulder")][0] > positions[names.index("b_r_shoulder")][0]


def test_render_and_generate_draw_contact_sheets_of_one_length() -> None:
    generate = compose_config("generate", ["checkpoint=c", "input=i", "paths.output_dir=unused"])
    assert generate.contact_sheet.frames == compose_config("render", ["motion=m"]).frames
