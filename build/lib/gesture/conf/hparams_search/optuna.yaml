# @package _global_
# Optuna search over a few hyperparameters, minimising the validation loss that train() returns.
#   pip install -e '.[optuna]'
#   python -m gesture.train -m +experiment=demo hparams_search=optuna
defaults:
  - override /hydra/sweeper: optuna


hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: null
    n_jobs: 1
    direction: minimize
    n_trials: 20
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 5
    params:
      model.optimizer.lr: interval(0.0001, 0.003)
      data.batch_size: choice(8, 16, 32)
      model.encoder.dropout: interval(0.0, 0.3)
