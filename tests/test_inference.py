"""Generation: checkpoint + speech -> full-skeleton BVH, through the library and the generate command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import bvhio
import imageio_ffmpeg
import numpy as np
import pytest
import soundfile
import torch
from omegaconf import OmegaConf

from experiments.checkpoints import random_checkpoint
from gesture.audio import extract_audio_features, feature_frame_count, read_audio
from gesture.config import compose_config
from gesture.decoding.int8_step import full_range_is_exact
from gesture.errors import InputError
from gesture.generate import generate
from gesture.generation_files import GenerationFailures, generate_files
from gesture.generator import load_generator
from gesture.model.seq2seq import encoder_windows
from gesture.motion import Motion, joint_positions, read_bvh, to_pose_features
from gesture.synthetic.skeleton import demo_skeleton
from tests.demo_training import TINY_NET
from tests.rest_motion import rest_pose

SPEECH = {
    "trinity": "trinity_demo_audio/audio3_20sec.wav",
    "tts": "diffusestylegesture_tts/tts.wav",
    "beat_mp3": "beat_pantomatrix/2_scott_0_103_103_28s.wav",
}
# The tests' tiny net, windowed every 120 frames (4 s) so that every real file crosses encoder windows.
TINY_WINDOWED_NET = [
    *TINY_NET,
    "model.decoder.num_layers=2",
    "model.encoder_window=120",
    "model.encoder_overlap=30",
]


def run_config(*overrides: str) -> dict:
    """The resolved `model` and `data` parts of the real training config with the tiny windowed
    net and `key=value` overrides, as a checkpoint holds them."""
    cfg = compose_config("train", [*TINY_WINDOWED_NET, *overrides])
    return {
        "model": OmegaConf.to_container(cfg.model, resolve=True),
        "data": OmegaConf.to_container(cfg.data, resolve=True),
    }


def save_checkpoint(path: Path, config: dict, audio_stats: tuple[np.ndarray, np.ndarray], edit=None) -> Path:
    """A checkpoint in the real format of the demo skeleton at rest, `edit` applied to it first."""
    return random_checkpoint(path, config, rest_pose(), audio_stats, edit)


@pytest.fixture(scope="module")
def audio_stats(shared_data: Path) -> tuple[np.ndarray, np.ndarray]:
    """Feature mean and std of real speech, standing in for training statistics."""
    data = run_config()["data"]
    features = extract_audio_features(shared_data / SPEECH["tts"], fps=data["fps"], **data["audio"])
    return features.mean(0), np.maximum(features.std(0), 0.01).astype(np.float32)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, audio_stats) -> Path:
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny.ckpt", run_config(), audio_stats)


@pytest.fixture(scope="module")
def generator(checkpoint):
    return load_generator(checkpoint)


@pytest.fixture(autouse=True)
def one_thread():
    """Small nets step fastest on one thread (and a busy shared machine makes two threads wait)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def generate_config(**settings) -> object:
    """conf/generate.yaml with `key=value` settings."""
    return compose_config("generate", [f"{key}={value}" for key, value in settings.items()])


def expected_frames(path: Path) -> int:
    samples, rate = read_audio(path)
    return feature_frame_count(len(samples), rate, 30)


def joint_steps(motion: Motion) -> np.ndarray:
    """`(frames - 1,)` largest joint displacement from each frame to the next, cm."""
    return np.linalg.norm(np.diff(joint_positions(motion), axis=0), axis=2).max(axis=1)


# ----- real speech through the generate command -------------------------------------------------------


