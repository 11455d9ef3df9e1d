# Root config of `python -m gesture.train`. Experiments are picked with `+experiment=NAME`
# (genea22: the paper; demo: the embedded demo dataset); each overrides only what differs.
defaults:
  - _self_
  - paths: default
  - data: genea22
  - model: hybrid_seq2seq
  - callbacks: default
  - logger: tensorboard
  - trainer: default
  - hydra: default

task_name: train
experiment_name: default
seed: 1234
train: true
test: false
# Resume: a checkpoint path, or `last` for the newest last.ckpt of this experiment.
ckpt_path: null
# The metric a sweep (hparams_search) optimises; train() returns its final value.
optimized_metric: val/loss
# Print full tracebacks for input errors instead of a one-line message.
debug: false
