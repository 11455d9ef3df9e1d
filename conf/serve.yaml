# Root config of `python -m gesture.serve`: live motion over a WebSocket (gesture/streaming/protocol.py).
#   python -m gesture.serve checkpoint=PATH [host=127.0.0.1] [port=8765]
# The checkpoint must stream: trained with an encoder attention window, e.g. +experiment=demo_streaming.
defaults:
  - _self_
  - paths: default
  - hydra: default

task_name: serve
experiment_name: default
checkpoint: ???
host: 127.0.0.1
# 0: any free port (the log says which).
port: 8765
# float32 (the net's own arithmetic) or int8 decoder weights (CPU; faster, close to float32).
decoder_weights: float32
# Torch threads of the worker that steps all streams together (one tick at a time).
threads: 1
# A message over this many bytes gets an error message and a close (1009); 1 s of 48 kHz stereo
# 16-bit PCM is 192000 bytes.
max_message_bytes: 262144
# A message over this many bytes is not even read: the WebSocket library closes the connection
# (1009, its reason names both sizes) without an error message. At least max_message_bytes.
unread_message_bytes: 1048576
# Seconds of audio one message may hold (more: an error message and a close, 1009). Each tick of the
# server takes at most one message per stream, so no stream makes a tick longer than this much audio.
max_message_s: 1.0
# A client that sends nothing for this long is told so and closed: send silence while muted.
idle_timeout_s: 10.0
# Header sample rates (Hz) and channel counts a client may ask for.
min_sample_rate: 8000
max_sample_rate: 192000
max_channels: 8
# Samples beyond this magnitude (full scale 1.0) are refused as out of range.
max_amplitude: 16.0
debug: false