def test_generate_command_writes_full_skeleton_bvh_for_real_speech(shared_data, checkpoint, tmp_path):
    folder = tmp_path / "speech"
    folder.mkdir()
    for relative in SPEECH.values():
        (folder / Path(relative).name).symlink_to(shared_data / relative)
    output = tmp_path / "bvh"
    cfg = generate_config(checkpoint=checkpoint, input=folder, output=output, batch_size=2, progress=False)
    written = generate(cfg)
    assert sorted(p.name for p in written) == sorted(f"{Path(r).stem}.bvh" for r in SPEECH.values())
    skeleton = demo_skeleton()
    for relative in SPEECH.values():
        bvh = output / f"{Path(relative).stem}.bvh"
        motion = read_bvh(bvh)
        assert motion.num_frames == expected_frames(shared_data / relative)
        assert motion.skeleton.names == skeleton.names and motion.skeleton.num_joints == 83
        assert motion.frame_time == pytest.approx(1 / 30)
        assert np.isfinite(motion.values).all()
        assert motion.values.std(axis=0).max() > 0  # it moves
        parsed = bvhio.readAsBvh(str(bvh))
        assert len(parsed.Root.layout()) == 83 and parsed.FrameCount == motion.num_frames
    assert not [p for p in output.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_generate_command_renders_the_first_file(shared_data, checkpoint, tmp_path):
    speech = shared_data / SPEECH["tts"]
    cfg = generate_config(checkpoint=checkpoint, input=speech, output=tmp_path, render=True, progress=False)
    (bvh,) = generate(cfg)
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(bvh.with_suffix(".mp4")))
    assert frames == read_bvh(bvh).num_frames
    samples, rate = read_audio(speech)
    assert abs(seconds - len(samples) / rate) <= 1 / 30 + 0.005  # ffmpeg reports centiseconds
    assert bvh.with_suffix(".png").stat().st_size > 0


def test_three_minute_input_is_one_continuous_motion(shared_data, audio_stats, tmp_path):
    generator = load_generator(save_checkpoint(tmp_path / "windowed.ckpt", run_config(), audio_stats))
    samples, rate = soundfile.read(shared_data / SPEECH["tts"], dtype="float32")
    long = np.tile(samples, int(np.ceil(180 * rate / len(samples))))[: 180 * rate]
    wav = tmp_path / "three_minutes.wav"
    soundfile.write(wav, long, rate)
    (bvh,) = generate_files(generator, [wav], tmp_path / "out", batch_size=1, progress=False)
    motion = read_bvh(bvh)
    assert motion.num_frames == feature_frame_count(len(long), rate, 30) == 5400
    steps = joint_steps(motion)
    assert np.median(steps) > 0
    assert steps.max() <= 6 * np.median(steps)
    net = generator.net
    overlap = net.encoder_overlap
    seams = [
        t
        for start, _ in encoder_windows(5400, net.encoder_window, overlap)[1:]
        for t in range(start, start + overlap)
    ]
    assert len(seams) > 20 * overlap
    elsewhere = np.delete(steps, seams)
    assert steps[seams].max() <= 1.5 * np.quantile(elsewhere, 0.999)


def test_batched_generation_equals_one_by_one(shared_data, generator):
    features = [
        generator.audio_features(shared_data / SPEECH[name]) for name in ("tts", "beat_mp3", "trinity")
    ]
    batched = generator.generate_features(features)
    for one, alone in zip(batched, (generator.generate_features([f])[0] for f in features), strict=True):
        assert one.shape == alone.shape
        np.testing.assert_allclose(one, alone, rtol=0, atol=1e-4)


def test_generate_motion_is_deterministic_and_smoothing_is_optional(shared_data, checkpoint):
    import gesture

    speech = shared_data / SPEECH["tts"]
    first = gesture.generate_motion(checkpoint, speech)
    second = gesture.generate_motion(checkpoint, speech)
    np.testing.assert_array_equal(first.values, second.values)
    smoothed = load_generator(checkpoint, smoothing_sigma=2.0).generate_motion(speech)
    assert smoothed.num_frames == first.num_frames
    assert np.median(joint_steps(smoothed)) < np.median(joint_steps(first))


def test_int8_decoding_through_the_command_is_close_to_float32(shared_data, checkpoint, tmp_path):
    speech = shared_data / SPEECH["tts"]
    float32_cfg = generate_config(
        checkpoint=checkpoint, input=speech, output=tmp_path / "f32", progress=False
    )
    int8_cfg = generate_config(
        checkpoint=checkpoint, input=speech, output=tmp_path / "i8", progress=False, decoder_weights="int8"
    )
    (float32_bvh,) = generate(float32_cfg)
    (int8_bvh,) = generate(int8_cfg)
    exact, int8 = to_pose_features(read_bvh(float32_bvh)), to_pose_features(read_bvh(int8_bvh))
    assert int8.shape == exact.shape
    spread = exact.std(axis=0).mean()
    assert np.sqrt(((int8 - exact) ** 2).mean()) < 0.2 * spread
    assert not np.array_equal(int8, exact)


