"""Motion at any frame rate is resampled to the pipeline's rate rotation-correctly
(gesture/motion/resample.py), and its length is checked against its audio (gesture/data/motion_timing.py)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from omegaconf import OmegaConf

from gesture.config import CONF_DIR
from gesture.data.motion_timing import motion_at_fps
from gesture.errors import InputError
from gesture.motion import Motion, Skeleton, joint_positions, read_bvh, write_bvh
from gesture.motion.resample import file_fps, resample_motion

WALK = "pymo_demo/AV_8Walk_Meredith_HVHA_Rep1.bvh"
BONE_CM = 30.0
MOTION_RATES = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "data" / "genea22.yaml").motion_rates)
"""Each bone of the test arm, cm."""


def arm() -> Skeleton:
    """A 4-joint chain (root with 6 channels, then ZXY joints), 30 cm bones along +Y."""
    rotations = ("Zrotation", "Xrotation", "Yrotation")
    return Skeleton(
        names=("root", "shoulder", "elbow", "hand"),
        parents=(-1, 0, 1, 2),
        offsets=np.array([[0.0, 100.0, 0.0], *[[0.0, BONE_CM, 0.0]] * 3]),
        channels=(("Xposition", "Yposition", "Zposition", *rotations), rotations, rotations, rotations),
    )


def gesturing(fps: float, seconds: float) -> Motion:
    """Smooth arm motion sampled at `fps`: every angle a sum of slow sines (below 3 Hz), the root
    swaying a few cm; exact values at any time, so any rate can be compared with the truth."""
    times = np.arange(int(seconds * fps) + 1) / fps
    frequencies = np.array([0.4, 0.9, 1.7, 2.6])
    columns = []
    for channel in range(15):
        phases = np.cos(np.arange(4) * (channel + 1))
        amplitude = 10.0 if channel < 3 else 40.0
        columns.append(amplitude * np.sin(2 * np.pi * frequencies * times[:, None] + phases).mean(1))
    return Motion(skeleton=arm(), frame_time=1.0 / fps, values=np.stack(columns, axis=1))


def test_120_to_30_fps_is_every_4th_frame():
    motion = gesturing(120, 4.0)
    resampled = resample_motion(motion, 30)
    assert resampled.frame_time == pytest.approx(1 / 30)
    np.testing.assert_allclose(joint_positions(resampled), joint_positions(motion)[::4], atol=1e-9)
    np.testing.assert_array_equal(resampled.values, motion.values[::4])


def interpolation_bound_cm(fps: float) -> float:
    """The most that interpolating `gesturing` between frames `1 / fps` apart can move the hand:
    each angle errs by at most T^2 max|theta''| / 8 (linear interpolation of a smooth function;
    slerp of a joint's rotation errs no more than its three angles' sum, 3 of these), and the
    hand lies 90, 60 and 30 cm (and 0 for the hand's own rotation) beyond the rotating joints; the
    root's sway adds T^2 max|x''| / 8 per axis."""
    frequencies = np.array([0.4, 0.9, 1.7, 2.6])
    second_derivative = ((2 * np.pi * frequencies) ** 2).mean()  # per unit amplitude
    angle_rad = np.radians(40.0) * second_derivative / (8 * fps**2)
    sway_cm = 10.0 * second_derivative / (8 * fps**2)
    return 3 * angle_rad * (90.0 + 60.0 + 30.0) + np.sqrt(3) * sway_cm


@pytest.mark.parametrize("fps", [24, 25, 29.97])
def test_other_rates_to_30_fps_keep_joint_positions_within_bounds(fps):
    resampled = resample_motion(gesturing(fps, 4.0), 30, source_fps=fps)
    truth = gesturing(30, 4.0)
    frames = resampled.num_frames
    assert frames == pytest.approx(4.0 * 30, abs=1)
    error = np.linalg.norm(joint_positions(resampled) - joint_positions(truth)[:frames], axis=-1)
    assert error.max() < interpolation_bound_cm(fps)


def test_60_to_30_to_60_round_trip_keeps_joint_positions_within_bounds():
    """The frames 60 -> 30 keeps are exact; those between come back within the bound of
    interpolating 30 fps motion."""
    motion = gesturing(60, 4.0)
    back = resample_motion(resample_motion(motion, 30), 60)
    frames = back.num_frames
    error = np.linalg.norm(joint_positions(back) - joint_positions(motion)[:frames], axis=-1)
    assert error.max() < interpolation_bound_cm(30)
    np.testing.assert_allclose(back.values[::2], motion.values[:frames:2], atol=1e-9)


def test_rotation_interpolation_beats_euler_interpolation_across_the_180_degree_wrap():
    """The root turns about Z from 170 to 190 degrees, which the file writes as 170 then -170:
    halfway the arm is at 180 degrees. Interpolating the channel numbers gives 0 (the arm swings
    the long way round); slerp gives the true pose."""
    values = np.zeros((2, 15))
    values[:, 4] = 60.0  # the root's X rotation tilts the arm out of the Y axis
    values[:, 3] = [170.0, -170.0]  # its Z rotation, applied last, wraps
    motion = Motion(skeleton=arm(), frame_time=1 / 15, values=values)
    resampled = resample_motion(motion, 30)
    truth_values = values[:1].copy()
    truth_values[0, 3] = 180.0
    truth = joint_positions(Motion(skeleton=arm(), frame_time=1 / 30, values=truth_values))[0]
    euler = values.mean(0, keepdims=True)
    euler_positions = joint_positions(Motion(skeleton=arm(), frame_time=1 / 30, values=euler))[0]
    slerp_error = np.linalg.norm(joint_positions(resampled)[1] - truth, axis=-1).max()
    euler_error = np.linalg.norm(euler_positions - truth, axis=-1).max()
    assert slerp_error < 1e-6
    assert euler_error > BONE_CM  # the hand ends up on the other side


def test_a_frame_time_written_with_few_decimals_means_the_whole_rate():
    assert file_fps(0.008333) == 120.0
    assert file_fps(0.0333333) == 30.0
    assert file_fps(1 / 29.97) == pytest.approx(29.97)


def test_the_real_120_fps_walk_is_resampled(shared_data):
    """The PyMO walk (23 joints, XYZ rotations, Frame Time 0.008333): 120 -> 30 fps is every 4th
    frame; 120 -> 60 -> 30 -> 60 keeps every joint within 1 cm of the 60 fps motion."""
    walk = read_bvh(shared_data / WALK)
    assert file_fps(walk.frame_time) == 120.0
    at_30 = resample_motion(walk, 30)
    assert at_30.num_frames == (walk.num_frames - 1) // 4 + 1
    np.testing.assert_allclose(joint_positions(at_30), joint_positions(walk)[::4], atol=1e-6)
    at_60 = resample_motion(walk, 60)
    back = resample_motion(resample_motion(at_60, 30), 60)
    error = np.linalg.norm(joint_positions(back) - joint_positions(at_60)[: back.num_frames], axis=-1)
    assert error.max() < 1.0


def test_motion_at_another_rate_is_resampled_with_a_log_line(tmp_path, caplog):
    bvh, wav = tmp_path / "a.bvh", tmp_path / "a.wav"
    write_bvh(gesturing(120, 4.0), bvh)
    with caplog.at_level(logging.INFO, logger="gesture.data.motion_timing"):
        motion = motion_at_fps(read_bvh(bvh), bvh, wav, 30, audio_s=4.0, max_audio_shortfall_s=1.0)
    assert motion.num_frames == 121
    assert [r.getMessage() for r in caplog.records] == [f"{bvh}: motion resampled from 120 to 30 fps"]


def test_a_frame_time_that_does_not_fit_the_audio_is_an_error_or_the_override(tmp_path):
    """120 fps data whose Frame Time claims 24 fps (as some BEAT files do): 5 times too long for
    its 4 s of audio. The error names both files, the claimed and the implied rate; with
    motion_fps_override=120 it is read at 120 fps."""
    bvh, wav = tmp_path / "a.bvh", tmp_path / "a.wav"
    motion = gesturing(120, 4.0)
    write_bvh(Motion(skeleton=motion.skeleton, frame_time=1 / 24, values=motion.values), bvh)
    pattern = (
        rf"{wav}: audio is 16\.\d+ s shorter than the motion in {bvh}.*says 24\.00 fps.*implies 120\.\d+ fps"
    )
    with pytest.raises(InputError, match=pattern + r".*set data\.motion_fps_override=120$"):
        motion_at_fps(
            read_bvh(bvh), bvh, wav, 30, audio_s=4.0, max_audio_shortfall_s=1.0, motion_rates=MOTION_RATES
        )
    read = motion_at_fps(
        read_bvh(bvh), bvh, wav, 30, audio_s=4.0, max_audio_shortfall_s=1.0, motion_fps_override=120
    )
    np.testing.assert_allclose(read.values, motion.values[::4], atol=1e-6)
    with pytest.raises(InputError, match="longer than the motion"):
        motion_at_fps(
            read_bvh(bvh), bvh, wav, 30, audio_s=30.0, max_audio_shortfall_s=1.0, motion_fps_override=120
        )


@pytest.mark.parametrize("audio_s", [27.0, 33.0])
def test_a_wav_cut_or_padded_by_seconds_asks_for_the_right_file_not_an_override(tmp_path, audio_s):
    """30 s of 30 fps motion beside a WAV cut or padded by 3 s: the implied 33 or 27 fps is no
    common mocap rate near a wrong Frame Time, so the error suggests no motion_fps_override."""
    bvh, wav = tmp_path / "a.bvh", tmp_path / "a.wav"
    write_bvh(gesturing(30, 30.0), bvh)
    with pytest.raises(
        InputError, match=r"is it the right file\? Audio and motion lengths differ by [23]\.\d+ s"
    ) as error:
        motion_at_fps(
            read_bvh(bvh), bvh, wav, 30, audio_s=audio_s, max_audio_shortfall_s=1.0, motion_rates=MOTION_RATES
        )
    assert "motion_fps_override" not in str(error.value)
