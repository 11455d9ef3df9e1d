"""Hostile clients against a real `python -m gesture.serve` process on 127.0.0.1 (issue 28's attacks,
scaled down): one server for the module, with a token; the signal tests start their own. Every
client loop is bounded by a count and a deadline."""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import time

import numpy as np
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from experiments.serve_process import ServerProcess
from tests.streaming_checkpoint import RATE, STREAMING, checkpoint_for, speech_like

pytestmark = pytest.mark.real

TOKEN = "a-shared-token-for-the-tests"
SERVER = ("idle_timeout_s=1.0", "header_timeout_s=0.5", "close_timeout_s=1.0", "max_connections_per_peer=4")
"""The module server's settings beside conf/serve.yaml's (and its token file)."""
ATTACK_S, ATTACKERS, SOURCES = 5.0, 64, 16
"""The header-echo attack: its seconds, its clients, from this many loopback addresses 127.0.0.2.. (4 each)."""
LOG_BYTES_PER_S = 10_000
"""The most the log file and stdout together may grow per second under the attack."""
CHUNK = RATE // 30
TIMEOUT_S = 20.0


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return checkpoint_for(tmp_path_factory.mktemp("ckpt"), speech_like(2.0), *STREAMING)


@pytest.fixture(scope="module")
def server(checkpoint, tmp_path_factory):
    folder = tmp_path_factory.mktemp("serve")
    (folder / "token").write_text(TOKEN + "\n")
    with ServerProcess(checkpoint, folder, f"token_file={folder / 'token'}", *SERVER) as process:
        yield process


def header(rate: object = RATE, **extra: object) -> str:
    return json.dumps({"sample_rate": rate, "channels": 1, "format": "f32le", "token": TOKEN, **extra})


def run(coroutine):
    return asyncio.run(asyncio.wait_for(coroutine, TIMEOUT_S))


async def refused(url: str, first: str, source: str = "127.0.0.1", **options) -> tuple[dict, int, str]:
    """Send `first` from `source`: the server's reply, its close code and reason. A server that
    refuses at once (a full peer) may close before `first` is sent: its reply is read all the same."""
    async with connect(url, max_size=None, local_addr=(source, 0), **options) as connection:
        with contextlib.suppress(ConnectionClosed):
            await connection.send(first)
        reply = json.loads(await connection.recv())
        with contextlib.suppress(ConnectionClosed):
            await connection.recv()
        return reply, connection.close_code, connection.close_reason


async def paced(url: str, seconds: float) -> list[float]:
    """A client sending `seconds` of audio in one-frame messages at real-time pace, without waiting
    for replies: each reply's wait after its message's sending, s."""
    audio = speech_like(seconds, 3)
    async with connect(url) as connection:
        await connection.send(header())
        json.loads(await connection.recv())
        sent: list[float] = []

        async def send() -> None:
            began = time.perf_counter()
            for k, start in enumerate(range(0, audio.shape[0] - CHUNK + 1, CHUNK)):
                await asyncio.sleep(began + (k + 1) * CHUNK / RATE - time.perf_counter())
                sent.append(time.perf_counter())
                await connection.send(audio[start : start + CHUNK].astype("<f4").tobytes())
            await connection.send(json.dumps({"type": "end"}))

        sending = asyncio.create_task(send())
        waits = []
        while (reply := json.loads(await connection.recv()))["type"] == "frames":
            if reply["chunk"] < len(sent):
                waits.append(time.perf_counter() - sent[reply["chunk"]])
        await sending
        return waits


def test_the_server_logs_its_measured_capacity_before_it_listens(server):
    """The start-up probe's line (gesture.streaming.capacity) comes before the serving line."""
    lines = server.output.splitlines()
    (at,) = [
        i
        for i, line in enumerate(lines)
        if any(f"capacity: {b} " in line for b in ("about", "all", "at least"))
    ]
    assert "in real time on this CPU" in lines[at] and "decoder step ms by streams 1: " in lines[at]
    assert at < next(i for i, line in enumerate(lines) if "serving " in line)


def test_a_long_header_value_comes_back_short_and_the_echo_attack_keeps_the_log_small(server):
    reply, code, _ = run(refused(server.url, header("x" * 3000)))
    assert code == 1008 and "more characters" in reply["message"] and len(reply["message"]) < 300
    huge = header("y" * 250_000)

    async def attacker(k: int, deadline: float) -> int:
        attempts = 0
        while time.monotonic() < deadline:
            with contextlib.suppress(ConnectionClosed, OSError, InvalidStatus):
                await refused(server.url, huge, f"127.0.0.{2 + k % SOURCES}")
            attempts += 1
        return attempts

    async def attack() -> int:
        deadline = time.monotonic() + ATTACK_S
        return sum(await asyncio.gather(*(attacker(k, deadline) for k in range(ATTACKERS))))

    before, began = server.log_bytes(), time.monotonic()
    attempts = run(attack())
    grown = (server.log_bytes() - before) / (time.monotonic() - began)
    assert attempts > 100 and grown <= LOG_BYTES_PER_S, (attempts, grown)
    assert "yyyyyyyyyy" not in server.output and "left out before this one" in server.output