def test_compare_decoding_reports_int8_against_float32(
    shared_data, checkpoint, tmp_path, monkeypatch, capsys
):
    from experiments import compare_decoding

    folder = tmp_path / "speech"
    folder.mkdir()
    for name in ("tts", "trinity"):
        (folder / Path(SPEECH[name]).name).symlink_to(shared_data / SPEECH[name])
    monkeypatch.setattr(sys, "argv", ["compare_decoding", str(checkpoint), str(folder), "--batch-size", "2"])
    compare_decoding.main()
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and ".wav" in line]
    assert len(rows) == 2
    rms = float(out.split("RMS difference / std ")[-1].split(";")[0])
    assert 0 < rms < 0.2
    bits = 8 if full_range_is_exact() else 7
    assert f"int8 path: {bits}-bit activations" in out
    # every file, not only the first, says how much its motion changes decoded alone
    for row in rows:
        alone_vs_batched = [float(cell) for cell in row.strip("| ").split(" | ")[-2:]]
        assert all(0 <= value < 100 for value in alone_vs_batched)


@pytest.mark.parametrize(
    ("settings", "problem"),
    [
        ({"decoder_weights": "bfloat16"}, "decoder_weights must be one of"),
        ({"decoder_weights": "int8", "device": "cuda"}, "runs on CPU only"),
        ({"cuda_graph_frames": -1}, "cuda_graph_frames must be"),
        ({"device": "gpu"}, "device must be cpu, cuda or cuda:N, got 'gpu'"),
        pytest.param(
            {"device": "cuda"},
            "no CUDA device is available",
            marks=pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device"),
        ),
    ],
    ids=["unknown_weights", "int8_off_cpu", "negative_graph_frames", "unknown_device", "no_cuda_device"],
)
def test_decoding_settings_that_cannot_run_are_one_line_errors(
    settings, problem, shared_data, checkpoint, tmp_path, capsys
):
    cfg = generate_config(
        checkpoint=checkpoint, input=shared_data / SPEECH["tts"], output=tmp_path, progress=False, **settings
    )
    assert problem in one_line_error(cfg, capsys)


# ----- bad input ----------------------------------------------------------------------------------------


def one_line_error(cfg, capsys) -> str:
    """Run the command's job as the CLI does; returns its one-line stderr message (exit status 2)."""
    from gesture.cli import run_reporting_input_errors

    with pytest.raises(SystemExit) as exit_info:
        run_reporting_input_errors(lambda: generate(cfg), debug=False)
    assert exit_info.value.code == 2
    message = capsys.readouterr().err.strip()
    assert message.startswith("error:") and "\n" not in message
    return message


@pytest.mark.parametrize(
    "bad",
    [
        ("text.wav", lambda p: p.write_text("this is not audio\n")),
        ("empty.wav", lambda p: p.write_bytes(b"")),
        ("zero_length.wav", lambda p: soundfile.write(p, np.zeros(0, dtype=np.float32), 24000)),
        ("too_short.wav", lambda p: soundfile.write(p, np.zeros(100, dtype=np.float32), 24000)),
    ],
    ids=["non_audio", "empty", "zero_length", "shorter_than_a_frame"],
)
def test_bad_audio_is_skipped_and_named_while_good_files_are_written(
    bad, shared_data, checkpoint, tmp_path, capsys
):
    name, make = bad
    folder = tmp_path / "speech"
    folder.mkdir()
    make(folder / name)
    (folder / "tts.wav").symlink_to(shared_data / SPEECH["tts"])
    output = tmp_path / "out"
    message = one_line_error(
        generate_config(checkpoint=checkpoint, input=folder, output=output, progress=False), capsys
    )
    assert str(folder / name) in message and "1 of 2" in message
    assert read_bvh(output / "tts.bvh").num_frames == expected_frames(shared_data / SPEECH["tts"])
    assert not (output / f"{Path(name).stem}.bvh").exists()


