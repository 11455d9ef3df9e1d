# Root config of `python -m gesture.serve`: live motion over a WebSocket (gesture/streaming/protocol.py).
#   python -m gesture.serve checkpoint=PATH [host=127.0.0.1] [port=8765]
# The checkpoint must stream: trained with an encoder attention window, e.g. +experiment=demo_streaming.
defaults:
  - _self_
  - paths: default
  - hydra: default
  - common/retarget@retarget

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
# Connections served at once, and from one peer address; one more gets an error message and a close
# (1013). Memory per connection is bounded by max_queue messages of unread_message_bytes that the
# library holds unread, plus read_ahead_s + max_message_s of audio read, plus its statistics (below).
max_connections: 64
max_connections_per_peer: 8
max_queue: 4
# A connection's log line says it fell behind real time when its frames' lag behind the speech they
# depict grew by more than this many seconds from its first quarter of frames to its last.
behind_s: 0.1
# A client that sends no header (and so no token) for header_timeout_s is told so and closed (1008):
# it holds a max_connections slot that long. After the header a connection has an allowance of idle_timeout_s seconds: time spent waiting for its next message uses
# it up, each second of audio it sends gives back 1 / min_audio_fraction seconds, up to
# idle_timeout_s; at 0 it is told so and closed (1008). So a client must send at least
# min_audio_fraction of real time, with pauses up to idle_timeout_s: a push-to-talk client sends
# silence while the button is up (or ends its stream and opens a new one per utterance). One that
# reads no reply for idle_timeout_s (its socket full) is dropped.
idle_timeout_s: 10.0
header_timeout_s: 2.0
min_audio_fraction: 0.5
# Header sample rates (Hz) a client may ask for (each resampler's lag is measured at start-up) and
# channel counts.
sample_rates: [8000, 11025, 16000, 22050, 24000, 32000, 44100, 48000, 88200, 96000, 176400, 192000]
max_channels: 8
# A text message (the header, the end) over this many bytes, nested deeper than max_json_depth or
# with a number over max_number_chars characters is refused (1008) before it is parsed.
max_text_bytes: 4096
max_json_depth: 4
max_number_chars: 32
# A client's value quoted in an error message or a log line: escaped, at most this many characters.
excerpt_chars: 40
# Log lines of connections that streamed less than log_min_audio_s seconds of audio (refusals,
# handshakes that failed, a sample and gone): at most log_lines_burst at once and log_lines_per_s on
# average; the others are counted, and the next line logged says how many were left out. A
# connection with more audio always gets its line.
log_lines_burst: 10
log_lines_per_s: 2.0
log_min_audio_s: 0.5
# A connection's statistics for its log line take fixed memory, whatever its length: its frames'
# lateness in a histogram of lateness_bins_per_decade log-spaced bins per factor of 10 from 0.1 ms
# to 1000 s (percentiles within 1 / lateness_bins_per_decade of a decade; 7 decades), and its lag
# behind the speech in at most lag_blocks block means (the lag's growth from the first quarter of
# frames to the last within a block).
lateness_bins_per_decade: 50
lag_blocks: 64
# Who may connect. allowed_origins: the Origin headers a browser page may send (HOST:* any port;
# null: clients that send no Origin, as programs do); others get HTTP 403. token (or token_file, a
# file holding it): when set, a client's header must carry it, {"token": "..."} (1008 otherwise).
# Binding beyond loopback without a token logs a warning. certfile and keyfile (PEM): serve wss://
# (TLS), which a browser needs for the microphone beyond localhost.
allowed_origins: [null, "http://localhost:*", "https://localhost:*", "http://127.0.0.1:*", "https://127.0.0.1:*", "http://[::1]:*", "https://[::1]:*"]
token: null
token_file: null
certfile: null
keyfile: null
# Start-up capacity probe (docs/streaming.md, Capacity): before listening, the server times the
# decoder's batched step at 1, 2, 4, ... streams up to max_connections (capacity_warmup steps, then
# the median of capacity_repeats) and its ticks' work outside the decoder (real ticks of one and of
# capacity_tick_streams (at least 2) streams of noise, a line through the two), within about
# capacity_probe_s seconds (0: no probe), and logs how many streams it steps in real time: those
# whose tick fits within capacity_margin of a frame's time (the rest: the event loop, the sockets,
# bursts of other jobs). Serving float32 with fewer real-time streams than int8_advice_below, the
# line advises decoder_weights=int8 (with its accuracy cost) where int8 serves more.
capacity_probe_s: 1.5
capacity_warmup: 2
capacity_repeats: 5
capacity_tick_streams: 4
capacity_margin: 0.6
int8_advice_below: 4
# On the user's own character (docs/character.md): frames are sent on the skeleton of the BVH file
# `target` (null: the checkpoint's), through the joint map `map` (auto, a preset or FILE.yaml).
target: null
map: auto
# Samples beyond this magnitude (full scale 1.0) are refused as out of range.
max_amplitude: 16.0
debug: false
