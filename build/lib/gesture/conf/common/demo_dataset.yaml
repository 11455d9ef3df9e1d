# Settings of the demo dataset shared by `python -m gesture.synthetic` (conf/synthetic.yaml) and the
# demo experiment's builder (conf/data/demo.yaml, `builder:`); each sets its own `minutes`.
seed: 0
# Training audio is split evenly into recordings of about recording_minutes each.
recording_minutes: 1.0
# Recordings in val/ and in tst/, each recording_minutes long.
eval_recordings: 2
