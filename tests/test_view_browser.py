"""The viewer and the live page in a real headless Chromium (experiments/browser.py: the DevTools
protocol, WebGL through SwiftShader): the figures are drawn where our forward kinematics puts them,
the frame follows the speech's clock, and the live page streams a microphone to a real
`gesture.serve`, draws what `gesture.stream` gives for the samples it sent, and saves and replays
the session (docs/viewer.md)."""

from __future__ import annotations

import base64
import io
import math
import re
import time

import numpy as np
import pytest
import soundfile

from experiments.browser import AUTOPLAY, SOFTWARE_WEBGL, Browser, fake_microphone
from experiments.serve_process import ServerProcess
from gesture.generator import generate_motion
from gesture.motion import Motion, joint_positions, parse_bvh, read_bvh, write_bvh
from gesture.streaming import StreamingGenerator, load_streaming_model
from gesture.web.library import load_figures
from gesture.web.viewer_server import ViewerServer
from tests.real_programs import require_program
from tests.streaming_checkpoint import RATE, SECONDS, STREAMING, checkpoint_for, speech_like

pytestmark = [require_program("chromium", "apt-get install chromium"), pytest.mark.real]

LOAD_S = 30.0
COLOURED = 40  # a pixel whose RGB spread is over this is a figure's: the floor and background are grey
STREAM_TOLERANCE = 1e-5  # degrees: streamed against offline motion at 44.1 kHz (docs/streaming.md, Exactness)


@pytest.fixture(scope="module")
def demo_takes(demo_dataset, tmp_path_factory):
    """The demo's natural motion of one validation recording (its speech in the sibling wav/) and
    a tiny net's generated motion of the same speech (no speech beside it): their BVH paths."""
    natural = sorted((demo_dataset / "val" / "bvh").glob("*.bvh"))[0]
    speech = demo_dataset / "val" / "wav" / f"{natural.stem}.wav"
    folder = tmp_path_factory.mktemp("generated")
    checkpoint = checkpoint_for(folder, speech_like(SECONDS), *STREAMING)
    generated = folder / "generated" / natural.name
    generated.parent.mkdir()
    write_bvh(generate_motion(checkpoint, speech), generated)
    return natural, generated


@pytest.fixture(scope="module")
def viewer(demo_takes):
    server = ViewerServer(load_figures([str(path) for path in demo_takes], 4), "127.0.0.1", 0)
    server.start()
    yield server
    server.shutdown()
    server.server_close()


def open_viewer(browser: Browser, url: str) -> dict:
    browser.open(url)
    browser.wait_for("window.viewer && (window.viewer.ready || window.viewer.error)", LOAD_S)
    assert browser.evaluate("window.viewer.error") is None
    return browser.evaluate("viewer.state()")


def projected(state: dict, points: np.ndarray) -> np.ndarray:
    """`(n, 2)` integer viewport pixels (x, y) of world `points` `(n, 3)` through the page's camera."""
    view = np.array(state["view"]).reshape(4, 4).T  # column-major, as WebGL holds it
    projection = np.array(state["projection"]).reshape(4, 4).T
    clip = (projection @ view @ np.c_[points, np.ones(len(points))].T).T
    ndc = clip[:, :2] / clip[:, 3:]
    canvas = state["canvas"]
    x = canvas["left"] + (ndc[:, 0] + 1) / 2 * canvas["width"]
    y = canvas["top"] + (1 - ndc[:, 1]) / 2 * canvas["height"]
    return np.floor(np.c_[x, y]).astype(int)


def coloured(pixels: np.ndarray) -> np.ndarray:
    """Which of `(n, 3)` RGB pixels are a figure's colour (draw.js Gesture.COLORS), not the grey
    background or floor grid (anti-aliased or not)."""
    return pixels.max(axis=-1).astype(int) - pixels.min(axis=-1) > COLOURED


def seek_and_hold(browser: Browser, seconds: float, frame: int) -> dict:
    browser.evaluate(f"viewer.pause(); viewer.seek({seconds})")
    browser.wait_for(f"viewer.frame === {frame} && viewer.drawn > 2", LOAD_S)
    browser.evaluate("document.getElementById('labels').hidden = true")  # HTML text, not the scene
    drawn = browser.evaluate("viewer.drawn")
    browser.wait_for(f"viewer.drawn > {drawn + 1}", LOAD_S)  # a frame drawn without the labels
    return browser.evaluate("viewer.state()")


