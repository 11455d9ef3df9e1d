"""The start-up capacity probe (`gesture.streaming.capacity`): its count from timed steps, its line,
its int8 advice, and the line at a real server's start."""

from __future__ import annotations

import asyncio
import logging
import signal
import time
from types import SimpleNamespace

import pytest
import torch
from omegaconf import OmegaConf

import gesture.streaming.capacity as capacity
from gesture.config import CONF_DIR
from gesture.serve import serve_until_stopped
from gesture.streaming import load_streaming_model
from gesture.streaming.capacity import Capacity, Outside, batch_sizes, capacity_line, log_capacity, probe
from gesture.streaming.settings import ServeSettings
from tests.streaming_checkpoint import STREAMING, checkpoint_for, speech_like
from tests.test_streaming_server import SETTINGS

CAPACITY_LOG = "gesture.streaming.capacity"
PROBING = ServeSettings(**{**SETTINGS.__dict__, "capacity_probe_s": 1.0})


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return checkpoint_for(tmp_path_factory.mktemp("ckpt"), speech_like(2.0), *STREAMING)


class SleepingStepper:
    """A stepper whose step takes `ms_per_stream` ms per stream of its batch."""

    pose_dim, hidden_size = 3, 2

    def __init__(self, ms_per_stream: float) -> None:
        self.ms_per_stream = ms_per_stream

    def initial_state(self, batch: int, like: torch.Tensor):
        return (like.new_zeros(2, batch),), (like.new_zeros(2, batch),)

    def step(self, pose, gates, state):
        time.sleep(self.ms_per_stream * pose.shape[0] / 1e3)
        return pose, state


def test_batch_sizes_double_up_to_the_connection_limit():
    assert batch_sizes(64) == [1, 2, 4, 8, 16, 32, 64]
    assert batch_sizes(6) == [1, 2, 4, 6] and batch_sizes(1) == [1]


def test_the_probe_counts_the_streams_whose_ticks_fit_the_margin_and_stops_at_the_first_that_do_not():
    """2 ms per stream and frame, 60% of a 33.3 ms frame: 8 streams fit (16 ms), 16 do not (32 ms)."""
    model = SimpleNamespace(fps=30, generator=SimpleNamespace(audio_mean=torch.zeros(3)))
    settings = ServeSettings(**{**SETTINGS.__dict__, "max_connections": 64, "capacity_margin": 0.6})
    measured = probe(model, SleepingStepper(2.0), "float32", Outside(0.0, 0.0), settings, seconds=5.0)
    assert list(measured.step_ms) == [1, 2, 4, 8, 16] and not measured.cut_short
    assert measured.streams == 8
    assert measured.step_ms[8] == pytest.approx(16.0, abs=3.0)
    cut = probe(model, SleepingStepper(2.0), "float32", Outside(0.0, 0.0), settings, seconds=0.0)
    assert list(cut.step_ms) == [1] and cut.cut_short and cut.streams == 1


def test_the_count_adds_the_work_outside_the_decoder_and_uses_the_next_size_probed():
    """The EPYC's figures: float32's step is 7 ms alone and 34 ms for 2 (MKL's slow path), int8's 2.5-5.3."""
    outside = Outside(4.1, 1.4)
    float32 = Capacity("float32", {1: 7.1, 2: 33.9}, outside, 1e3 / 30, 0.6, cut_short=False)
    int8 = Capacity("int8", {1: 2.5, 2: 3.5, 4: 3.7, 8: 5.3}, outside, 1e3 / 30, 0.6, cut_short=False)
    assert float32.streams == 1 and int8.streams == 7
    assert int8.tick_ms(5) == pytest.approx(5.3 + 4.1 + 5 * 1.4)
    assert Capacity("float32", {1: 30.0}, outside, 1e3 / 30, 0.6, cut_short=False).streams == 0


def test_the_line_advises_int8_with_its_accuracy_cost_where_float32_serves_too_few(monkeypatch):
    monkeypatch.setattr(capacity, "full_range_is_exact", lambda: False)
    outside = Outside(4.1, 1.4)
    float32 = Capacity("float32", {1: 7.1, 2: 33.9}, outside, 1e3 / 30, 0.6, cut_short=False)
    int8 = Capacity("int8", {1: 2.5, 2: 3.5, 4: 3.7, 8: 5.3}, outside, 1e3 / 30, 0.6, cut_short=False)
    level, line = capacity_line([float32, int8], SETTINGS)
    assert level == logging.WARNING
    assert line.startswith("capacity: about 1 float32 stream in real time on this CPU (")
    assert "serve about 7 streams" in line and "decoder_weights=int8" in line
    assert "6.6% of the feature spread, at most 0.25 cm of joint position with the 7-bit" in line
    enough = Capacity("float32", {1: 3.0, 2: 3.1, 4: 3.2, 8: 3.3}, Outside(0.0, 0.5), 1e3 / 30, 0.6, False)
    level, line = capacity_line([enough, int8], SETTINGS)
    assert level == logging.INFO and "all 8 float32 streams" in line and "would serve about 7" in line
    monkeypatch.setattr(capacity, "full_range_is_exact", lambda: True)
    level, line = capacity_line([int8], SETTINGS)
    assert "about 7 int8 streams" in line and "3.8% of the feature spread, at most 0.11 cm" in line


def test_the_probe_on_a_real_model_gives_a_count_and_logs_its_line(checkpoint, caplog):
    model = load_streaming_model(checkpoint)
    caplog.set_level(logging.INFO, logger=CAPACITY_LOG)
    assert log_capacity(model, ServeSettings(**{**PROBING.__dict__, "capacity_probe_s": 0.0})) == []
    assert not caplog.records
    start = time.perf_counter()
    measured = log_capacity(model, PROBING)
    assert time.perf_counter() - start < 5.0
    assert [m.weights for m in measured][0] == "float32"
    assert all(1 <= m.streams <= PROBING.max_connections for m in measured)
    (line,) = [r.getMessage() for r in caplog.records if r.name == CAPACITY_LOG]
    assert line.startswith(f"capacity: {capacity.streams_phrase(measured[0])} in real time on this CPU")
    assert capacity.cpu_class() in line and "decoder step ms by streams 1: " in line


def test_a_server_start_logs_its_capacity_before_it_listens(checkpoint, caplog):
    cfg = OmegaConf.load(CONF_DIR / "serve.yaml")
    cfg.checkpoint, cfg.port, cfg.max_connections = str(checkpoint), 0, 4
    caplog.set_level(logging.INFO)

    async def main():
        task = asyncio.create_task(serve_until_stopped(cfg))
        for _ in range(3000):
            if task.done() or any("serving" in r.getMessage() for r in caplog.records):
                break
            await asyncio.sleep(0.01)
        signal.raise_signal(signal.SIGTERM)
        await asyncio.wait_for(task, 10.0)

    asyncio.run(main())
    lines = [r.getMessage() for r in caplog.records]
    (at,) = [i for i, line in enumerate(lines) if line.startswith("capacity: ")]
    assert at < next(i for i, line in enumerate(lines) if line.startswith("serving "))


def test_a_probe_cut_short_says_at_least_its_count():
    """Every size probed kept real time, but capacity_probe_s ran out: the count is a lower bound."""
    cut = Capacity("float32", {1: 3.0, 2: 3.1}, Outside(0.0, 0.5), 1e3 / 30, 0.6, cut_short=True)
    assert capacity.streams_phrase(cut) == "at least 2 float32 streams"
    _, line = capacity_line([cut], SETTINGS)
    assert line.startswith("capacity: at least 2 float32 streams in real time")
