"""`python -m gesture.view`: which files it shows, what its server sends the page, its bad input
(tests/test_view_browser.py opens the page in a real browser)."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from gesture.errors import InputError
from gesture.motion import joint_positions, read_bvh, write_bvh
from gesture.view import main
from gesture.web.library import bvh_files, labels_of, load_figures, select_files, speech_beside
from gesture.web.live_route import live_page_response
from gesture.web.pages import page_file
from gesture.web.viewer_server import ViewerServer
from tests.real_programs import require_program
from tests.rest_motion import rest_pose


@pytest.fixture
def takes(tmp_path):
    """A GENEA-like folder pair: bvh/a.bvh with wav/a.wav, and b.bvh with b.wav beside it."""
    (tmp_path / "bvh").mkdir()
    (tmp_path / "wav").mkdir()
    write_bvh(rest_pose(12), tmp_path / "bvh" / "a.bvh")
    write_bvh(rest_pose(9), tmp_path / "b.bvh")
    for wav in (tmp_path / "wav" / "a.wav", tmp_path / "b.wav"):
        wav.write_bytes(b"RIFF-not-checked")
    return tmp_path


def test_inputs_are_files_folders_and_lists_in_order(takes):
    assert bvh_files([str(takes / "b.bvh"), str(takes / "bvh")], 4) == [
        takes / "b.bvh",
        takes / "bvh" / "a.bvh",
    ]
    assert speech_beside(takes / "bvh" / "a.bvh") == takes / "wav" / "a.wav"
    assert speech_beside(takes / "b.bvh") == takes / "b.wav"
    (takes / "b.wav").unlink()
    assert speech_beside(takes / "b.bvh") is None
    (takes / "b.WAV").write_bytes(b"RIFF")  # the suffix in upper case, as .BVH is found
    assert speech_beside(takes / "b.bvh") == takes / "b.WAV"


@pytest.mark.parametrize(
    ("given", "message"),
    [("wav", "no .bvh files in this folder"), ("wav/a.wav", "not a .bvh file"), ("gone", "no such file")],
)
def test_bad_inputs_are_one_line_naming_the_path(takes, given, message):
    with pytest.raises(InputError, match=message):
        bvh_files([str(takes / given)], 4)


def test_more_figures_than_the_page_shows_is_refused(takes):
    with pytest.raises(InputError, match="at most 1"):
        bvh_files([str(takes / "b.bvh"), str(takes / "bvh")], 1)


def test_folders_of_many_takes_are_paired_by_stem_and_one_picked(tmp_path):
    """README's `input=[nat_bvh/,gen_bvh/]` on evaluation folders of more takes than the page shows."""
    for folder in ("nat", "gen"):
        (tmp_path / folder).mkdir()
        for k in range(6):
            write_bvh(rest_pose(3), tmp_path / folder / f"take{k}.bvh")
    (tmp_path / "gen" / "extra.bvh").write_text("")
    inputs = [str(tmp_path / "nat"), str(tmp_path / "gen")]
    chosen = select_files(inputs, 4)
    assert chosen.paths == [tmp_path / "nat" / "take0.bvh", tmp_path / "gen" / "take0.bvh"]
    assert chosen.notes == ["take take0 of each folder: 5 other takes in common (take=NAME picks one)"]
    assert select_files(inputs, 4, "take3").paths == [
        tmp_path / "nat" / "take3.bvh",
        tmp_path / "gen" / "take3.bvh",
    ]
    with pytest.raises(InputError, match="take=extra: not a BVH stem of every folder"):
        select_files(inputs, 4, "extra")


def test_labels_are_the_shortest_path_tails_that_tell_figures_apart(tmp_path):
    nat, gen = tmp_path / "nat" / "bvh" / "take.bvh", tmp_path / "gen" / "bvh" / "take.bvh"
    assert labels_of([nat, gen]) == ["nat/bvh/take.bvh", "gen/bvh/take.bvh"]
    assert labels_of([tmp_path / "a.bvh", tmp_path / "b.bvh"]) == [
        f"{tmp_path.name}/a.bvh",
        f"{tmp_path.name}/b.bvh",
    ]
    assert labels_of([Path("here.bvh")]) == [f"{Path.cwd().name}/here.bvh"]
    assert labels_of([Path("/here.bvh")]) == ["here.bvh"]


