"""Real-time streaming: speech in chunks -> BVH frames as soon as a banded net determines them."""

from gesture.streaming.generator import StreamingGenerator, StreamingModel, load_streaming_model

__all__ = ["StreamingGenerator", "StreamingModel", "load_streaming_model"]
