"""The WebSocket server: concurrent clients, a disconnect mid-stream, and each kind of bad input.

Server and clients run in one event loop in this process, on loopback, with bounded loops and
timeouts, so that every test stops by itself.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import socket
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import soundfile
from omegaconf import DictConfig, OmegaConf
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

import gesture.serve
from gesture.config import CONF_DIR
from gesture.errors import InputError
from gesture.motion import parse_bvh
from gesture.serve import serve_until_interrupted
from gesture.stream import stream
from gesture.streaming import StreamingGenerator, StreamScheduler, load_streaming_model
from gesture.streaming.outbox import Outbox, Pending
from gesture.streaming.protocol import StreamHeader
from gesture.streaming.server import StreamingServer
from gesture.streaming.settings import ServeSettings, settings_from
from gesture.streaming.ticks import QueuedMessage, Ticks
from tests.streaming_checkpoint import RATE, STREAMING, checkpoint_for, speech_like

SETTINGS = ServeSettings(
    threads=1,
    max_message_bytes=16384,
    unread_message_bytes=32768,
    idle_timeout_s=0.5,
    header_timeout_s=0.5,
    sample_rates=[8000, 16000, 24000, 44100, 48000],
    max_channels=2,
    max_text_bytes=4096,
    max_json_depth=4,
    max_number_chars=32,
    excerpt_chars=40,
    max_message_s=0.25,
    max_amplitude=16.0,
    tick_ms=20.0,
    max_tick_audio_s=0.06,
    max_connections=8,
    max_queue=4,
    read_ahead_s=0.3,
    min_message_s=0.005,
    close_timeout_s=1.0,
    behind_s=0.1,
    min_audio_fraction=0.25,
    max_connections_per_peer=8,
    log_lines_burst=10,
    log_lines_per_s=2.0,
    log_min_audio_s=0.5,
    lateness_bins_per_decade=50,
    lag_blocks=64,
    allowed_origins=[None],
    token=None,
    token_file=None,
    certfile=None,
    keyfile=None,
    capacity_probe_s=0.0,
    capacity_warmup=1,
    capacity_repeats=3,
    capacity_tick_streams=2,
    capacity_margin=0.6,
    int8_advice_below=4,
)
CHUNK = RATE // 50  # 20 ms
TIMEOUT_S = 30.0
SERVER_LOG = "gesture.streaming.server"  # the logger of the connection lines


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return load_streaming_model(checkpoint_for(tmp_path_factory.mktemp("ckpt"), speech_like(2.0), *STREAMING))


def run_with_server(model, scenario, settings: ServeSettings = SETTINGS):
    """Start a server on a free loopback port, run `scenario(server, url)`, stop the server."""

    async def main():
        server = StreamingServer(model, settings)
        async with await server.start("127.0.0.1", 0) as listening:
            url = f"ws://127.0.0.1:{listening.sockets[0].getsockname()[1]}"
            return await asyncio.wait_for(scenario(server, url), TIMEOUT_S)

    return asyncio.run(main())


async def settled(server: StreamingServer) -> int:
    """The server's open streams once its handlers have finished (bounded wait)."""
    for _ in range(200):
        if server.active == 0:
            break
        await asyncio.sleep(0.01)
    return server.active


async def client(
    url: str, samples: np.ndarray, size: int = CHUNK, paced: bool = False, delay_s: float = 0.0
) -> tuple[dict, list[dict]]:
    """Stream `samples` (float32 at RATE) in messages of `size` samples, each after the previous
    reply (`paced`: also no earlier than its audio's time, from `delay_s` on): (the hierarchy
    reply, every frame)."""
    await asyncio.sleep(delay_s)
    async with connect(url) as connection:
        await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
        hierarchy = json.loads(await connection.recv())
        frames, began = [], asyncio.get_running_loop().time()
        for chunk, start in enumerate(range(0, samples.shape[0], size)):
            if paced:
                await asyncio.sleep(began + start / RATE - asyncio.get_running_loop().time())
            await connection.send(samples[start : start + size].astype("<f4").tobytes())
            reply = json.loads(await connection.recv())
            assert reply["type"] == "frames" and reply["chunk"] == chunk
            frames += reply["frames"]
        await connection.send(json.dumps({"type": "end"}))
        frames += json.loads(await connection.recv())["frames"]
        assert json.loads(await connection.recv()) == {"type": "end", "frames": len(frames)}
        return hierarchy, frames


