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
# Seconds to wait for the server to connect or answer.
timeout_s: 30.0
debug: false