def test_connections_that_send_a_sample_each_keep_the_log_small(server):
    """Eight addresses that each open, send their header and one sample, and go away, over and over:
    under log_min_audio_s of audio their lines go through the rate limit."""

    async def one_sample(source: str, deadline: float) -> int:
        attempts = 0
        while time.monotonic() < deadline:
            with contextlib.suppress(ConnectionClosed, OSError, InvalidStatus):
                async with connect(server.url, local_addr=(source, 0)) as connection:
                    await connection.send(header())
                    await connection.recv()
                    await connection.send(bytes(4))
            attempts += 1
        return attempts

    async def attack() -> int:
        deadline = time.monotonic() + 3.0
        return sum(await asyncio.gather(*(one_sample(f"127.0.2.{2 + k}", deadline) for k in range(8))))

    before, began = server.log_bytes(), time.monotonic()
    attempts = run(attack())
    time.sleep(0.5)  # the last connections' lines
    grown = (server.log_bytes() - before) / (time.monotonic() - began)
    assert attempts > 50 and grown <= LOG_BYTES_PER_S, (attempts, grown)


def test_fresh_sample_rates_are_refused_at_once_and_do_not_stall_a_streaming_client(server):
    async def churn() -> list[tuple[int, str]]:
        async def one(k: int) -> list[tuple[int, str]]:  # 40 rates never asked for before, in turn
            source = f"127.0.1.{k + 1}"
            rates = range(8001 + 40 * k, 8041 + 40 * k)
            return [
                (code, reply["message"])
                for reply, code, _ in [await refused(server.url, header(r), source) for r in rates]
            ]

        return sum(await asyncio.gather(*(one(k) for k in range(8))), [])

    async def during_churn() -> tuple[list[float], list[tuple[int, str]]]:
        return await asyncio.gather(paced(server.url, 2.0), churn())

    quiet = np.percentile(run(paced(server.url, 2.0)), 95)
    waits, refusals = run(during_churn())
    assert len(refusals) == 320 and all(code == 1008 and "(sample_rates)" in text for code, text in refusals)
    assert np.percentile(waits, 95) <= max(1.5 * quiet, quiet + 0.05), (quiet, np.percentile(waits, 95))


def test_one_peer_cannot_take_every_slot_and_a_trickle_of_audio_is_closed(server):
    async def scenario():
        async with contextlib.AsyncExitStack() as stack:
            for _ in range(4):  # max_connections_per_peer
                connection = await stack.enter_async_context(connect(server.url))
                await connection.send(header())
                await connection.recv()
            full = await refused(server.url, header())
            async with connect(server.url, max_size=None, local_addr=("127.0.0.2", 0)) as other_peer:
                await other_peer.send(header())
                other = json.loads(await other_peer.recv())["type"]
        # From a third address: the server may not have counted the closes of the four above yet.
        async with connect(server.url, local_addr=("127.0.0.3", 0)) as trickle:
            await trickle.send(header())
            await trickle.recv()
            began = time.monotonic()
            with contextlib.suppress(ConnectionClosed):
                for _ in range(60):  # one sample every 0.1 s, for at most 6 s
                    await trickle.send(bytes(4))
                    await asyncio.sleep(0.1)
            return full, other, trickle.close_code, trickle.close_reason, time.monotonic() - began

    (reply, code, _), other, trickle_code, reason, took = run(scenario())
    assert code == 1013 and "max_connections_per_peer" in reply["message"]
    assert other == "hierarchy"  # another address still gets in
    assert trickle_code == 1008 and "min_audio_fraction" in reason and took < 3.0


def test_a_client_that_sends_no_header_is_closed_within_header_timeout_s(server):
    async def silent() -> tuple[dict, int, str, float]:
        began = time.monotonic()
        async with connect(server.url, local_addr=("127.0.0.4", 0)) as connection:
            reply = json.loads(await connection.recv())
            with contextlib.suppress(ConnectionClosed):
                await connection.recv()
            return reply, connection.close_code, connection.close_reason, time.monotonic() - began

    reply, code, reason, took = run(silent())
    assert code == 1008 and "(header_timeout_s)" in reason and "header_timeout_s" in reply["message"]
    assert took < 0.5 + 0.8, took  # the module server's header_timeout_s, well before idle_timeout_s


