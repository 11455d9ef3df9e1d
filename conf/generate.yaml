# Root config of `python -m gesture.generate`: speech -> full-skeleton BVH with a trained checkpoint.
#   python -m gesture.generate checkpoint=PATH input=WAV_OR_DIR output=DIR [render=true]
# One BVH per audio file (stem + .bvh) on the checkpoint's skeleton, at the checkpoint's frame rate.
# A folder is read non-recursively; files that cannot be read are skipped and reported at the end.
defaults:
  - _self_
  - paths: default
  - hydra: default
  - common/contact_sheet@contact_sheet
  - common/retarget@retarget
  - common/gltf@gltf

task_name: generate
experiment_name: default
# A checkpoint written by `python -m gesture.train` (e.g. outputs/train/.../checkpoints/last.ckpt).
checkpoint: ???
# An audio file, or a folder of them (any sample rate or channel count).
input: ???
output: ${paths.output_dir}/bvh
# Which files of an input folder are audio (case-insensitive).
extensions: [wav, flac, ogg, mp3, m4a]
# Files decoded together (padded to the longest); more is faster per file, uses more memory.
batch_size: 16
device: cpu
# CPU threads for torch: a number; null: torch's default (one per core); `idle`: the cores that
# are idle when generation starts (measured over threads_idle_sample_s from /proc/stat), at least 1
# and at most the cores this process may use (CPU affinity, cgroup quota).
# Each frame is a chain of small steps at which the threads wait for each other, so a thread on a
# core another process is using slows every frame (experiments/RESULTS.md, bench_threads).
threads: idle
threads_idle_sample_s: 0.25
# How the decoder's LSTM matrices are stored: float32 (the net's own arithmetic) or int8 (CPU
# only; reads ~3x fewer bytes per frame, so batch-1 decoding is ~2x faster; the motion is close to,
# not equal to, float32's; experiments/RESULTS.md measures both).
decoder_weights: float32
# On a CUDA device, this many frame steps are recorded as one CUDA graph and replayed (no per-frame
# launch overhead); 0 = plain per-frame steps. Ignored on CPU.
cuda_graph_frames: 32
# Seeds torch before generating (the net runs in eval mode, so generation is deterministic).
seed: 1234
# Gaussian smoothing of the pose features over time, in frames (standard deviation); 0 = off.
smoothing_sigma: 0.0
# Render a stick-figure MP4 (with the speech) and a PNG contact sheet next to the first BVH,
# or next to every BVH with render_all=true; `natural` is a folder of natural-motion BVH files
# shown beside the generated motion of the same name; contact_sheet.frames: frames on the sheet.
render: false
render_all: false
natural: null
progress: true
# On the user's own character (docs/character.md): `target`, a BVH file of their skeleton, gets the
# motion (null: the checkpoint's skeleton), through the joint map `map` (auto, a preset of
# conf/retarget/map or FILE.yaml); `format`: bvh, glb or [bvh,glb] (glTF binary, metres, +Y up).
target: null
map: auto
format: bvh
# Print full tracebacks for input errors instead of a one-line message.
debug: false