def test_the_server_sends_our_kinematics_positions_and_the_speech(takes):
    (takes / "b.wav").unlink()
    figures = load_figures([str(takes / "bvh"), str(takes / "b.bvh")], 4)
    server = ViewerServer(figures, "127.0.0.1", 0)
    server.start()
    try:
        described = json.load(urllib.request.urlopen(server.url + "figures.json"))["figures"]
        assert [(f["label"], f["folder"], f["audio"], f["frames"]) for f in described] == [
            ("bvh/a.bvh", "bvh", True, 12), (f"{takes.name}/b.bvh", takes.name, False, 9)
        ]  # fmt: skip
        sent = np.frombuffer(urllib.request.urlopen(server.url + "positions/0").read(), "<f4")
        expected = joint_positions(read_bvh(takes / "bvh" / "a.bvh")).astype(np.float32)
        np.testing.assert_array_equal(sent.reshape(expected.shape), expected)
        assert described[0]["parents"] == list(read_bvh(takes / "bvh" / "a.bvh").skeleton.parents)
        assert urllib.request.urlopen(server.url + "audio/0").read() == b"RIFF-not-checked"
        assert urllib.request.urlopen(server.url).read() == page_file("viewer.html")[0]
        for missing in ("audio/1", "positions/2", "static/../library.py", "static/nothing.js"):
            with pytest.raises(urllib.error.HTTPError, match="404"):
                urllib.request.urlopen(server.url + missing)
    finally:
        server.shutdown()
        server.server_close()


def test_command_line_bad_input_is_one_line_and_exit_2(takes, run_main, capsys):
    with pytest.raises(SystemExit) as exited:
        run_main(main, f"input={takes / 'wav'}")
    assert exited.value.code == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"error: {takes / 'wav'}: no .bvh files in this folder  (debug=true shows the traceback)"
    ]


def error_line(run_main, capsys, *arguments: str) -> str:
    """The one line on stderr of `gesture.view arguments`, which must exit 2."""
    with pytest.raises(SystemExit) as exited:
        run_main(main, *arguments)
    assert exited.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    return line


