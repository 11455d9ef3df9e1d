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
# Seconds of audio one message may hold (more: an error message and a close, 1009).
max_message_s: 1.0
# A connection's messages are read as they arrive while the server holds less than this many
# seconds of its audio whose frames are not sent yet; then the next is read once frames go out, so
# a client that sends faster than real time is throttled through its socket and has at most
# read_ahead_s + max_message_s of audio held. At least max_tick_audio_s.
read_ahead_s: 1.0
# A message counts as at least this many seconds of audio against the read-ahead and a tick's share,
# so that a flood of tiny (or empty) messages is held back as audio is.
min_message_s: 0.005
# Seconds a closing handshake may take before the connection is aborted (a refusal, the end, Ctrl-C).
close_timeout_s: 2.0
# The streams are stepped together in ticks, one every tick_ms (at once when behind): a tick takes
# every stream's queued audio, at most max_tick_audio_s seconds of each (the rest waits for its next
# ticks), so out-of-phase clients share ticks and a fast client cannot make the others late.
tick_ms: 33.333
max_tick_audio_s: 0.1
# Connections served at once; one more gets an error message and a close (1013). Memory per
# connection is bounded by max_queue messages of unread_message_bytes that the library holds unread,
# plus read_ahead_s + max_message_s of audio read.
max_connections: 64
max_queue: 4
# A connection's log line says it fell behind real time when its frames' lag behind the speech they
# depict grew by more than this many seconds from its first quarter of frames to its last.
behind_s: 0.1
# A client that sends nothing for this long is told so and closed: send silence while muted. One that
# reads no reply for this long (its socket full) is dropped.
idle_timeout_s: 10.0
# Header sample rates (Hz) and channel counts a client may ask for.
min_sample_rate: 8000
max_sample_rate: 192000
max_channels: 8
# Samples beyond this magnitude (full scale 1.0) are refused as out of range.
max_amplitude: 16.0
debug: false
