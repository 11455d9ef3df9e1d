"""Generation and streaming straight onto the user's skeleton: `gesture.generate target=... format=...`
and `conf/serve.yaml`'s `target`, on a tiny streaming checkpoint."""

from __future__ import annotations

import numpy as np
import pygltflib
import pytest
import soundfile
from omegaconf import OmegaConf

from gesture.character.outputs import build_retargeter
from gesture.config import CONF_DIR
from gesture.generate import main as generate_main
from gesture.motion import Motion, joint_positions, read_bvh
from gesture.streaming import StreamingGenerator, load_streaming_model
from tests.retarget_checks import ZEGGS_SAMPLE
from tests.streaming_checkpoint import RATE, STREAMING, checkpoint_for, speech_like

SECONDS = 1.5
CHUNK = RATE // 10
POSITION_BOUND_CM = 1e-6


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return checkpoint_for(tmp_path_factory.mktemp("ckpt"), speech_like(2.0), *STREAMING)


def streamed(model, audio: np.ndarray) -> np.ndarray:
    """A stream's frames, CHUNK samples a message, then its end."""
    generator = StreamingGenerator(model)
    frames = [generator.push(audio[start : start + CHUNK]) for start in range(0, audio.shape[0], CHUNK)]
    return np.concatenate([*frames, generator.finish()])


def test_streamed_frames_on_the_target_equal_the_whole_stream_retargeted(checkpoint, shared_data) -> None:
    model = load_streaming_model(checkpoint)
    audio = speech_like(SECONDS, seed=3)
    own = streamed(model, audio)
    settings = OmegaConf.load(CONF_DIR / "common" / "retarget.yaml")
    model.retargeter = build_retargeter(
        shared_data / ZEGGS_SAMPLE, "auto", settings, model.generator.template.skeleton
    )
    on_target = streamed(model, audio)
    zeggs = model.retargeter.target
    assert model.template.skeleton is zeggs and on_target.shape == (own.shape[0], zeggs.num_channels)
    whole = model.retargeter.values(own)
    assert np.abs(on_target - whole).max() < 1e-6  # angles continue across messages, no 360-degree jumps
    positions = joint_positions(Motion(zeggs, 1 / 30, on_target))
    assert np.abs(positions - joint_positions(Motion(zeggs, 1 / 30, whole))).max() < POSITION_BOUND_CM


def test_generate_writes_bvh_and_glb_on_the_target(
    checkpoint, shared_data, run_main, tmp_path, capsys
) -> None:
    wav = tmp_path / "speech.wav"
    soundfile.write(wav, speech_like(SECONDS, seed=4), RATE)
    zeggs = shared_data / ZEGGS_SAMPLE
    out = tmp_path / "out"
    run_main(
        generate_main,
        f"checkpoint={checkpoint}",
        f"input={wav}",
        f"output={out}",
        f"target={zeggs}",
        "format=[bvh,glb]",
        "progress=false",
    )
    assert "wrote 1 BVH+GLB file(s)" in capsys.readouterr().out
    motion = read_bvh(out / "speech.bvh")
    assert motion.skeleton.names == read_bvh(zeggs).skeleton.names
    gltf = pygltflib.GLTF2().load(str(out / "speech.glb"))
    assert len(gltf.skins[0].joints) == motion.skeleton.num_joints
    assert gltf.animations[0].samplers[0].input is not None


def test_rendering_needs_bvh(checkpoint, run_main, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as stopped:
        run_main(generate_main, f"checkpoint={checkpoint}", f"input={tmp_path}", "render=true", "format=glb")
    assert stopped.value.code == 2
    assert "render=true draws the BVH files: format=glb writes none" in capsys.readouterr().err


def test_rendering_draws_the_bvh_whatever_the_format_order(
    checkpoint, run_main, tmp_path, capsys, monkeypatch
) -> None:
    """format=[glb,bvh] render=true: the render reads the .bvh (not the .glb), and both are reported."""
    import gesture.render

    drawn = []
    monkeypatch.setattr(
        gesture.render, "render_video", lambda motion, audio, path, natural: drawn.append(path)
    )
    monkeypatch.setattr(gesture.render, "render_contact_sheet", lambda motion, path, frames: None)
    wav = tmp_path / "speech.wav"
    soundfile.write(wav, speech_like(SECONDS, seed=4), RATE)
    out = tmp_path / "out"
    settings = ["format=[glb,bvh]", "render=true", "progress=false"]
    run_main(generate_main, f"checkpoint={checkpoint}", f"input={wav}", f"output={out}", *settings)
    assert drawn == [out / "speech.mp4"]
    assert "speech.glb, speech.bvh" in capsys.readouterr().out


def test_a_map_without_a_target_is_one_line(checkpoint, run_main, tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as stopped:
        run_main(generate_main, f"checkpoint={checkpoint}", f"input={tmp_path}", "map=genea_to_zeggs")
    assert stopped.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "map=genea_to_zeggs needs target=AVATAR.bvh" in line, line