def test_a_port_in_use_is_one_line_and_exit_2(takes, run_main, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        line = error_line(run_main, capsys, f"input={takes / 'b.bvh'}", f"port={port}")
    assert line.startswith(f"error: 127.0.0.1:{port}: the port is in use")


def test_a_bvh_without_frames_is_refused(takes):
    empty = takes / "empty.bvh"
    shutil.copy(takes / "b.bvh", empty)
    text = empty.read_text()
    head = text[: text.index("Frames:")]
    empty.write_text(head + "Frames: 0\nFrame Time: 0.0333333\n")
    with pytest.raises(InputError, match="empty.bvh"):
        load_figures([str(empty)], 4)


class _Connection:
    """The one call `live_page_response` makes of a server connection (for a missing file)."""

    def respond(self, status, text):
        return (status, text)


def test_the_streaming_port_serves_the_live_page_to_plain_gets_only():
    from websockets.datastructures import Headers
    from websockets.http11 import Request

    page = live_page_response(_Connection(), Request("/?token=x", Headers()))
    assert (page.status_code, page.body) == (200, page_file("live.html")[0])
    script = live_page_response(_Connection(), Request("/static/live.js", Headers()))
    assert script.headers["Content-Type"].startswith("text/javascript") and b"WebSocket" in script.body
    assert live_page_response(_Connection(), Request("/static/none.js", Headers()))[0] == 404
    for viewer_only in ("/static/viewer.html", "/static/viewer.js"):  # the viewer's, not served here
        assert live_page_response(_Connection(), Request(viewer_only, Headers()))[0] == 404
    assert live_page_response(_Connection(), Request("/stream", Headers())) is None
    upgrade = Headers([("Upgrade", "websocket"), ("Connection", "Upgrade")])
    assert live_page_response(_Connection(), Request("/", upgrade)) is None


def test_a_bvh_that_does_not_parse_is_one_line_naming_it(takes):
    broken = takes / "broken.bvh"
    broken.write_text("HIERARCHY\nROOT Hips\n{\n")
    with pytest.raises(InputError, match="broken.bvh"):
        load_figures([str(broken)], 4)


@require_program("chromium", "apt-get install chromium")
def test_the_page_draws_in_headless_chromium_with_software_webgl(takes):
    """The smoke test of `make test` (tests/test_view_browser.py holds the long ones), on a speech
    file that is no audio: the page plays silent and says so."""
    from experiments.browser import SOFTWARE_WEBGL, Browser

    server = ViewerServer(load_figures([str(takes / "b.bvh")], 4), "127.0.0.1", 0)
    server.start()
    try:
        with Browser(*SOFTWARE_WEBGL) as browser:
            browser.open(server.url)
            browser.wait_for("window.viewer && (viewer.ready || viewer.error)", 30)
            state = browser.evaluate("viewer.state()")
            notes = browser.evaluate("document.getElementById('notes').textContent")
    finally:
        server.shutdown()
        server.server_close()
    assert "SwiftShader" in state["renderer"] and state["frames"] == [0]
    assert f"{takes.name}/b.bvh: the browser cannot play its speech file; it plays silent" in notes


def test_the_command_prints_its_url_serves_it_and_stops_on_ctrl_c(takes):
    process = subprocess.Popen(
        [sys.executable, "-m", "gesture.view", f"input={takes / 'bvh'}", f"hydra.run.dir={takes / 'run'}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    try:
        for line in process.stdout:
            if found := re.search(r"viewer: (http://127\.0\.0\.1:\d+/)", line):
                break
        assert found, "no URL printed"
        assert b"viewer.js" in urllib.request.urlopen(found[1]).read()
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=20) == 0
    finally:
        process.kill()
        process.wait()


def test_no_input_is_one_line_and_exit_2(run_main, capsys):
    for arguments in ((), ("live=true",)):
        with pytest.raises(SystemExit) as exited:
            run_main(main, *arguments)
        assert exited.value.code == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert line.startswith(
            "error: pass input=" if not arguments else "error: live=true needs checkpoint="
        )


@pytest.mark.real
def test_live_true_serves_the_live_page_of_a_streaming_checkpoint(tmp_path):
    from tests.streaming_checkpoint import SECONDS, STREAMING, checkpoint_for, speech_like

    checkpoint = checkpoint_for(tmp_path, speech_like(SECONDS), *STREAMING)
    process = subprocess.Popen(
        [sys.executable, "-m", "gesture.view", "live=true", f"checkpoint={checkpoint}",
         f"hydra.run.dir={tmp_path / 'run'}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
    )  # fmt: skip
    try:
        for line in process.stdout:
            if found := re.search(r"live page \(microphone to motion\): (http://127\.0\.0\.1:\d+/)", line):
                break
        assert found, "no live page URL printed"
        assert urllib.request.urlopen(found[1]).read() == page_file("live.html")[0]
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()
        process.wait()


def test_live_true_forwards_gesture_serve_s_access_settings(run_main, monkeypatch):
    import gesture.view as view_module

    served = []
    monkeypatch.setattr(view_module, "serve_until_interrupted", served.append)
    run_main(
        main, "live=true", "checkpoint=net.ckpt", "token=s3", "allowed_origins=[null,'https://a.example']"
    )
    (cfg,) = served
    assert cfg.token == "s3" and list(cfg.allowed_origins) == [None, "https://a.example"]
    assert cfg.checkpoint == "net.ckpt" and cfg.token_file is None and cfg.certfile is None


def _raw_get(url: str, request: bytes) -> bytes:
    """The status line the server at `url` answers the raw `request` with (b"" when it closes)."""
    host, port = url.removeprefix("http://").rstrip("/").rsplit(":", 1)
    with socket.create_connection((host.strip("[]"), int(port)), timeout=10) as connection:
        connection.sendall(request)
        return connection.makefile("rb").readline()


def test_the_viewer_refuses_other_hosts_odd_digits_and_closes_silent_connections(takes):
    server = ViewerServer(load_figures([str(takes / "b.bvh")], 4), "127.0.0.1", 0, timeout_s=0.5)
    server.start()
    port = server.server_address[1]
    try:
        for host, status in ((f"127.0.0.1:{port}", b" 200 "), (f"localhost:{port}", b" 200 "),
                             ("evil.example", b" 421 "), (f"evil.example:{port}", b" 421 ")):  # fmt: skip
            answer = _raw_get(server.url, f"GET /positions/0 HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
            assert status in answer, (host, answer)
        odd = f"GET /positions/\xb2 HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n"
        assert b" 404 " in _raw_get(server.url, odd.encode("latin-1"))
        began = time.monotonic()
        with socket.create_connection(("127.0.0.1", port), timeout=10) as half:
            half.sendall(b"GET / HTTP/1.1\r\nHost: 127")  # and nothing more
            assert half.recv(100) == b"" and time.monotonic() - began < 5  # closed by the server
    finally:
        server.shutdown()
        server.server_close()


@pytest.mark.parametrize(("port", "named"), [("99999", "99999"), ("abc", "'abc'"), ("-1", "-1")])
def test_a_bad_port_is_one_line_and_exit_2(takes, run_main, capsys, port, named):
    line = error_line(run_main, capsys, f"input={takes / 'b.bvh'}", f"port={port}")
    assert line.startswith(f"error: port={named}: must be a whole number within 0..65535")


def test_an_ipv6_host_is_served(takes):
    try:
        server = ViewerServer(load_figures([str(takes / "b.bvh")], 4), "::1", 0)
    except InputError as error:
        pytest.skip(f"no IPv6 loopback here: {error}")
    server.start()
    try:
        assert server.url.startswith("http://[::1]:")
        assert urllib.request.urlopen(server.url + "figures.json").status == 200
    finally:
        server.shutdown()
        server.server_close()


def test_figures_in_different_units_are_noted(takes):
    from gesture.web.library import units_note

    (centimetres,) = load_figures([str(takes / "b.bvh")], 4)
    metres = dataclasses.replace(centimetres, label="m.bvh", positions=centimetres.positions / 100)
    assert units_note([centimetres, centimetres], 5) is None
    note = units_note([centimetres, metres], 5)
    assert note.startswith("the figures' heights differ more than 5 times") and "m.bvh" in note


def test_open_without_a_browser_says_to_open_the_url(monkeypatch, capsys):
    import gesture.view as view_module

    monkeypatch.setattr(view_module.webbrowser, "open", lambda url: False)
    view_module.open_page("http://127.0.0.1:1/")
    assert capsys.readouterr().out == "no browser found: open http://127.0.0.1:1/\n"


def test_ctrl_c_while_the_files_load_is_a_log_line_not_a_traceback(takes, run_main, monkeypatch, capsys):
    import gesture.view as view_module

    def interrupted(*arguments):
        raise KeyboardInterrupt

    monkeypatch.setattr(view_module, "load_paths", interrupted)
    run_main(main, f"input={takes / 'b.bvh'}")  # returns: no KeyboardInterrupt
    assert "Traceback" not in capsys.readouterr().err


def test_no_bone_from_a_root_on_the_floor_or_a_joint_named_in_conf():
    from gesture.web.library import Bones, unboned_joints

    names, parents = ("body_world", "b_root", "b_head", "b_foot"), (-1, 0, 1, 1)
    positions = np.array([[[0, 0, 0], [0, 93, 0], [0, 170, 0], [0, 5, 0]]] * 3, np.float32)
    assert unboned_joints(names, parents, positions, Bones(floor_share=0.01)) == (0,)
    assert unboned_joints(names, parents, positions, Bones(("b_root",), 0.0)) == (1,)
    positions[:, 0, 1] = 93  # a root that is the hips, not a floor anchor
    assert unboned_joints(names, parents, positions, Bones(floor_share=0.01)) == ()
