"""Bounded connection statistics, TLS with a self-signed certificate, the access policy's pieces, and
`gesture.stream` against hostile servers (each a small WebSocket server in this process)."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import shutil
import subprocess
import time
import tracemalloc

import numpy as np
import pytest
import soundfile
from omegaconf import OmegaConf
from websockets.asyncio.client import connect
from websockets.asyncio.server import serve

import gesture.streaming.server as server_module
from gesture.errors import InputError
from gesture.stream import stream
from gesture.streaming.access import AccessPolicy, beyond_loopback
from gesture.streaming.lateness import lateness_growth
from gesture.streaming.protocol import hierarchy_message
from gesture.streaming.record import ConnectionRecord, LagBlocks, LatenessHistogram
from gesture.streaming.server import StreamingServer
from gesture.streaming.settings import settings_from
from tests.real_programs import PROGRAM_ABSENT
from tests.streaming_checkpoint import RATE, speech_like
from tests.test_streaming_server import SETTINGS, model, run_with_server  # noqa: F401 (model: a fixture)

FRAMES = 100_000


def test_connection_statistics_stay_fixed_in_size_over_100k_frames():
    record = ConnectionRecord("peer", LatenessHistogram(50), LagBlocks(64))
    rng = np.random.default_rng(0)
    lateness = rng.gamma(2.0, 0.01, FRAMES)
    lag = 0.3 + np.linspace(0, 0.5, FRAMES) + rng.normal(0, 0.01, FRAMES)
    tracemalloc.start()
    for late, behind in zip(lateness, lag, strict=True):
        record.lateness.add(late)
        record.lag.add(np.array([behind]))
        if record.lateness.total == 1000:
            early, _ = tracemalloc.get_traced_memory()
    late_memory, _ = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert record.lateness.counts.shape == (350,) and len(record.lag.counts) <= 64
    assert late_memory - early < 20_000  # no growth per frame (a list of floats: 800 kB more)
    for q in (50, 95):  # within a bin: a fiftieth of a decade, 4.7 %
        assert record.lateness.percentile(q) == pytest.approx(np.percentile(lateness, q), rel=0.05)
    assert record.lag.growth() == pytest.approx(lateness_growth(lag), abs=0.5 / 64)


def test_origins_and_addresses_of_the_access_policy():
    policy = AccessPolicy([None, "http://localhost:*", "https://app.example"], None)
    assert policy.origin_allowed(None) and policy.origin_allowed("http://localhost:8080")
    assert policy.origin_allowed("http://localhost") and policy.origin_allowed("https://app.example")
    for other in ("http://localhost.evil.example", "http://localhost:80x", "https://localhost:1", "null"):
        assert not policy.origin_allowed(other), other
    assert (
        not beyond_loopback("127.0.0.1") and not beyond_loopback("::1") and not beyond_loopback("localhost")
    )
    assert beyond_loopback("0.0.0.0") and beyond_loopback("192.168.1.5") and beyond_loopback("example.org")


def test_binding_beyond_loopback_without_a_token_warns(model, monkeypatch, caplog):  # noqa: F811
    async def no_socket(*args, **kwargs):
        return None

    monkeypatch.setattr(server_module, "serve", no_socket)
    asyncio.run(StreamingServer(model, SETTINGS).start("0.0.0.0", 0))
    assert any("beyond loopback without a token" in r.getMessage() for r in caplog.records)


def test_a_bug_logs_its_traceback_within_the_rate_and_one_line_after(model, monkeypatch, caplog):  # noqa: F811
    async def broken(self):
        raise RuntimeError("a bug")

    monkeypatch.setattr(server_module.Connection, "serve", broken)

    async def scenario(server, url):
        codes = []
        for _ in range(30):
            async with connect(url) as connection:
                await connection.wait_closed()
                codes.append(connection.close_code)
        return codes

    with caplog.at_level("INFO", logger="gesture.streaming.server"):
        codes = run_with_server(model, scenario)
    failed = [r for r in caplog.records if "stream failed" in r.getMessage()]
    assert codes == [1011] * 30 and 0 < len(failed) <= 30
    traced = [r for r in failed if r.exc_info]
    assert len(traced) == SETTINGS.log_lines_burst  # the first ones in full, then a line each within the rate
    assert all("RuntimeError: a bug (traceback left out" in r.getMessage() for r in failed if not r.exc_info)


@pytest.mark.parametrize(
    ("setting", "value", "problem"),
    [
        ("allowed_origins", "foo", "allowed_origins='foo' must be a list"),
        ("sample_rates", ["abc"], "sample_rates\\[0\\]='abc' is not a number"),
        ("sample_rates", [8000.5], "sample_rates\\[0\\]=8000.5 must be a whole number"),
        ("token", [1], "token=\\[1\\] must be a string or null"),
    ],
    ids=["origins-not-a-list", "rate-a-word", "rate-a-fraction", "token-a-list"],
)
def test_a_setting_of_the_wrong_type_is_named_with_what_it_must_be(setting, value, problem):
    cfg = OmegaConf.load("conf/serve.yaml")
    cfg[setting] = value
    with pytest.raises(InputError, match=problem):
        settings_from(cfg)


def self_signed(folder):
    """A self-signed certificate for 127.0.0.1 and its key (PEM files), made with openssl."""
    if shutil.which("openssl") is None:  # under GESTURE_REQUIRE_REAL=1 (CI) a failure
        pytest.skip(
            f"{PROGRAM_ABSENT}: openssl, for a self-signed certificate (install: apt-get install openssl)"
        )
    cert, key = folder / "cert.pem", folder / "key.pem"
    subprocess.run(
        ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=127.0.0.1",
         "-addext", "subjectAltName=IP:127.0.0.1", "-keyout", str(key), "-out", str(cert)],
        check=True, capture_output=True,
    )  # fmt: skip
    return cert, key


def stream_settings(tmp_path, url, **changes):
    wav = tmp_path / "speech.wav"
    soundfile.write(wav, speech_like(0.4), RATE, subtype="FLOAT")
    settings = {"checkpoint": None, "input": str(wav), "chunk_ms": 20, "realtime": False, "url": url,
                "decoder_weights": "float32", "threads": 1, "timeout_s": 2.0, "max_reply_bytes": 100_000,
                "token": None, "cafile": None, "output": str(tmp_path / "out.bvh")}  # fmt: skip
    return OmegaConf.create({**settings, **changes})


def test_tls_serves_wss_to_a_client_that_trusts_the_certificate(model, tmp_path):  # noqa: F811
    cert, key = self_signed(tmp_path)
    settings = type(SETTINGS)(**{**SETTINGS.__dict__, "certfile": str(cert), "keyfile": str(key)})

    async def scenario(server, url):
        secure = url.replace("ws://", "wss://")
        result = await asyncio.to_thread(stream, stream_settings(tmp_path, secure, cafile=str(cert)))
        with pytest.raises(InputError, match="CERTIFICATE_VERIFY_FAILED"):
            await asyncio.to_thread(stream, stream_settings(tmp_path, secure))  # the system's authorities
        with pytest.raises(InputError, match="streaming through the server failed"):
            await asyncio.to_thread(stream, stream_settings(tmp_path, url))  # plain ws:// to a TLS port
        return server.scheme, result.motion.num_frames

    assert run_with_server(model, scenario, settings) == ("wss", 12)


HIERARCHY = {
    "type": "hierarchy",
    "bvh": None,
    "fps": 30,
    "frame_time": 1 / 30,
    "channels": [],
    "algorithmic_latency_s": 0.3,
}


def hostile(replies):
    """A server's handler that answers a header with `replies(connection)` (a coroutine); a message
    "HIERARCHY" it sends stands for a real hierarchy message."""

    async def handler(connection):
        await connection.recv()
        await replies(connection)

    return handler


async def send_all(connection, messages):
    for message in messages:
        await connection.send(message)
    await asyncio.sleep(5)


def deep_bvh(depth):
    """A hierarchy of `depth` joints, each the child of the one before, in few bytes."""
    joints = "".join(f"JOINT j{i} {{\nOFFSET 0 0 0\nCHANNELS 0\n" for i in range(1, depth))
    return f"HIERARCHY\nROOT r {{\nOFFSET 0 0 0\nCHANNELS 0\n{joints}{'}' * depth}\nMOTION\nFrames: 0\nFrame Time: 0.0333\n"


async def few_frames(connection):
    """A reply to each audio message and the end, in order, but one frame in all."""
    await connection.send("HIERARCHY")
    chunk = 0
    async for message in connection:
        await connection.send(
            frames(0) if chunk == 0 else json.dumps({"type": "frames", "chunk": chunk, "frames": []})
        )
        chunk += 1
        if isinstance(message, str):
            await connection.send(json.dumps({"type": "end", "frames": 1}))
            await asyncio.sleep(5)


def frames(chunk, index=0, values=None):
    values = [0.0] * 498 if values is None else values
    return json.dumps(
        {"type": "frames", "chunk": chunk, "frames": [{"index": index, "time": 0.0, "values": values}]}
    )


@pytest.mark.parametrize(
    ("replies", "problem"),
    [
        (lambda c: send_all(c, ["x" * 200_000]), "a reply over 100000 bytes \\(max_reply_bytes\\)"),
        (lambda c: send_all(c, ["[1, 2]"]), "expected a hierarchy message from the server, got '\\[1, 2\\]'"),
        (lambda c: send_all(c, [json.dumps({"type": "hierarchy"})]), "lacks its bvh text"),
        (lambda c: send_all(c, ["HIERARCHY", frames(-3)]), "answered chunk -3 where chunk 0 was due"),
        (lambda c: send_all(c, ["HIERARCHY", frames(0, values=[1.0])]), "not 498 finite values each"),
        (lambda c: send_all(c, ["HIERARCHY", frames(0, index=7)]), "frames 0.. in order"),
        (lambda c: c.close(1011, "went wrong"), "closed the connection before the stream's end: 1011 \\('went wrong'\\)"),
        (lambda c: asyncio.sleep(5), "no answer from the server for 2 s \\(timeout_s\\)"),
        (lambda c: send_all(c, ["HIERARCHY" + json.dumps({"bvh": deep_bvh(1500)})]), "joints nested more than 256 deep"),
        (lambda c: send_all(c, ["HIERARCHY", *(frames(k, index=k) for k in range(60))]), "answered chunk \\d+ before it was sent"),
        (lambda c: send_all(c, ["HIERARCHY", frames(0, values=[True] * 498)]), "not 498 finite values each"),
        (lambda c: send_all(c, ["HIERARCHY" + json.dumps({"frame_time": 1e-300})]), "frame_time 1e-300 is not within 0.001..1 s"),
        (lambda c: send_all(c, ["HIERARCHY" + json.dumps({"algorithmic_latency_s": 1e300})]), "algorithmic_latency_s 1e\\+300 is not within 0..60 s"),
        (lambda c: few_frames(c), "the server ended the stream after 1 frames, where 0.4\\d s of audio makes 12"),
    ],
    ids=["oversized", "not-an-object", "hierarchy-shape", "negative-chunk", "short-frame", "index-gap", "closed", "silent",
         "nested-1500-deep", "chunks-not-sent-yet", "boolean-values", "tiny-frame-time", "huge-latency", "few-frames"],
)  # fmt: skip
def test_the_stream_command_refuses_a_hostile_server_in_one_line_within_its_timeout(
    model,  # noqa: F811 (the fixture)
    tmp_path,
    replies,
    problem,
):
    async def main():
        hierarchy = hierarchy_message(model.template, model.fps, 0.3)

        async def answer(connection):
            original = connection.send

            async def send(message):  # "HIERARCHY" and a JSON object: its fields changed
                if message.startswith("HIERARCHY"):
                    message = json.dumps({**json.loads(hierarchy), **json.loads(message[9:] or "{}")})
                await original(message)

            connection.send = send
            await replies(connection)

        async with serve(hostile(answer), "127.0.0.1", 0, max_size=None) as listening:
            url = f"ws://127.0.0.1:{listening.sockets[0].getsockname()[1]}"
            began = time.monotonic()
            with pytest.raises(InputError, match=problem) as refused:
                await asyncio.to_thread(stream, stream_settings(tmp_path, url))
            return time.monotonic() - began, str(refused.value)

    took, message = asyncio.run(main())
    assert took < 2.0 + 1.5 and "\n" not in message


def test_two_upgrade_headers_on_the_page_route_are_answered_without_a_traceback(model, caplog):  # noqa: F811
    """`Upgrade: h2c` and `Upgrade: websocket` on `/` (the live page's route): an answer each, and
    no library traceback per request (a bug would be logged within the rate, `_log_bug`)."""

    async def scenario(server, url):
        host, port = url.removeprefix("ws://").split(":")
        statuses = []
        for _ in range(30):
            reader, writer = await asyncio.open_connection(host, int(port))
            writer.write(
                b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: h2c\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\r\n"
            )
            await writer.drain()
            statuses.append((await reader.readline()).decode())
            writer.close()
        return statuses

    with caplog.at_level("DEBUG"):
        statuses = run_with_server(model, scenario)
    assert all(status.startswith("HTTP/1.1 ") and " 500 " not in status for status in statuses), statuses
    assert not [r for r in caplog.records if r.exc_info and "websockets" in r.name]


def test_the_live_page_s_own_origin_is_allowed_whatever_allowed_origins_says(model):  # noqa: F811
    """allowed_origins without the server's origin: the page it serves still connects; others do not."""
    from websockets.exceptions import InvalidStatus

    settings = dataclasses.replace(SETTINGS, allowed_origins=[None])

    async def scenario(server, url):
        port = url.rsplit(":", 1)[1]
        for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}"):
            async with connect(url, origin=origin) as connection:
                assert connection.state.name == "OPEN"
        with pytest.raises(InvalidStatus, match="403"):
            async with connect(url, origin="http://127.0.0.1:1"):
                pass
        return True

    assert run_with_server(model, scenario, settings)
