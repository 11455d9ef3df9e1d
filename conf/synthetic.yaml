# Root config of `python -m gesture.synthetic`: the demo dataset, synthetic speech, transcripts and
# motion in the GENEA layout (trn/ val/ tst/).
#   python -m gesture.synthetic output=data/demo minutes=4 seed=0
# Equal settings give byte-identical files; a folder that already holds them is left as it is.
# `+experiment=demo` builds its own on first use (conf/data/demo.yaml, `builder:`).
defaults:
  - common/demo_dataset@_here_  # seed, recording_minutes, eval_recordings
  - hydra: in_place
  - _self_

task_name: synthetic
# Folder to hold the dataset.
output: ???
# Minutes of training audio.
minutes: 6.0
# The dataset layout the files are written in: genea2022 (the demo), genea2023 (with metadata.csv),
# beat (TextGrid transcripts), zeggs (no transcripts) or folder (gesture/synthetic/layouts.py).
layout: genea2022
# The skeleton the motion is written on: genea (the demo's, GENEA 2022 joint names) or zeggs (75
# joints with the ZEGGS/BEAT names, ZYX rotations: gesture/synthetic/zeggs.py), and its frame rate
# (the demo's 30 fps motion resampled, e.g. 60 as ZEGGS or 120 as BEAT records;
# docs/data.md gives the settings that match each layout's real data).
motion_skeleton: genea
motion_fps: 30
# Print full tracebacks for input errors instead of a one-line message.
debug: false