def test_generate_files_reports_what_it_wrote(shared_data, generator, tmp_path):
    bad = tmp_path / "bad.wav"
    bad.write_text("no")
    with pytest.raises(GenerationFailures) as failure:
        generate_files(
            generator, [bad, shared_data / SPEECH["tts"]], tmp_path / "out", batch_size=2, progress=False
        )
    assert failure.value.written == [tmp_path / "out" / "tts.bvh"]


def test_output_folder_that_cannot_be_created(shared_data, checkpoint, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    cfg = generate_config(
        checkpoint=checkpoint, input=shared_data / SPEECH["tts"], output=blocker / "out", progress=False
    )
    assert str(blocker / "out") in one_line_error(cfg, capsys)


def test_duplicate_stems_are_refused(shared_data, generator, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "tts.flac").symlink_to(shared_data / SPEECH["tts"])
    with pytest.raises(InputError, match="tts.bvh"):
        generate_files(
            generator,
            [shared_data / SPEECH["tts"], tmp_path / "a" / "tts.flac"],
            tmp_path / "out",
            batch_size=1,
            progress=False,
        )


def _set(path: tuple, value):
    def edit(checkpoint: dict) -> None:
        target = checkpoint
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (lambda p, stats: None, "not found"),
        (lambda p, stats: p.write_bytes(b"\x00" * 100), "not a readable checkpoint"),
        (lambda p, stats: torch.save({"state_dict": {}}, p), "no 'gesture' entry"),
        (
            lambda p, stats: save_checkpoint(p, run_config(), stats, _set(("gesture", "format_version"), 99)),
            "format version 99",
        ),
        (
            lambda p, stats: save_checkpoint(
                p, run_config(), stats, _set(("gesture", "config", "model", "decoder", "pose_dim"), 660)
            ),
            "pose width 660",
        ),
        (
            lambda p, stats: save_checkpoint(
                p, run_config(), stats, _set(("gesture", "pose_mean"), torch.zeros(660))
            ),
            "width mismatch",
        ),
        (
            lambda p, stats: save_checkpoint(p, run_config(), stats, _set(("gesture", "template_bvh"), "")),
            "no skeleton template",
        ),
        (
            lambda p, stats: save_checkpoint(
                p, run_config(), stats, _set(("datamodule_hyper_parameters",), {"root": Path("/data")})
            ),
            "holds a pathlib.PosixPath object, which a weights-only load refuses",
        ),
    ],
    ids=[
        "missing",
        "garbage",
        "no_gesture_entry",
        "other_version",
        "other_pose_width",
        "other_stats_width",
        "no_template",
        "an_object_in_the_hparams",
    ],
)
def test_bad_checkpoints_name_the_file_and_problem(make, problem, audio_stats, tmp_path):
    path = tmp_path / "model.ckpt"
    make(path, audio_stats)
    with pytest.raises(InputError) as error:
        load_generator(path)
    assert str(path) in str(error.value) and problem in str(error.value) and "\n" not in str(error.value)


def test_truncated_checkpoint(checkpoint, tmp_path):
    truncated = tmp_path / "truncated.ckpt"
    data = checkpoint.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="not a readable checkpoint"):
        load_generator(truncated)


def test_command_line_reports_a_missing_checkpoint_in_one_line(shared_data, tmp_path):
    missing = tmp_path / "missing.ckpt"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gesture.generate",
            f"checkpoint={missing}",
            f"input={shared_data / SPEECH['tts']}",
        ],
        cwd=tmp_path,
        env={**os.environ, "GESTURE_ROOT": str(tmp_path)},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error:") and str(missing) in last
    assert list(
        (tmp_path / "outputs" / "generate").glob("*/runs/*")
    )  # the run folder follows the train layout


def test_import_gesture_stays_light():
    probe = "import sys, gesture; print('torch' in sys.modules); gesture.generate_motion; print('torch' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["False", "True"]
