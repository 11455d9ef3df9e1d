"""gesture: speech-driven 3D co-speech gesture generation (DSI hybrid seq2seq, GENEA 2022)."""

__version__ = "0.1.0"


def __getattr__(name: str):
    """`gesture.generate_motion(checkpoint, audio_path) -> Motion`, imported on first use so that
    `import gesture` stays light."""
    if name == "generate_motion":
        from gesture.generator import generate_motion

        return generate_motion
    raise AttributeError(f"module 'gesture' has no attribute {name!r}")