@pytest.mark.parametrize("renderer", ["webgl", "2d"])
def test_figures_are_drawn_where_our_kinematics_puts_them(demo_takes, viewer, renderer):
    query = "?renderer=2d" if renderer == "2d" else ""
    frame = 60
    with Browser(*SOFTWARE_WEBGL) as browser:
        open_viewer(browser, viewer.url + query)
        state = seek_and_hold(browser, frame / 30, frame)
        assert state["renderer"] == "2d canvas" if renderer == "2d" else "SwiftShader" in state["renderer"]
        joints = np.concatenate([
            joint_positions(read_bvh(path))[shown] + offset
            for path, shown, offset in zip(demo_takes, state["frames"], state["offsets"], strict=True)
        ])  # fmt: skip
        pixels = projected(state, joints)
        drawn = browser.screenshot()[pixels[:, 1], pixels[:, 0]]
        assert coloured(drawn).all()
        # The same page and camera with the figures hidden: those pixels are floor or background.
        open_viewer(browser, viewer.url + (query + "&" if query else "?") + "figures=none")
        empty_state = seek_and_hold(browser, frame / 30, frame)
        assert np.allclose(empty_state["view"], state["view"]) and empty_state["offsets"] == state["offsets"]
        empty = browser.screenshot()[pixels[:, 1], pixels[:, 0]]
        assert not coloured(empty).any()


SHOWN_AT_REFRESH = (
    "new Promise((done) => requestAnimationFrame(() => done([viewer.clock.currentTime, viewer.frame])))"
)
"""The audio element's clock and the frame drawn, read at a display refresh just after the page's
own drawing (its callback was queued first): the frame on screen for that refresh and the clock
then, without the wait of a page loaded by software rendering for its next refresh."""


def generated_label(demo_takes) -> str:
    """The generated take's folder and name as the page labels it."""
    return f"{demo_takes[1].parent.name}/{demo_takes[1].name}"


def test_the_frame_follows_the_speech_clock_and_silence_is_noted(demo_takes, viewer):
    with Browser(*SOFTWARE_WEBGL, AUTOPLAY) as browser:
        open_viewer(browser, viewer.url)
        notes = browser.evaluate("document.getElementById('notes').textContent")
        assert f"{generated_label(demo_takes)}: no speech" in notes and "plays silent" in notes
        assert seek_and_hold(browser, 10, 300)["frames"] == [300, 300]
        browser.evaluate("viewer.seek(0); viewer.play()")
        browser.wait_for("viewer.playing && viewer.frame < 30", LOAD_S)  # drawn since the seek
        samples, began = [], time.monotonic()
        while time.monotonic() - began < 5:
            samples.append(browser.evaluate(SHOWN_AT_REFRESH))
            time.sleep(0.1)
    times = np.array([t for t, _ in samples])
    assert times[-1] - times[0] > 4  # the speech played
    for t, shown in samples:
        assert abs(shown - math.floor(30 * t)) <= 1, (t, shown)


SAVED_WAV_BASE64 = """fetch(document.getElementById('save-wav').href).then(r => r.arrayBuffer()).then((b) => {
  let text = ""; const bytes = new Uint8Array(b); for (const byte of bytes) text += String.fromCharCode(byte);
  return btoa(text); })"""
"""The live page's saved WAV, as base64."""


def test_live_page_streams_the_microphone_and_draws_what_gesture_stream_gives(tmp_path):
    checkpoint = checkpoint_for(tmp_path, speech_like(SECONDS), *STREAMING)
    microphone = tmp_path / "speech.wav"
    soundfile.write(microphone, speech_like(6.0, seed=1), RATE, subtype="PCM_16")
    with (
        ServerProcess(checkpoint, tmp_path, "capacity_probe_s=0", "token=secret") as server,
        Browser(*SOFTWARE_WEBGL, AUTOPLAY, *fake_microphone(microphone)) as browser,
    ):
        page = server.url.replace("ws://", "http://") + "/?autostart=1"
        browser.open(page + "&token=wrong")
        browser.wait_for("window.live && live.state === 'failed'", LOAD_S)
        assert "token" in browser.evaluate("document.getElementById('status').textContent")
        browser.open(page + "&token=secret")
        browser.wait_for("window.live && live.frames.length >= 60", LOAD_S)
        browser.evaluate("live.stop()")
        browser.wait_for("live.state === 'ended'", LOAD_S)
        sent = np.frombuffer(base64.b64decode(browser.evaluate("live.sentBase64()")), "<f4")
        rate = browser.evaluate("live.sampleRate")
        received = np.array(browser.evaluate("live.frames"))
        drawn = np.array(browser.evaluate("live.frames.map((_, k) => live.positionsOf(k))"))
        latency = browser.evaluate("document.getElementById('latency').textContent")
        saved = parse_bvh(browser.evaluate("fetch(document.getElementById('save').href).then(r => r.text())"))
        wav = base64.b64decode(browser.evaluate(SAVED_WAV_BASE64))
        assert (
            browser.evaluate("document.getElementById('start').disabled") is False
        )  # a new session may start
        assert "token" not in browser.evaluate("location.href")  # taken out of the address bar
        browser.evaluate("document.getElementById('replay').click()")
        browser.wait_for("live.shown < 10", LOAD_S)  # the replay starts from the first frame
        browser.wait_for("live.shown >= 30", LOAD_S)  # and plays on with its speech's clock
    model = load_streaming_model(checkpoint)
    stream = StreamingGenerator(model, rate)
    values = np.concatenate([stream.push(sent), stream.finish()])
    np.testing.assert_allclose(received, values, atol=STREAM_TOLERANCE, rtol=0)
    motion = Motion(skeleton=model.template.skeleton, frame_time=1 / model.fps, values=values)
    positions = joint_positions(motion).reshape(len(values), -1)
    # Each joint's rotation within the tolerance turns every joint below it by at most that angle.
    reach = np.abs(positions).max() * motion.skeleton.num_joints
    np.testing.assert_allclose(drawn, positions, atol=math.radians(STREAM_TOLERANCE) * reach, rtol=0)
    assert re.search(r"latency speech to drawn frame: \d+ ms median", latency), latency
    np.testing.assert_array_equal(saved.values, received)  # the session saved as BVH, every digit
    speech, wav_rate = soundfile.read(io.BytesIO(wav), dtype="float32")
    assert wav_rate == rate
    np.testing.assert_array_equal(speech, sent)  # and its speech as WAV, every sample sent