async def refused(url: str, *messages: str | bytes) -> tuple[dict, int]:
    """Send `messages`; the server's last reply (after the hierarchy, when they start with a good
    header) and its close code."""
    async with connect(url, max_size=None) as connection:
        for message in messages:
            await connection.send(message)
        if messages[0] in (HEADER, F32_HEADER):
            assert json.loads(await connection.recv())["type"] == "hierarchy"
        reply = json.loads(await connection.recv())
        await connection.wait_closed()
        return reply, connection.close_code


def test_four_concurrent_clients_each_get_their_own_stream(model, caplog):
    audios = [speech_like(1.0, seed) for seed in range(4)]
    ticks = []

    async def scenario(server, url):
        step = server.ticks.scheduler.step
        server.ticks.scheduler.step = lambda chunks: ticks.append(len(chunks)) or step(chunks)
        results = await asyncio.gather(*(client(url, audio) for audio in audios))
        return results, await settled(server), server.ticks.scheduler.streams

    caplog.set_level(logging.INFO)
    results, active, streams = run_with_server(model, scenario)
    assert active == 0 and streams == {}  # every stream freed
    assert max(ticks) > 1  # the clients' chunks were stepped together
    for audio, (hierarchy, frames) in zip(audios, results, strict=True):
        assert hierarchy["type"] == "hierarchy" and hierarchy["bvh"].startswith("HIERARCHY")
        assert len(hierarchy["channels"]) == model.template.skeleton.num_channels
        assert [f["index"] for f in frames] == list(range(30))
        alone = StreamingGenerator(model)
        expected = np.concatenate([alone.push(audio), alone.finish()])
        np.testing.assert_allclose([f["values"] for f in frames], expected, atol=1e-4)
    lines = [r.getMessage() for r in caplog.records if "finished" in r.getMessage()]
    assert len(lines) == 4 and all("p95" in line and "30 frames" in line for line in lines)
    # one line per connection: none of the WebSocket library's own open and close lines
    assert not [r for r in caplog.records if "connection" in r.getMessage() and r.name != SERVER_LOG]


def recording_ticks(server: StreamingServer) -> list[dict[int, int]]:
    """Each tick's samples per stream (-1: its end), recorded as the server steps them."""
    ticks, step = [], server.ticks.scheduler.step

    def recorded(chunks):
        ticks.append({i: -1 if chunk is None else chunk.shape[0] for i, chunk in chunks.items()})
        return step(chunks)

    server.ticks.scheduler.step = recorded
    return ticks


def test_out_of_phase_real_time_clients_are_stepped_together(model):
    async def scenario(server, url):
        ticks = recording_ticks(server)
        paced = [client(url, speech_like(0.5, seed), paced=True, delay_s=0.007 * seed) for seed in range(3)]
        await asyncio.gather(*paced)
        return ticks

    ticks = run_with_server(model, scenario)
    # ticks once all three are streaming and before the first ends: all of them together, mostly
    middle = [tick for tick in ticks[3:-3] if -1 not in tick.values()]
    assert np.mean([len(tick) == 3 for tick in middle]) > 0.5


