# The embedded demo dataset: generated on first use in the GENEA layout (trn/ val/ tst/).
defaults:
  - genea22
  - /common/demo_dataset@builder  # seed, recording_minutes, eval_recordings
  - _self_

root: ${paths.data_dir}/demo
cache_dir: ${paths.cache_dir}/demo
builder:
  _target_: gesture.synthetic.dataset.ensure_demo_dataset
  _partial_: true
  minutes: 4.0
missing_hint: null
batch_size: 8
bucket_factor: 4
num_workers: 0
# Every demo validation sentence is generated free-running (the split is small).
val_free_run_sentences: 1000
val_recordings: null
