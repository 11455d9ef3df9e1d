# Root config of `python -m gesture.synthetic` (earlier name: `python -m gesture.data.demo`): the
# demo dataset, synthetic speech, transcripts and motion in the GENEA layout (trn/ val/ tst/).
#   python -m gesture.synthetic output=data/demo minutes=4 seed=0
# Equal settings give byte-identical files; a folder that already holds them is left as it is.
# `+experiment=demo` builds its own on first use (conf/data/demo.yaml, `builder:`).
# Folder to hold the dataset.
output: ???
# Minutes of training audio, split evenly into recordings of about recording_minutes each.
minutes: 6.0
seed: 0
recording_minutes: 1.0
# Recordings in val/ and in tst/, each recording_minutes long.
eval_recordings: 2
# Print full tracebacks for input errors instead of a one-line message.
debug: false