def test_a_push_to_talk_client_that_pauses_within_the_allowance_keeps_streaming(server):
    audio = speech_like(0.6, 4)

    async def scenario() -> tuple[int, int]:
        async with connect(server.url) as connection:
            await connection.send(header())
            await connection.recv()
            for part in (audio[: audio.shape[0] // 2], audio[audio.shape[0] // 2 :]):
                for start in range(0, part.shape[0], CHUNK):
                    await connection.send(part[start : start + CHUNK].astype("<f4").tobytes())
                    await asyncio.sleep(CHUNK / RATE)
                if part.shape[0] < audio.shape[0] - part.shape[0]:
                    await asyncio.sleep(0.7)  # the button is up: no audio for less than idle_timeout_s
            await connection.send(json.dumps({"type": "end"}))
            frames = 0
            while (reply := json.loads(await connection.recv()))["type"] == "frames":
                frames += len(reply["frames"])
            await connection.wait_closed()
            return frames, connection.close_code

    assert run(scenario()) == (18, 1000)


@pytest.mark.parametrize(
    "first",
    ["[" * 3000 + "]" * 3000, '{"sample_rate": ' + "9" * 5000 + "}", '{"sample_rate": 1' + "0" * 100 + "}"],
    ids=["nested-3000-deep", "5000-digit-integer-over-max_text_bytes", "101-digit-integer"],
)
def test_hostile_json_is_refused_before_parsing_without_a_traceback(server, first):
    reply, code, reason = run(refused(server.url, first))
    assert code == 1008 and reply["type"] == "error" and len(reason) < 123
    assert any(
        limit in reply["message"] for limit in ("max_json_depth", "max_text_bytes", "max_number_chars")
    )
    assert "Traceback" not in server.output


@pytest.mark.parametrize(
    ("origin", "allowed"),
    [("http://evil.example", False), ("null", False), ("http://localhost:5173", True), (None, True)],
    ids=["other-site", "file-page", "local-viewer", "no-origin"],
)
def test_only_allowed_origins_open_a_connection(server, origin, allowed):
    async def scenario() -> str:
        async with connect(server.url, origin=origin) as connection:
            await connection.send(header())
            return json.loads(await connection.recv())["type"]

    if allowed:
        assert run(scenario()) == "hierarchy"
    else:
        with pytest.raises(InvalidStatus, match="403"):
            run(scenario())


def logged(server, text: str, within_s: float = 2.0) -> bool:
    """Whether `text` comes in the server's output within `within_s` (its lines are read by a thread)."""
    deadline = time.monotonic() + within_s
    while text not in server.output and time.monotonic() < deadline:
        time.sleep(0.02)
    return text in server.output


def test_two_origin_headers_are_refused_with_403_in_one_line_each_without_a_traceback(server):
    host, port = server.url.removeprefix("ws://").rsplit(":", 1)

    async def handshake() -> bytes:
        reader, writer = await asyncio.open_connection(host, int(port))
        writer.write(
            f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
            "Origin: http://localhost:1\r\nOrigin: http://localhost:2\r\n\r\n".encode()
        )
        await writer.drain()
        reply = await reader.read(1000)
        writer.close()
        return reply

    time.sleep(1.5)  # the log rate's bucket refills after the floods of the tests before
    replies = [run(handshake()) for _ in range(3)]
    assert all(reply.startswith(b"HTTP/1.1 403") for reply in replies), replies
    assert logged(server, "2 Origin headers (one at most) (HTTP 403)")
    assert "Traceback" not in server.output and "MultipleValuesError" not in server.output


def test_a_token_that_is_a_lone_surrogate_is_refused_as_wrong(server):
    first = json.dumps({"sample_rate": RATE, "format": "f32le"})[:-1] + ', "token": "\\ud800"}'
    reply, code, _ = run(refused(server.url, first))
    assert code == 1008 and "token is missing or wrong" in reply["message"]
    assert "Traceback" not in server.output


@pytest.mark.parametrize("token", [None, "wrong"], ids=["no-token", "wrong-token"])
def test_a_header_without_the_token_is_refused(server, token):
    first = json.dumps(
        {"sample_rate": RATE, "format": "f32le", **({} if token is None else {"token": token})}
    )
    reply, code, _ = run(refused(server.url, first))
    assert code == 1008 and "token" in reply["message"] and TOKEN not in reply["message"]


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_signal_closes_every_client_with_1001_and_a_log_line_each(checkpoint, tmp_path, stop_signal):
    with ServerProcess(checkpoint, tmp_path, "close_timeout_s=1.0") as process:

        async def streaming() -> tuple[int, str]:
            async with connect(process.url) as connection:
                await connection.send(header())
                await connection.recv()
                audio = speech_like(5.0, 1)

                async def send() -> None:
                    for start in range(0, audio.shape[0], CHUNK):
                        await connection.send(audio[start : start + CHUNK].astype("<f4").tobytes())
                        await asyncio.sleep(CHUNK / RATE)

                sending = asyncio.create_task(send())
                with contextlib.suppress(ConnectionClosed):
                    async for _ in connection:  # the replies, read as a live client does
                        pass
                sending.cancel()
                return connection.close_code, connection.close_reason

        async def scenario():
            clients = [asyncio.create_task(streaming()) for _ in range(2)]
            await asyncio.sleep(1.0)
            began = time.monotonic()
            process.process.send_signal(stop_signal)
            closes = await asyncio.gather(*clients)
            return closes, time.monotonic() - began

        closes, took = run(scenario())
        status = process.stop()
    assert closes == [(1001, f"the server is stopping ({stop_signal.name})")] * 2 and took < 2.0, (
        process.output
    )
    lines = process.output.splitlines()
    assert status == 0 and sum("closed by the server: 1001" in line for line in lines) == 2
    assert "stopped: 2 connections closed" in lines[-1]
