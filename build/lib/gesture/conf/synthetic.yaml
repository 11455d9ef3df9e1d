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
# Print full tracebacks for input errors instead of a one-line message.
debug: false