def test_live_page_says_when_the_server_stops_and_when_it_is_gone(tmp_path):
    checkpoint = checkpoint_for(tmp_path, speech_like(SECONDS), *STREAMING)
    microphone = tmp_path / "speech.wav"
    soundfile.write(microphone, speech_like(6.0, seed=1), RATE, subtype="PCM_16")
    with Browser(*SOFTWARE_WEBGL, AUTOPLAY, *fake_microphone(microphone)) as browser:
        with ServerProcess(checkpoint, tmp_path, "capacity_probe_s=0") as server:
            browser.open(server.url.replace("ws://", "http://") + "/?autostart=1")
            browser.wait_for("window.live && live.frames.length > 0", LOAD_S)
        browser.wait_for("live.state === 'failed'", LOAD_S)
        status = browser.evaluate("document.getElementById('status').textContent")
        browser.evaluate("document.getElementById('start').click()")  # try again: no server now
        assert browser.evaluate("live.state") != "failed"
        browser.wait_for("live.state === 'failed'", LOAD_S)
        retried = browser.evaluate("document.getElementById('status').textContent")
    assert "closed before the stream's end: 1001" in status and "stopping" in status
    assert "cannot reach the streaming server" in retried


def standing_stick(frames: int) -> str:
    """A BVH of a person-high stick figure standing still, arms down: tall and narrow (a box that
    a camera fitted to the vertical field of view alone cuts at the head and feet)."""
    head = "JOINT Head\n{\nOFFSET 0 80 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 5 0\n}\n}"
    foot = "JOINT Foot\n{\nOFFSET 10 -90 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 0 5\n}\n}"
    hierarchy = f"HIERARCHY\nROOT Hips\n{{\nOFFSET 0 90 0\nCHANNELS 3 Xposition Yposition Zposition\n{head}\n{foot}\n}}\n"
    return hierarchy + f"MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n" + "0 90 0 0 0 0 0 0 0\n" * frames


def test_a_still_pose_is_framed_whole_and_motion_past_its_speech_plays_on(tmp_path):
    """A 1-frame standing pose is inside the canvas, every joint (the camera fits the narrower field
    of view); speech of 1 s beside 3 s of motion: a silent clock carries the frame on to the end."""
    still, moving = tmp_path / "still" / "pose.bvh", tmp_path / "moving" / "pose.bvh"
    for path, frames in ((still, 1), (moving, 90)):
        path.parent.mkdir()
        path.write_text(standing_stick(frames))
    soundfile.write(moving.with_suffix(".wav"), speech_like(1.0), RATE, subtype="PCM_16")
    server = ViewerServer(load_figures([str(still), str(moving)], 4), "127.0.0.1", 0)
    server.start()
    try:
        with Browser(*SOFTWARE_WEBGL, AUTOPLAY) as browser:
            state = open_viewer(browser, server.url)
            notes = browser.evaluate("document.getElementById('notes').textContent")
            labels = browser.evaluate("[...document.querySelectorAll('.label')].map((l) => l.textContent)")
            joints = joint_positions(read_bvh(still))[0] + state["offsets"][0]
            pixels = projected(state, joints)
            canvas = state["canvas"]
            assert (pixels[:, 0] >= canvas["left"]).all() and (
                pixels[:, 0] < canvas["left"] + canvas["width"]
            ).all()
            assert (pixels[:, 1] >= canvas["top"]).all() and (
                pixels[:, 1] < canvas["top"] + canvas["height"]
            ).all()
            browser.evaluate("viewer.seek(2.5)")
            browser.wait_for("viewer.frames[1] === 75", LOAD_S)  # past the speech's end, reachable
            browser.evaluate("viewer.seek(0.5); viewer.play()")
            browser.wait_for("viewer.time > 1.5 && viewer.playing", LOAD_S)  # played on past the speech
    finally:
        server.shutdown()
        server.server_close()
    assert "a silent clock carries on" in notes
    assert labels == ["still/pose.bvh", "moving/pose.bvh"]
