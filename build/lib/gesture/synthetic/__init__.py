"""The demo dataset: a synthetic dataset in the GENEA 2022 layout, built by `python -m gesture.synthetic`.

`dataset` writes it (layout, manifest, one recording at a time), `speech` makes its speech-like
audio and transcripts, `motion` its speech-driven gestures, and `skeleton` the GENEA-compatible
skeleton they are written on. The real data pipeline (`gesture.data`) reads it like GENEA's data.
"""
