"""Real-time streaming: speech in chunks -> BVH frames as soon as a banded net determines them, in
process or to WebSocket clients (`gesture.streaming.server`)."""

from gesture.streaming.generator import StreamingGenerator, load_streaming_model
from gesture.streaming.model import StreamingModel
from gesture.streaming.scheduler import StreamScheduler

__all__ = ["StreamScheduler", "StreamingGenerator", "StreamingModel", "load_streaming_model"]
