# Root config of `python -m gesture.evaluation.fgd`: train an FGD autoencoder on natural motion and
# save it for `python -m gesture.evaluate ... fgd_model=FILE`.
#   python -m gesture.evaluation.fgd natural=DIR fgd_model=FILE [positions=genea_official]
# Its settings are those of conf/evaluate.yaml (natural, positions, npy_positions, evaluation=,
# fgd_statistics, fgd.*), so that a model trained here fits an evaluation with the same settings.
defaults:
  - evaluate
  - _self_

task_name: fgd
# The run folder (its log and Hydra's record of the settings); the model goes to fgd_model.
output: ${paths.log_dir}/fgd/${now:%Y-%m-%d_%H-%M-%S}
