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
  # hparams_search=optuna turns a multirun into an Optuna search (pip install -e ".[optuna]").
  - hparams_search: null

task_name: train
experiment_name: default
seed: 1234
train: true
test: false
# Resume (or, with train=false test=true, test): a checkpoint path, or `last`: this run's own latest
# last.ckpt (a single run: the newest runs/*/ of this experiment; a sweep job: its own job folder of
# the sweep named by hydra.sweep.dir).
ckpt_path: null
# The metric the best checkpoint and sweeps (hparams_search) go by; train() returns its best value.
# val/recording_l1: L1 of data.val_recordings whole val recordings generated as gesture.generate
# generates them; val/free_run_l1: each of data.val_free_run_sentences val sentences decoded alone.
optimized_metric: val/recording_l1
# Print full tracebacks for input errors instead of a one-line message.
debug: false
