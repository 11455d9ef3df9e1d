"""gesture: speech-driven 3D co-speech gesture generation (DSI hybrid seq2seq, GENEA 2022)."""

__version__ = "0.1.0"
