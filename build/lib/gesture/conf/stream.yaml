# Root config of `python -m gesture.stream`: stream a speech file, write the motion that comes back.
#   python -m gesture.stream checkpoint=PATH input=WAV output=BVH [url=ws://127.0.0.1:8765] [realtime=true]
defaults:
  - _self_
  - paths: default
  - hydra: default

task_name: stream
experiment_name: default
# A streaming checkpoint (in process); not needed with url.
checkpoint: null
input: ???
output: ${paths.output_dir}/stream.bvh
# A running `python -m gesture.serve` to stream through; null: in process.
url: null
# Audio per message, milliseconds.
chunk_ms: 20
# true: send each chunk when its speech would have been spoken; false: as fast as it goes.
realtime: false
decoder_weights: float32
threads: 1
# Seconds to wait for the server to connect, answer or close.
timeout_s: 30.0
# A server message over this many bytes ends the stream with an error (exit 2); a gesture.serve
# reply holds at most a second or so of frames (about 25 kB a frame of the paper's skeleton).
max_reply_bytes: 8388608
# With a server that asks for a token (its token or token_file): the token, sent in the header.
token: null
# For wss:// URLs: a PEM file of the certificate authorities to trust instead of the system's (e.g.
# the server's self-signed certificate).
cafile: null
debug: false
