# Root config of `python -m gesture.view`: a local page that plays BVH motion with its speech.
#   python -m gesture.view input=PATH [open=true] [port=0]
#   python -m gesture.view live=true checkpoint=PATH [port=8765]   # the live page: gesture.serve's server
# input: a .bvh file, a folder of them, or a list input=[a.bvh,b_folder]; each BVH's speech is NAME.wav
# beside it or in a sibling wav/ folder (none: the figure plays silent, with a note on the page).
defaults:
  - _self_
  - paths: default
  - hydra: default

task_name: view
experiment_name: default
# Required unless live=true.
input: null
# live=true: serve `checkpoint` (a streaming checkpoint) as `python -m gesture.serve` does, with
# conf/serve.yaml's settings and host and port from here, the live microphone page at its root.
live: false
checkpoint: null
# live=true: gesture.serve's access settings (conf/serve.yaml, docs/streaming.md); null: serve.yaml's.
token: null
token_file: null
allowed_origins: null
certfile: null
keyfile: null
# Loopback only: the page serves the files named in input to whoever reaches the port.
host: 127.0.0.1
# 0: any free port (the printed URL says which).
port: 0
# Seconds a connection may send nothing before the viewer's server closes it (half-sent requests).
request_timeout_s: 10
# Open the page in the default browser too.
open: false
# The page draws at most this many figures. More BVH files than that (folders of evaluation takes),
# or take= given: each folder gives the take of that stem (null: the first stem all folders share).
max_figures: 4
take: null
# A note (page and log) when the tallest figure is more than this many times the shortest: files in
# different units (metres beside centimetres), which the page draws in file units as they are.
height_ratio_note: 5
# No bones are drawn from these joints, nor from a root that stays within floor_root_share of the
# figure's height of the floor (a floor anchor: GENEA 2022's body_world; its bone would be a third leg).
unboned_joints: []
floor_root_share: 0.01
debug: false