def test_a_client_faster_than_real_time_gets_a_ticks_share_and_does_not_delay_the_others(model):
    big = min(round(SETTINGS.max_message_s * RATE), SETTINGS.max_message_bytes // 4)  # the largest allowed
    share = round(SETTINGS.max_tick_audio_s * RATE)

    async def scenario(server, url):
        ticks = recording_ticks(server)
        fast = asyncio.create_task(client(url, speech_like(3.0, 7), size=big))
        await asyncio.sleep(0.1)  # the fast client is streaming
        waits = []
        async with connect(url) as connection:
            await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
            await connection.recv()
            for start in range(0, 10 * CHUNK, CHUNK):
                before = len(ticks)
                await connection.send(speech_like(0.2, 3)[start : start + CHUNK].astype("<f4").tobytes())
                await connection.recv()
                waits.append(len(ticks) - before)
        await fast
        return ticks, waits

    ticks, waits = run_with_server(model, scenario)
    assert max(n for tick in ticks for n in tick.values()) <= share  # no stream took over a tick's share
    assert max(waits) <= 2  # each real-time message was answered by the tick after it arrived
    assert sum(0 in tick for tick in ticks) >= 3.0 * RATE / share  # the fast stream (id 0) waited its turns


async def unpaced_client(url: str, samples: np.ndarray, size: int = CHUNK) -> list[dict]:
    """Send all of `samples` in messages of `size` samples and the end without waiting for any
    reply, then read the replies: every frames reply, in order."""
    async with connect(url) as connection:
        await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
        for start in range(0, samples.shape[0], size):
            await connection.send(samples[start : start + size].astype("<f4").tobytes())
        await connection.send(json.dumps({"type": "end"}))
        assert json.loads(await connection.recv())["type"] == "hierarchy"
        replies = [json.loads(await connection.recv()) for _ in range(-(-samples.shape[0] // size) + 1)]
        assert json.loads(await connection.recv())["type"] == "end"
        return replies


def test_messages_that_arrive_while_a_tick_computes_are_read_ahead_into_the_next(model):
    audio = speech_like(0.6, 5)
    share = round(SETTINGS.max_tick_audio_s * RATE)

    async def scenario(server, url):
        ticks = recording_ticks(server)
        return await unpaced_client(url, audio), ticks

    replies, ticks = run_with_server(model, scenario)
    taken = [tick[0] for tick in ticks if tick.get(0, -1) > 0]
    assert max(taken) == share  # ticks took a share each, several messages of 20 ms at once
    assert len(taken) == -(-audio.shape[0] // share)  # not one message per tick
    assert [reply["chunk"] for reply in replies] == list(range(len(replies)))  # a reply per message, in order
    frames = [frame for reply in replies for frame in reply["frames"]]
    assert [frame["index"] for frame in frames] == list(range(len(frames)))
    alone = StreamingGenerator(model)
    expected = np.concatenate([alone.push(audio), alone.finish()])
    np.testing.assert_allclose([frame["values"] for frame in frames], expected, atol=1e-4)


def test_read_ahead_is_bounded_for_a_client_that_sends_everything_before_reading(model, monkeypatch):
    held = []
    hold = Outbox._hold
    monkeypatch.setattr(Outbox, "_hold", lambda self, s: hold(self, s) or held.append(self._held_s))
    big = min(round(SETTINGS.max_message_s * RATE), SETTINGS.max_message_bytes // 4)

    async def scenario(server, url):
        return await unpaced_client(url, speech_like(3.0, 8), size=big)

    replies = run_with_server(model, scenario)
    assert sum(len(reply["frames"]) for reply in replies) == 90
    assert max(held) <= SETTINGS.read_ahead_s + SETTINGS.max_message_s
    assert max(held) >= SETTINGS.read_ahead_s  # the client did get ahead, and was held there


def test_a_connection_beyond_max_connections_is_refused(model):
    settings = ServeSettings(**{**SETTINGS.__dict__, "max_connections": 1})

    async def scenario(server, url):
        async with connect(url) as first:
            await first.send(HEADER)
            await first.recv()
            async with connect(url) as second:
                reply = json.loads(await second.recv())
                await second.wait_closed()
        return reply, second.close_code, await settled(server)

    reply, code, active = run_with_server(model, scenario, settings)
    assert reply["type"] == "error" and "max_connections" in reply["message"] and code == 1013
    assert active == 0


def test_a_client_that_disconnects_mid_stream_frees_its_state(model, caplog):
    async def scenario(server, url):
        connection = await connect(url)
        await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
        await connection.recv()
        await connection.send(speech_like(0.1).astype("<f4").tobytes())
        await connection.recv()
        connection.transport.abort()  # no close handshake: the client just vanishes
        active_after = await settled(server)
        freed = server.ticks.scheduler.streams == {}
        _, frames = await client(url, speech_like(0.5))
        return active_after, freed, frames

    caplog.set_level(logging.INFO, logger=SERVER_LOG)
    active_after, freed, frames = run_with_server(model, scenario)
    assert active_after == 0 and freed and len(frames) == 15
    assert any("disconnected mid-stream" in r.getMessage() for r in caplog.records)


def test_a_client_that_vanishes_with_messages_queued_is_freed_at_once(model):
    async def scenario(server, url):
        connection = await connect(url)
        await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
        await connection.recv()
        audio = speech_like(0.3)
        for start in range(0, audio.shape[0], CHUNK):  # queued faster than ticks take them
            await connection.send(audio[start : start + CHUNK].astype("<f4").tobytes())
        await asyncio.sleep(0.01)
        connection.transport.abort()
        active_after = await settled(server)
        return active_after, dict(server.ticks.scheduler.streams), list(server.ticks._closing)

    active_after, streams, closing = run_with_server(model, scenario)
    assert active_after == 0 and streams == {} and closing == []  # not left for another stream's tick


def test_frames_of_the_messages_before_a_refused_one_are_sent_first(model):
    audio = speech_like(0.4, 2)

    async def scenario(server, url):
        async with connect(url) as connection:
            await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
            for start in range(0, audio.shape[0], CHUNK):
                await connection.send(audio[start : start + CHUNK].astype("<f4").tobytes())
            await connection.send(np.full(CHUNK, np.nan, "<f4").tobytes())
            replies = []
            with contextlib.suppress(ConnectionClosed):
                while True:
                    replies.append(json.loads(await connection.recv()))
            return replies, connection.close_code

    replies, code = run_with_server(model, scenario)
    good = -(-audio.shape[0] // CHUNK)
    assert [reply["type"] for reply in replies] == ["hierarchy"] + ["frames"] * good + ["error"]
    assert [reply["chunk"] for reply in replies[1:-1]] == list(range(good)) and code == 1003
    assert "NaN" in replies[-1]["message"]


def test_a_stream_sent_slower_than_spoken_is_logged_behind_and_one_sent_faster_is_not(model, caplog):
    settings = ServeSettings(**{**SETTINGS.__dict__, "tick_ms": 50.0})  # a reply every 50 ms at best

    async def scenario(server, url):
        await client(url, speech_like(1.0, 4))  # waits for each 20 ms reply: 20 ms of speech per 50 ms
        await unpaced_client(url, speech_like(1.0, 5))  # all at once: ahead of its speech
        return await settled(server)

    caplog.set_level(logging.INFO, logger=SERVER_LOG)
    assert run_with_server(model, scenario, settings) == 0
    lines = [r.getMessage() for r in caplog.records if "finished" in r.getMessage()]
    assert len(lines) == 2
    assert "(fell behind real time)" in lines[0] and "(fell behind real time)" not in lines[1], lines


def test_a_refused_client_that_keeps_sending_is_closed_within_the_handshake(model):
    settings = ServeSettings(**{**SETTINGS.__dict__, "close_timeout_s": 5.0})
    big = np.zeros(SETTINGS.max_message_bytes // 4, "<f4").tobytes()

    async def scenario(server, url):
        async with connect(url) as connection:
            await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
            await connection.send(np.full(CHUNK, np.nan, "<f4").tobytes())

            async def flood():
                with contextlib.suppress(ConnectionClosed):
                    for _ in range(400):  # far more than the server reads or the sockets buffer
                        await connection.send(big)

            flooding = asyncio.create_task(flood())
            began = asyncio.get_running_loop().time()
            with contextlib.suppress(ConnectionClosed):
                while True:
                    await connection.recv()
            took = asyncio.get_running_loop().time() - began
            await flooding
            return took, connection.close_code

    took, code = run_with_server(model, scenario, settings)
    assert code == 1003 and took < 0.8 * settings.close_timeout_s  # the handshake completed, no timeout


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"read_ahead_s": 0.0}, "read_ahead_s \\(0\\) must be at least max_tick_audio_s"),
        ({"read_ahead_s": 0.01}, "read_ahead_s \\(0.01\\) must be at least max_tick_audio_s"),
        ({"close_timeout_s": 0.0}, "close_timeout_s must be a number above 0"),
        ({"idle_timeout_s": 0.0}, "idle_timeout_s must be a number above 0"),
        ({"max_connections": 0}, "max_connections must be a number above 0"),
        ({"max_tick_audio_s": 0.0}, "max_tick_audio_s must be a number above 0"),
        ({"behind_s": -1.0}, "behind_s must be at least 0"),
        ({"min_message_s": 0.1}, "min_message_s \\(0.1\\) must be at most max_tick_audio_s"),
        ({"max_message_s": 0.0}, "max_message_s must be"),
        ({"max_message_s": float("inf")}, "max_message_s must"),
    ],
    ids=[
        "no-read-ahead",
        "read-ahead-under-a-share",
        "no-close-timeout",
        "no-idle-timeout",
        "no-connections",
        "no-share",
        "negative-behind",
        "message-floor-over-a-share",
        "no-message-length",
        "infinite-message",
    ],  # fmt: skip
)
def test_settings_that_would_stall_or_drift_are_refused(change, problem):
    with pytest.raises(InputError, match=problem):
        ServeSettings(**{**SETTINGS.__dict__, **change})


def serve_config() -> DictConfig:
    """conf/serve.yaml as it stands, without Hydra's composition."""
    return OmegaConf.load(CONF_DIR / "serve.yaml")


def test_the_server_config_gives_every_setting_typed():
    cfg = serve_config()
    cfg.idle_timeout_s = 10  # a whole number for a setting in seconds
    settings = settings_from(cfg)
    assert settings.idle_timeout_s == 10.0 and isinstance(settings.idle_timeout_s, float)
    assert settings.max_connections == cfg.max_connections and settings.tick_s == cfg.tick_ms / 1000
    assert settings.sample_rates == list(cfg.sample_rates) and settings.allowed_origins[0] is None


def test_a_server_config_without_a_setting_or_with_a_word_names_the_key():
    cfg = serve_config()
    cfg.checkpoint = "unused"
    with pytest.raises(InputError, match="read_ahead_s is not set"):
        settings_from(OmegaConf.create({k: v for k, v in cfg.items() if k != "read_ahead_s"}))
    cfg.read_ahead_s = "abc"
    with pytest.raises(InputError, match="read_ahead_s='abc' is not a number"):
        settings_from(cfg)
    cfg.read_ahead_s, cfg.max_connections = 1.0, 1.5
    with pytest.raises(InputError, match="max_connections=1.5 must be a whole number"):
        settings_from(cfg)
    cfg.max_connections = True
    with pytest.raises(InputError, match="max_connections=True is not a number"):
        settings_from(cfg)


def test_a_flood_of_empty_messages_is_held_back_as_audio_is(model):
    share, floor = SETTINGS.max_tick_audio_s, SETTINGS.min_message_s

    async def scenario():
        ticks = Ticks(StreamScheduler(model), 1.0, share, floor)
        stream_id = ticks.scheduler.open()
        loop = asyncio.get_running_loop()
        empty = np.zeros(0, dtype=np.float32)
        ticks._queues[stream_id] = deque(QueuedMessage(empty, loop.create_future()) for _ in range(1000))
        _, completed = ticks._take()
        outbox = Outbox(SETTINGS.read_ahead_s, floor)
        held = 0
        while outbox._room.is_set():
            outbox.put(Pending(loop.create_future(), 0.0, 0.0))
            held += 1
        return completed[stream_id], held

    completed, held = asyncio.run(scenario())
    assert completed == round(share / floor)  # a tick takes a share's worth of them, not all 1000
    assert held == round(SETTINGS.read_ahead_s / floor)  # and reading stops as for that much audio


def test_a_stream_opens_between_ticks_that_run_back_to_back(model):
    async def scenario():
        ticks = Ticks(StreamScheduler(model), 0.001, 0.001, 0.0005)
        step = ticks.scheduler.step
        ticks.scheduler.step = lambda chunks: time.sleep(0.01) or step(chunks)  # every tick behind
        busy = ticks.scheduler.open()
        futures = [ticks.submit(busy, speech_like(0.05, 1)[:CHUNK]) for _ in range(100)]  # 2 s of ticks
        await asyncio.sleep(0.05)
        began = time.perf_counter()
        await ticks.open(RATE)
        waited = time.perf_counter() - began
        ticks.close(busy)
        for future in futures:
            future.cancel()
        return waited

    assert asyncio.run(scenario()) < 0.5  # not once the busy stream's 100 queued ticks are done


HEADER = StreamHeader(RATE, 1, "s16le").to_json()
F32_HEADER = StreamHeader(RATE, 1, "f32le").to_json()


@pytest.mark.parametrize(
    ("messages", "reason", "code"),
    [
        (["{not json"], "not JSON", 1008),
        ([b"\x00\x01"], "JSON text header", 1008),
        (['{"sample_rate": 24000, "channels": 1, "format": "mp3"}'], "format must be one of", 1008),
        (['{"sample_rate": -5, "format": "s16le"}'], "sample_rate", 1008),
        (['{"sample_rate": 100, "format": "s16le"}'], "one of 8000, 16000, 24000, 44100, 48000 Hz", 1008),
        (['{"sample_rate": 24000, "channels": 3, "format": "s16le"}'], "1 to 2 (max_channels)", 1008),
        ([HEADER, bytes(2 * 7200)], "0.3 s is over the limit of 0.25 s (max_message_s)", 1009),
        ([F32_HEADER, np.full(240, 1e19, "<f4").tobytes()], "beyond +-16 (max_amplitude", 1003),
        ([HEADER, b"\x00\x01\x02"], "not whole s16le samples", 1003),
        ([HEADER, bytes(20000)], "over the limit of 16384", 1009),
        ([HEADER, "hello"], '{"type": "end"}', 1008),
        (['{"sample_rate": 24000, "format": "' + "中" * 60 + '"}'], "format must be one of", 1008),
        ([HEADER], "less than 0.25 of real time in audio (min_audio_fraction)", 1008),
    ],
    ids=[
        "malformed-header",
        "binary-header",
        "wrong-format",
        "bad-rate",
        "low-rate",
        "channels",
        "long-message",
        "out-of-range",
        "torn-sample",
        "oversized",
        "bad-text",
        "long-non-ascii-reason",
        "silence",
    ],
)
def test_bad_input_gets_a_clear_error_and_a_close_and_the_server_goes_on(model, messages, reason, code):
    async def scenario(server, url):
        reply, close_code = await refused(url, *messages)
        _, frames = await client(url, speech_like(0.2))
        return reply, close_code, frames, await settled(server)

    reply, close_code, frames, active = run_with_server(model, scenario)
    assert reply["type"] == "error" and reason in reply["message"]
    assert close_code == code and len(frames) == 6 and active == 0


def test_stream_command_writes_the_motion_through_the_server_and_in_process(model, tmp_path):
    wav = tmp_path / "speech.wav"
    audio = speech_like(0.6)
    soundfile.write(wav, audio, RATE, subtype="FLOAT")
    settings = {"checkpoint": model.source, "input": str(wav), "chunk_ms": 20, "realtime": False,
                "decoder_weights": "float32", "threads": 1, "timeout_s": 10.0, "max_reply_bytes": 8388608,
                "token": None, "cafile": None}  # fmt: skip
    local = stream(OmegaConf.create({**settings, "url": None, "output": str(tmp_path / "local.bvh")}))

    async def scenario(server, url):
        cfg = OmegaConf.create({**settings, "url": url, "output": str(tmp_path / "served.bvh")})
        return await asyncio.to_thread(stream, cfg)

    served = run_with_server(model, scenario)
    # the server's ticks take what arrived, not the client's chunks: equal within float rounding
    written = {name: parse_bvh(Path(tmp_path / f"{name}.bvh").read_text()) for name in ("served", "local")}
    assert written["served"].skeleton.names == written["local"].skeleton.names
    np.testing.assert_allclose(written["served"].values, written["local"].values, atol=1e-5)
    assert local.motion.num_frames == served.motion.num_frames == 18
    assert served.latencies.shape == (-(-audio.shape[0] // CHUNK),)


def test_a_message_over_the_unread_limit_is_closed_by_the_library_unread(model, caplog):
    caplog.set_level(logging.INFO)

    async def scenario(server, url):
        async with connect(url, max_size=None) as connection:
            await connection.send(HEADER)
            await connection.recv()
            await connection.send(bytes(SETTINGS.unread_message_bytes + 2))
            with pytest.raises(ConnectionClosed):
                await connection.recv()
            return connection.close_code, connection.close_reason, await settled(server)

    code, reason, active = run_with_server(model, scenario)
    assert code == 1009 and str(SETTINGS.unread_message_bytes) in reason and active == 0
    lines = [r.getMessage() for r in caplog.records if r.name == SERVER_LOG]
    assert len(lines) == 1 and "closed by the server: 1009" in lines[0], lines


def test_the_hierarchy_gives_the_latency_at_the_clients_rate(model):
    async def scenario(server, url):
        async with connect(url) as connection:
            await connection.send(StreamHeader(8000, 1, "s16le").to_json())
            return json.loads(await connection.recv())

    hierarchy = run_with_server(model, scenario)
    assert hierarchy["algorithmic_latency_s"] == model.latency_s(8000) > model.algorithmic_latency_s


def test_ctrl_c_stops_the_server_with_a_log_line(monkeypatch, caplog):
    async def interrupted(cfg):
        raise KeyboardInterrupt

    monkeypatch.setattr(gesture.serve, "serve_until_stopped", interrupted)
    caplog.set_level(logging.INFO, logger="gesture.serve")
    serve_until_interrupted(OmegaConf.create({}))
    assert any("stopped" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize(
    ("seconds", "chunk_ms", "problem"), [(0.01, 20, "shorter than one motion frame"), (0.5, 0, "chunk_ms")]
)
def test_stream_command_refuses_audio_without_a_frame_and_empty_chunks(
    model, tmp_path, seconds, chunk_ms, problem
):
    wav = tmp_path / "speech.wav"
    soundfile.write(wav, speech_like(seconds)[: int(seconds * RATE)], RATE, subtype="FLOAT")
    cfg = {"checkpoint": model.source, "input": str(wav), "chunk_ms": chunk_ms, "realtime": False, "url": None,
           "decoder_weights": "float32", "threads": 1, "timeout_s": 10.0, "output": str(tmp_path / "out.bvh")}  # fmt: skip
    with pytest.raises(InputError, match=problem):
        stream(OmegaConf.create(cfg))
    assert not (tmp_path / "out.bvh").exists()


def test_a_client_that_reads_nothing_is_dropped(model, caplog):
    settings = ServeSettings(**{**SETTINGS.__dict__, "close_timeout_s": 0.5})
    message = speech_like(0.15, 6).astype("<f4").tobytes()

    async def scenario(server, url):
        host, port = url.removeprefix("ws://").split(":")
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # full after a few replies
        sock.connect((host, int(port)))
        connection = await connect(url, sock=sock, max_queue=1)
        await connection.send(StreamHeader(RATE, 1, "f32le").to_json())
        await asyncio.sleep(0.05)
        for served in server.connections:  # and the server's send buffer small: full sooner
            served.transport.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
        with contextlib.suppress(ConnectionClosed, TimeoutError):
            async with asyncio.timeout(20):
                while True:  # never reads a reply
                    await connection.send(message)
                    await asyncio.sleep(0.01)
        return await settled(server)

    caplog.set_level(logging.INFO, logger=SERVER_LOG)
    assert run_with_server(model, scenario, settings) == 0
    lines = [r.getMessage() for r in caplog.records if r.name == SERVER_LOG]
    assert any("dropped: the client read no reply for 0.5 s (idle_timeout_s)" in line for line in lines), (
        lines
    )
