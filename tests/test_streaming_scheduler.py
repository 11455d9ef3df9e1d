"""The stream scheduler: streams stepped together equal each stream alone, as they join and leave."""

from __future__ import annotations

import numpy as np
import pytest

from gesture.errors import InputError
from gesture.streaming import StreamingGenerator, StreamScheduler, load_streaming_model
from tests.streaming_checkpoint import RATE, STREAMING, checkpoint_for, speech_like

HOP = RATE // 30
# Per stream: its audio's seed and length (s), the tick it joins at and its chunk size in samples
# (several frames, one frame, a frame and a half); stream 2 disconnects at tick 25.
STREAMS = [(0, 1.2, 0, 3 * HOP), (1, 1.0, 4, HOP), (2, 1.3, 9, HOP + HOP // 2)]
DISCONNECT = (2, 25)
# int8: a step's result does not depend on its batch-mates up to float rounding, but a rounding that
# crosses a quantization step is carried on by free-running decoding (gesture.decoding.int8_step);
# the bound, in degrees and file units, leaves room for such crossings (none here: about 1e-7).
INT8_BOUND = 0.05


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return checkpoint_for(tmp_path_factory.mktemp("ckpt"), speech_like(2.0), *STREAMING)


def alone(model, audio: np.ndarray, chunk: int, chunks: int | None = None) -> np.ndarray:
    """A stream's frames through its own generator: `chunks` chunks (all, then the end, by default)."""
    generator = StreamingGenerator(model)
    pieces = [audio[start : start + chunk] for start in range(0, audio.shape[0], chunk)]
    frames = [generator.push(piece) for piece in pieces[:chunks]]
    return np.concatenate(frames + ([generator.finish()] if chunks is None else []))


def together(model) -> tuple[dict[int, np.ndarray], StreamScheduler, list[int]]:
    """Every stream of STREAMS through one scheduler, joining, ending and disconnecting as listed;
    each stream's frames, the scheduler, and the number of streams stepped at every tick."""
    scheduler = StreamScheduler(model)
    audios = [speech_like(seconds, seed) for seed, seconds, _, _ in STREAMS]
    ids: dict[int, int] = {}
    frames: dict[int, list[np.ndarray]] = {k: [] for k in range(len(STREAMS))}
    sizes = []
    for tick in range(60):
        chunks = {}
        for k, (_, _, joins, chunk) in enumerate(STREAMS):
            if tick == joins:
                ids[k] = scheduler.open()
            start = (tick - joins) * chunk
            if k in ids and (k, tick) == DISCONNECT:
                scheduler.close(ids.pop(k))
            elif k in ids:
                chunks[k] = audios[k][start : start + chunk] if start < audios[k].shape[0] else None
        out = scheduler.step({ids[k]: chunk for k, chunk in chunks.items()})
        sizes.append(len(chunks))
        for k, chunk in chunks.items():
            frames[k].append(out[ids[k]])
            if chunk is None:
                del ids[k]
    return {k: np.concatenate(f) for k, f in frames.items()}, scheduler, sizes


def reference(model) -> dict[int, np.ndarray]:
    expected = {}
    for k, (seed, seconds, joins, chunk) in enumerate(STREAMS):
        chunks = DISCONNECT[1] - joins if k == DISCONNECT[0] else None
        expected[k] = alone(model, speech_like(seconds, seed), chunk, chunks)
    return expected


def test_streams_stepped_together_equal_each_stream_alone_as_they_join_and_leave(checkpoint):
    model = load_streaming_model(checkpoint)
    streamed, scheduler, sizes = together(model)
    assert max(sizes) == 3 and scheduler.streams == {}  # all three at once; every one freed
    for k, frames in reference(model).items():
        assert frames.shape[0] > 0 and streamed[k].shape == frames.shape
        np.testing.assert_allclose(streamed[k], frames, atol=1e-5, rtol=0)


def test_int8_streams_together_stay_close_to_each_stream_alone(checkpoint):
    model = load_streaming_model(checkpoint, "int8")
    streamed, _, _ = together(model)
    for k, frames in reference(model).items():
        assert streamed[k].shape == frames.shape
        np.testing.assert_allclose(streamed[k], frames, atol=INT8_BOUND, rtol=0)


def test_a_closed_or_unknown_stream_cannot_step(checkpoint):
    scheduler = StreamScheduler(load_streaming_model(checkpoint))
    stream = scheduler.open()
    scheduler.close(stream)
    with pytest.raises(KeyError, match="not open"):
        scheduler.step({stream: np.zeros(HOP, dtype=np.float32)})


def test_a_bad_chunk_is_refused_naming_its_stream_and_no_stream_is_stepped(checkpoint):
    model = load_streaming_model(checkpoint)
    scheduler = StreamScheduler(model)
    good, bad = scheduler.open(), scheduler.open()
    audio = speech_like(0.5, 3)
    with pytest.raises(InputError, match=f"stream {bad}: audio samples hold NaN"):
        scheduler.step({good: audio[: 3 * HOP], bad: np.full(HOP, np.nan, dtype=np.float32)})
    frames = scheduler.step({good: audio, bad: audio})
    assert scheduler.streams[good].samples_in == audio.shape[0]  # the refused tick took nothing
    # Batch rows agree up to float rounding (bit equality fails on AVX2 EPYC kernels); a stream
    # stepped by the refused tick would be 3 hops ahead, far beyond it.
    np.testing.assert_allclose(frames[good], frames[bad], atol=1e-5, rtol=0)
    np.testing.assert_allclose(frames[good], StreamingGenerator(model).push(audio), atol=1e-5)
